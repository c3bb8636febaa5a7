"""Conversion between ROS messages and the core (no rclpy import: classes are passed in)."""

from .messages import MessageTypes, seconds_to_stamp

__all__ = ["MessageTypes", "seconds_to_stamp"]
