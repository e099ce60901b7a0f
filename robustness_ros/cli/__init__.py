"""``robustness``: the command line over the core (no ROS graph needed)."""

from .main import main

__all__ = ["main"]
