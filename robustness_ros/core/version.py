"""The package version (one place: setup.py, the logs and ``robustness_ros.__version__`` read it)."""

__version__ = "0.1.0"
