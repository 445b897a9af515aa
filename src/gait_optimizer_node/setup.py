import glob

from setuptools import find_packages, setup

package_name = 'gait_optimizer_node'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # ros2 launch gait_optimizer_node graph.launch.py (a full ROS 2 install)
        ('share/' + package_name + '/launch', glob.glob('launch/*.launch.py')),
    ],
    include_package_data=True,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gait optimizer maintainers',
    maintainer_email='maintainers@gait-optimizer.org',
    description='The four gait optimisers of Wehner and Bennewitz (2011) plus CMA-ES, the OptimizeGait action server, the optimize client, recording and replay.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'optimizer = gait_optimizer_node.optimizer_node:main',
            'graph = gait_optimizer_node.graph:main',
            'optimize = gait_optimizer_node.optimize_client:main',
            'replay = gait_optimizer_node.replay:main',
            'experiment = gait_optimizer_node.experiment:main',
            'margin = gait_optimizer_node.margin:main',
            'bag_info = gait_optimizer_node.bag_info:main',
        ],
    },
)
