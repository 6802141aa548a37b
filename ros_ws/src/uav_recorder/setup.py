"""Packaging of uav_recorder: ament_python, built by colcon; the metadata is in setup.cfg."""

from setuptools import setup

setup()
