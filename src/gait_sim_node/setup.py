import glob

from setuptools import find_packages, setup

package_name = 'gait_sim_node'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # the MJCF model also under share/ (ROS convention: get_package_share_directory)
        ('share/' + package_name + '/models', sorted(glob.glob(package_name + '/models/*.xml'))),
    ],
    package_data={package_name: ['models/*.xml']},
    include_package_data=True,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gait optimizer maintainers',
    maintainer_email='maintainers@gait-optimizer.org',
    description='MuJoCo HOAP-2 model, central pattern generator gait, trial execution and the simulator node.',
    license='Apache-2.0',
    entry_points={
        # light entry modules: Ctrl-C is handled before the heavy imports (spin.launch, issue 10)
        'console_scripts': [
            'sim = gait_sim_node.entry_points:sim',
            'render = gait_sim_node.entry_points:render',
        ],
    },
)
