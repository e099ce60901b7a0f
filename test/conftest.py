"""Test-wide settings: DDS stays on loopback and in a domain of its own.

A test session claims a ROS_DOMAIN_ID (1-100) nobody else on this machine holds, with a lock
file, so two suites (or a suite and a demo) running at once never see each other's nodes;
subprocess nodes inherit it through the environment. Set ROBUSTNESS_TEST_DOMAIN_ID to force
one.
"""

import fcntl
import os
import tempfile

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MPLBACKEND", "Agg")


def _claim_domain() -> str:
    forced = os.environ.get("ROBUSTNESS_TEST_DOMAIN_ID")
    if forced:
        return forced
    start = os.getpid() % 100
    for k in range(100):
        domain = 1 + (start + k) % 100
        handle = open(os.path.join(tempfile.gettempdir(), f"robustness_ros_domain_{domain}.lock"), "w")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _claim_domain.handle = handle  # held (locked) for the whole session
        return str(domain)
    raise RuntimeError("no free ROS_DOMAIN_ID in 1-100 (100 test sessions at once?)")


os.environ["ROS_DOMAIN_ID"] = _claim_domain()
