from setuptools import find_packages, setup

package_name = 'gait_recorder'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gait optimizer maintainers',
    maintainer_email='maintainers@gait-optimizer.org',
    description='Run recording: the run recorder node, rosbag2 bags (MCAP, sqlite3) via rosbags, bag_info and replay.',
    license='Apache-2.0',
    entry_points={
        # light entry modules: Ctrl-C is handled before the heavy imports (gait_sim_node.spin.launch_cli)
        'console_scripts': [
            'replay = gait_recorder.entry_points:replay',
            'bag_info = gait_recorder.entry_points:bag_info',
        ],
    },
)
