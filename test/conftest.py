"""Test-wide settings: DDS stays on loopback and in a domain of its own.

Every test session picks a ROS_DOMAIN_ID from its process id (0-101 are valid), so two
suites running at once on this machine do not see each other's nodes; subprocess nodes
inherit it through the environment.
"""

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
os.environ.setdefault("MPLBACKEND", "Agg")
