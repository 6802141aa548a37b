"""Packaging of uav_relay_sim: ament_python, built by colcon; the metadata is in setup.cfg."""

from setuptools import setup

setup()
