"""pybullet's C banner (``pybullet build time``, ``argv[0]=``) reaches neither stdout nor
stderr: not at import, not at connect, not from pool workers, not from the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BANNER = ("pybullet build time", "argv[0]=")

SCRIPT = """
from robustness_ros.core.evaluation import ProcessPool
from robustness_ros.core.minrad.run import MinRadRun
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

system = build_system(load_experiment("bullet_pendulum"))   # import and connect in this process
print("built", flush=True)
with ProcessPool(2) as pool:                                # and in two workers
    MinRadRun.from_request("bullet_pendulum", samples=2, iterations=1, log_mode="off").execute(pool)
print("done", flush=True)
"""


def test_no_banner_from_this_process_or_its_workers():
    out = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["built", "done"], out.stdout
    for text in BANNER:
        assert text not in out.stdout + out.stderr


def test_output_written_before_a_silenced_section_is_kept():
    script = ("import sys; print('before', flush=False); sys.stderr.write('err\\n')\n"
              "from robustness_ros.core.systems.bullet.quiet import quiet_c_output\n"
              "with quiet_c_output():\n    import os; os.write(1, b'hidden\\n')\n"
              "print('after')")
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.stdout == "before\nafter\n" and out.stderr == "err\n", (out.stdout, out.stderr)
