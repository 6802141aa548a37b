"""Packaging of uav_common: an ament_python package built by colcon."""

from setuptools import find_packages, setup

package_name = 'uav_common'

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
    description='Shared plumbing: config schemas and registry, graph contract, messages, bags.',
    license='Apache-2.0',
    # A library: no executables of its own.
    entry_points={'console_scripts': []},
)
