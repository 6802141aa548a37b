"""Packaging of uav_bringup: an ament_python package built by colcon."""

from setuptools import find_packages, setup

package_name = 'uav_bringup'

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
    maintainer='uav-relay-marl maintainers',
    maintainer_email='maintainers@uav-relay-marl.org',
    description='Bring-up: the swarm launcher, monitor, mission plots, uav_evaluate, planner.',
    license='Apache-2.0',
    entry_points={
        # One executable per node or tool, named as its module; a node <x>_node is named <x>.
        'console_scripts': [
            'monitor_node = uav_bringup.monitor_node:main',
            'uav_evaluate = uav_bringup.uav_evaluate:main',
            'uav_swarm = uav_bringup.uav_swarm:main',
        ],
    },
)
