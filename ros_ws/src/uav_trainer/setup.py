"""Packaging of uav_trainer: an ament_python package built by colcon."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'uav_trainer'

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
    description='Centralized critic, prioritized replay, CTDE learner and the trainer node.',
    license='Apache-2.0',
    entry_points={
        # One executable per node or tool, named as its module; a node <x>_node is named <x>.
        'console_scripts': [
            'trainer_node = uav_trainer.trainer_node:main',
            'uav_train = uav_trainer.uav_train:main',
        ],
    },
)
