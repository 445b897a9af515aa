from setuptools import find_packages, setup

package_name = 'stability_monitor_node'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    include_package_data=True,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gait optimizer maintainers',
    maintainer_email='maintainers@gait-optimizer.org',
    description='Fall detection and foot-pressure regularity verdicts for every simulated run.',
    license='Apache-2.0',
    entry_points={
        # light entry modules: Ctrl-C is handled before the heavy imports (gait_sim_node.spin.launch)
        'console_scripts': [
            'monitor = stability_monitor_node.entry_points:monitor',
            # moved to gait_optimizer_node (issue 10); this one says so
            'calibrate = stability_monitor_node.entry_points:calibrate',
        ],
    },
)
