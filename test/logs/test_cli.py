"""`robustness inspect | plot | recover` through argparse, as the CLI owner wires them."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from robustness_ros.cli.log_commands import add_log_commands

from .synth import make_trials, write_run


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="robustness")
    add_log_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture(scope="module")
def log_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "run.mcap"
    write_run(path, make_trials(6, steps=30), mode="failures", decimation=2)
    return path


def test_inspect_summarises_the_run(log_path, capsys):
    assert run(["inspect", str(log_path), "--trials"]) == 0
    out = capsys.readouterr().out
    assert "experiment: synthetic_push   seed: 7" in out
    assert "parameters: kp=40, damping=0.25" in out
    assert "log mode: failures   decimation: 2" in out
    assert "trials: 6 (4 recovered, 2 failed)   trajectories: 2 (31 steps)" in out  # 16 + 15 kept of 31 and 30
    assert "outcomes: recovered 4, base_height 1, timeout 1" in out
    assert "closest failure at |u| = 0.5, statistical lower end 0.5 (the run did not finish)" in out
    lines = [line.split() for line in out.splitlines() if line.startswith("      ")]
    assert [int(cols[0]) for cols in lines if cols[0].isdigit() and len(cols) > 6] == list(range(6))


def test_plot_writes_a_png(log_path, tmp_path, capsys):
    out = tmp_path / "t1.png"
    assert run(["plot", str(log_path), "--trial", "1", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    # default name next to the log
    assert run(["plot", str(log_path), "--trial", "4", "--velocity"]) == 0
    assert (log_path.parent / "run-trial4.png").stat().st_size > 20_000


@pytest.mark.parametrize("argv,message", [
    (["plot", "{log}", "--trial", "0"], "trial 0 has no recorded trajectory (the trial recovered"),
    (["plot", "{log}", "--trial", "42"], "no trial 42"),
    (["inspect", "{dir}/missing.mcap"], "missing.mcap: no such file"),
    (["inspect", "{dir}/junk.mcap"], "not an MCAP file"),
    (["recover", "{dir}/junk.mcap"], "nothing to recover"),
    (["plot", "{log}", "--trial", "1", "--out", "{dir}/junk.mcap/x.png"], "cannot write the plot"),
])
def test_bad_input_is_one_line_and_exit_2(log_path, tmp_path, capsys, argv, message):
    (tmp_path / "junk.mcap").write_text("junk")
    argv = [a.format(log=log_path, dir=tmp_path) for a in argv]
    assert run(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"robustness {argv[0]}: error: ") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_recover_cli(log_path, tmp_path, capsys):
    cut = tmp_path / "cut.mcap"
    data = log_path.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert run(["inspect", str(cut)]) == 2
    assert "robustness recover" in capsys.readouterr().err
    fixed = tmp_path / "fixed.mcap"
    assert run(["recover", str(cut), "--out", str(fixed)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{fixed}: ") and "complete trials" in out and "torn tail" in out
    assert run(["inspect", str(fixed)]) == 0
    assert "experiment: synthetic_push" in capsys.readouterr().out


def test_plot_robot_draws_a_real_laikago_trial_from_its_tf(tmp_path, capsys):
    """`robustness plot LOG --trial K --robot` on a real log: the link frames the log holds,
    composed to world poses, are a standing quadruped at t = 0 (trunk ~0.35 m up, toes on the
    ground); the picture is written. A log without link frames is a one-line error."""
    import numpy as np

    from robustness_ros.core.analysis.robot_view import robot_snapshots
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.logs.reader import open_log
    from robustness_ros.core.minrad.run import MinRadRun

    with SerialPool() as pool:
        result = MinRadRun.from_request("laikago_push", samples=2, iterations=1, seed=0,
                                        log_directory=str(tmp_path)).execute(pool)
    with open_log(result.log_path) as log:
        failed = next(t.trial_id for t in log.trials if not t.recovered)
        traj = log.trajectory(failed)
    _, world = robot_snapshots(traj)
    toes = [i for i, name in enumerate(traj.links) if name.startswith("toe")]
    assert 0.3 < world[0, 0, 2] < 0.4
    assert np.all(np.abs(world[0, toes, 2]) < 0.05)
    out = tmp_path / "robot.png"
    assert run(["plot", result.log_path, "--trial", str(failed), "--robot", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"
    with SerialPool() as pool:  # an ODE system draws no robot: its log has no link frames
        ode = MinRadRun.from_request("pendulum", samples=2, iterations=1, seed=0,
                                     log_directory=str(tmp_path / "ode")).execute(pool)
    assert run(["plot", ode.log_path, "--trial", "0", "--robot", "--out", str(tmp_path / "x.png")]) == 2
    assert "has no link frames (/tf)" in capsys.readouterr().err


def test_inspect_says_how_the_run_ended_with_units(tmp_path, capsys):
    """A finished and a cancelled real run: `run:` says which (a log without /summary: did not
    finish, above), and the values carry the experiment's units."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    paths = {}
    for ending, stop_after in (("finished", None), ("cancelled", 5)):
        run_ = MinRadRun.from_request("pendulum", {"damping": 1.5}, samples=4, iterations=3, seed=2,
                                      log_mode="trials", log_directory=str(tmp_path / ending))
        trials: list = []

        def stop(trials=trials, after=stop_after):
            return after is not None and len(trials) >= after

        with SerialPool() as pool:
            run_.execute(pool, on_trial=trials.append, should_stop=stop)
        paths[ending] = run_.log_path
    assert run(["inspect", paths["finished"], "--trials"]) == 0
    out = capsys.readouterr().out
    assert "run: finished" in out
    assert "parameters: damping=1.5 N m s/rad" in out
    assert " rad/s" in out and "upper end: R* <= " in out and " rad, velocity = " in out
    assert run(["inspect", paths["cancelled"]]) == 0
    assert "run: cancelled" in capsys.readouterr().out
