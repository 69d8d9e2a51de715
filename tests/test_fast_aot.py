"""The ahead-of-time kernels (pkm_sim.fast_aot): built by the set-up, used by default, the
JIT's results bit for bit, never stale, and a start that imports neither numba nor LLVM."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pkm_sim
from pkm_sim import dynamics as dy
from pkm_sim import fast, fast_aot, fast_stepper
from pkm_sim.fast_layout import S0, ST_SIZE

ROOT = Path(__file__).resolve().parents[1]


def _module():
    mod = fast_aot.load()
    assert mod is not None, (f"no ahead-of-time module for the current sources at {fast_aot.module_path()}: "
                             "the set-up builds it (python -m pkm_sim.fast_warmup)")
    return mod


def test_the_set_up_built_the_module_outside_the_source_tree_and_the_stepper_uses_it():
    _module()
    path = fast_aot.module_path().resolve()
    assert ROOT not in path.parents or Path(sys.prefix).resolve() in path.parents
    assert os.environ.get("PKM_SIM_AOT", "1") == "0" or fast_stepper.kernels().source == "aot"


@pytest.mark.parametrize("name, integrator", [("3prrr", "kkt_rk4"), ("prrr_2rrr", "kkt_rk4"), ("3rrr", "bdf2"),
                                              ("2prrr_rrr", "bdf1")])
def test_aot_and_jit_kernels_agree_bit_for_bit(name, integrator):
    """Same functions, two compilers: every state block of a 200-period run with efforts
    that jump each period is identical, and so is a failing step's status."""
    robot = pkm_sim.load_robot(name)
    aot = _module()
    jit_step, jit_out, jit_load = fast.jit_kernels()
    zeta = np.where(robot.locked, 0.0, [0.04, -0.03, 0.02])
    q, qd, _ = dy.complete_state(robot, (0.02, -0.01, 0.3), (0.05, -0.02, 0.4), (0, 0, 0), zeta,
                                 np.where(robot.locked, 0.0, [0.1, -0.1, 0.05]))
    rng = np.random.default_rng(7)
    efforts = rng.normal(0, [0.3, 0.3, 0.3, 2.0, 2.0, 2.0], (200, 6))
    wrench = np.array([0.1, -0.2, 0.05])
    blocks = []
    for step_out, load in ((aot.step_out_kernel, aot.load_kernel), (jit_out, jit_load)):
        st = fast_stepper.FastStepper(robot, integrator, 1e-3, 2)
        w = st._w
        z12 = np.zeros(12)
        assert load(w, 0.0, q, qd, z12, np.zeros(9), z12, z12, 0.0, z12, False, np.zeros(6), np.zeros(3), True) == 0
        pool = np.empty((len(efforts), ST_SIZE))
        for k, e in enumerate(efforts):
            assert step_out(w, e, wrench, pool, k) == 0
        bad = np.full(6, np.nan)
        status = step_out(w, bad, wrench, pool, 0)
        blocks.append((pool, status, w[S0:S0 + ST_SIZE].copy()))
    np.testing.assert_array_equal(blocks[0][0], blocks[1][0])
    assert blocks[0][1] == blocks[1][1] == 4  # non-finite effort, state kept
    np.testing.assert_array_equal(blocks[0][2], blocks[1][2])


def test_an_edited_source_changes_the_module_name(tmp_path, monkeypatch):
    """The name hashes every kernel source: an edit can never load a stale module."""
    for f in fast_aot._SOURCES:
        shutil.copy(fast_aot._HERE / f, tmp_path / f)
    monkeypatch.setattr(fast_aot, "_HERE", tmp_path)
    same = fast_aot.module_name()
    (tmp_path / "fast.py").write_text((tmp_path / "fast.py").read_text() + "\n# edited\n")
    assert fast_aot.module_name() != same
    assert same == (monkeypatch.undo() or fast_aot.module_name())


def test_disabled_or_missing_module_falls_back_to_the_jit(monkeypatch, tmp_path):
    monkeypatch.setenv("PKM_SIM_AOT", "0")
    assert fast_aot.load() is None
    monkeypatch.setenv("PKM_SIM_AOT", "1")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # an empty cache: nothing built there
    assert fast_aot.load() is None


def test_a_start_imports_neither_numba_nor_llvm():
    """The cached start the user sees: import, construct, reset, first step, in a fresh process."""
    code = ("import sys, numpy as np, pkm_sim\n"
            "sim = pkm_sim.Simulator('3prrr', dt=1e-3)\n"
            "sim.reset((0.0, 0.0, 0.0), (0.10, -0.05, 0.02))\n"
            "s = sim.step(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))\n"
            "from pkm_sim import fast_stepper\n"
            "print(fast_stepper.kernels().source, 'numba' in sys.modules, 'llvmlite' in sys.modules, s.t)\n")
    env = {k: v for k, v in os.environ.items() if k != "PKM_SIM_AOT"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["aot", "False", "False", "0.001"]


def test_aot_dense_terms_are_the_jit_ones():
    """The controller's feed-forward kernel: M, b, G, Gdot qd, g identical from both compilers."""
    robot = pkm_sim.load_robot("2prrr_rrr")
    q, qd, _ = dy.complete_state(robot, (0.02, -0.01, 0.3), (0.05, -0.02, 0.4), (0, 0, 0), (0.03, -0.02, 0.0),
                                 (0.1, -0.1, 0.0))
    outs = []
    for kernel in (_module().dense_terms, fast.dense_terms):
        o = [np.zeros((12, 12)), np.zeros(12), np.zeros((6, 12)), np.zeros(6), np.zeros(6)]
        kernel(fast.pack_params(robot), q, qd, *o)
        outs.append(o)
    for a, b in zip(*outs):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(outs[0][0], dy.mass_matrix(robot, q), rtol=0, atol=1e-12)
