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
    description='The four gait optimisers of Wehner and Bennewitz (2011) plus CMA-ES, the OptimizeGait action server, the optimize client, the graph launcher and the offline studies.',
    license='Apache-2.0',
    entry_points={
        # light entry modules: Ctrl-C is handled before the heavy imports (gait_sim_node.spin.launch)
        'console_scripts': [
            'optimizer = gait_optimizer_node.entry_points:optimizer',
            'graph = gait_optimizer_node.entry_points:graph',
            'optimize = gait_optimizer_node.entry_points:optimize',
            'replay = gait_optimizer_node.entry_points:replay',
            'experiment = gait_optimizer_node.entry_points:experiment',
            'margin = gait_optimizer_node.entry_points:margin',
            'bag_info = gait_optimizer_node.entry_points:bag_info',
            'calibrate = gait_optimizer_node.entry_points:calibrate',
        ],
    },
)
