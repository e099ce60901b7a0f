"""Regenerate rosdep-keys-jazzy.txt from a git checkout of ros/rosdistro.

    python test/data/make_rosdep_keys.py /path/to/rosdistro > test/data/rosdep-keys-jazzy.txt

A key is listed when `rosdep` on Ubuntu 24.04 (noble, Jazzy's Tier 1 platform) can resolve it:
- a key of rosdep/base.yaml, python.yaml or ruby.yaml (the default sources.list) whose rule
  for ubuntu:noble is not null, read as rosdep's get_rule_for_platform reads it (installer key
  first, then the codename or '*');
- a package of a repository with a `release` section in jazzy/distribution.yaml (what rosdep
  resolves to ros-jazzy-* through the rosdistro index).
"""

import subprocess
import sys
from pathlib import Path

import yaml

OS, CODENAME = "ubuntu", "noble"
INSTALLERS = ("apt", "pip", "gem", "npm", "source")  # the installers rosdep registers for Ubuntu
SOURCES = ("rosdep/base.yaml", "rosdep/python.yaml", "rosdep/ruby.yaml")


def resolves(rule):
    """True when the rule has a non-null entry for OS:CODENAME."""
    if not isinstance(rule, dict) or OS not in rule:
        return False
    data = rule[OS]
    if isinstance(data, dict) and not any(k in data for k in INSTALLERS):
        if CODENAME in data:
            data = data[CODENAME]
        elif "*" in data:
            data = data["*"]
        else:
            return False
    return data is not None


def main(checkout):
    root = Path(checkout)
    commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                            check=True).stdout.strip()
    keys = set()
    for source in SOURCES:
        rules = yaml.safe_load((root / source).read_text())
        keys |= {key for key, rule in rules.items() if resolves(rule)}
    distribution = yaml.safe_load((root / "jazzy" / "distribution.yaml").read_text())
    for name, repo in distribution["repositories"].items():
        if "release" in repo:
            keys |= set(repo["release"].get("packages", [name]))
    print(f"# rosdep keys that resolve for ROS 2 Jazzy on Ubuntu 24.04 (noble): {', '.join(SOURCES)} rules for"
          " ubuntu:noble and jazzy/distribution.yaml release packages")
    print(f"# source: https://github.com/ros/rosdistro at commit {commit} (test/data/make_rosdep_keys.py)")
    print("\n".join(sorted(keys)))


if __name__ == "__main__":
    main(sys.argv[1])
