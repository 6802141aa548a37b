"""Packaging of uav_relay_sim: an ament_python package built by colcon."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'uav_relay_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='uav-relay-marl maintainers',
    maintainer_email='maintainers@uav-relay-marl.org',
    description='Batched world model of the UAV relay network under jamming, baselines, sim node.',
    license='Apache-2.0',
    entry_points={
        # One executable per node or tool, named as its module; a node <x>_node is named <x>.
        'console_scripts': [
            'recorder_node = uav_relay_sim.recorder_node:main',
            'sim_node = uav_relay_sim.sim_node:main',
            'uav_bag = uav_relay_sim.uav_bag:main',
        ],
    },
)
