from setuptools import find_packages, setup

package_name = 'mocap_preprocessor_node'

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
    description='Human motion capture import (BVH, MVNX), retargeting to the HOAP-2 and the paper preprocessing; publishes /human_reference.',
    license='Apache-2.0',
    entry_points={
        # light entry modules: Ctrl-C is handled before the heavy imports (gait_sim_node.spin.launch)
        'console_scripts': [
            'preprocessor = mocap_preprocessor_node.entry_points:preprocessor',
            'preprocess = mocap_preprocessor_node.entry_points:preprocess',
        ],
    },
)
