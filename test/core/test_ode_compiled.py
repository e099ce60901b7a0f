"""How ODE systems are bound to the compiled kernel: one generated module per system, named by
a hash of its sources (an edit never runs stale code), cached across processes (a new process
loads, it does not recompile), in a writable place."""

import importlib
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system
from robustness_ros.core.systems.ode import compiled
from test.ode_toys import decay_rhs, no_predicates

ROOT = Path(__file__).resolve().parents[2]


def test_systems_sharing_their_functions_share_the_compiled_module():
    plain = build_system(load_experiment("pendulum"))
    forced = build_system(load_experiment("forced_pendulum"))
    assert plain.kernels is forced.kernels           # the same rhs and predicates: one compile


def test_an_edited_source_gets_a_new_module(tmp_path, monkeypatch):
    source = textwrap.dedent("""
        from numba import njit

        @njit
        def rhs(t, y, p, out):
            out[0] = -y[0]

        @njit
        def predicates(t, y, p):
            return 0
    """)
    (tmp_path / "edited_system.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module("edited_system")
    before = compiled.source_key(module.rhs, module.predicates, "edited")
    (tmp_path / "edited_system.py").write_text(source.replace("-y[0]", "-2.0 * y[0]"))
    after = compiled.source_key(module.rhs, module.predicates, "edited")
    assert before != after
    assert compiled.source_key(decay_rhs, no_predicates, "a") == compiled.source_key(decay_rhs, no_predicates, "b")


def test_functions_must_be_module_level_njit_functions():
    local = njit(lambda t, y, p, out: None)
    with pytest.raises(TypeError, match="module-level"):
        compiled.kernels_for(local, no_predicates, "local")
    with pytest.raises(TypeError, match="@njit"):
        compiled.kernels_for(lambda t, y, p, out: None, no_predicates, "plain")


def test_kernel_dir_honours_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBUSTNESS_ODE_KERNELS", str(tmp_path / "kernels"))
    assert compiled.kernel_dir() == tmp_path / "kernels" and (tmp_path / "kernels").is_dir()


def test_a_new_process_loads_the_cache_instead_of_compiling():
    build_system(load_experiment("pendulum")).run_batch(np.zeros((2, 2)))      # warm, in this process
    code = textwrap.dedent("""
        import numpy as np
        from robustness_ros.core.model.experiment import load_experiment
        from robustness_ros.core.systems import build_system
        s = build_system(load_experiment("pendulum"))
        s.run_batch(np.zeros((2, 2)))
        stats = [getattr(s.kernels.module, n).stats for n in ("settle_fixed_point", "run_trials")]
        print(sum(len(st.cache_hits) for st in stats), sum(len(st.cache_misses) for st in stats))
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    hits, misses = map(int, out.stdout.split())
    assert (hits, misses) == (2, 0), out.stderr
