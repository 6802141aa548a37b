"""Packaging of uav_tools: ament_python, built by colcon; the metadata is in setup.cfg."""

from setuptools import setup

setup()
