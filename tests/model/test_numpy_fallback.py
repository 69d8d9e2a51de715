"""Without numba the simulator and the controller's feed-forward run the numpy reference,
each with one warning naming what is slower.

Each case runs in a fresh interpreter in which ``import numba`` fails
(``sys.modules["numba"] = None``, what Python does for a module it cannot find).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import pkm_sim
from pkm_control.controller import Controller, ControllerConfig
from pkm_sim import dynamics as dy

ROOT = Path(__file__).resolve().parents[2]
X0 = (0.150, 0.000, math.radians(25.0))
ZETA = (0.10, -0.05, 0.02)
EFFORTS = [[0.2, -0.1, 0.05, 1.0, -2.0, 0.5], [-0.3, 0.2, 0.1, -1.5, 0.5, 2.0]] * 5  # N m, N; 10 periods

_CHILD = r"""
import json, math, sys, warnings
sys.modules["numba"] = None  # import numba now raises ImportError
import numpy as np
import pkm_sim
from pkm_control.controller import Controller, ControllerConfig
from pkm_sim import dynamics as dy

X0, ZETA, EFFORTS = json.loads(sys.argv[1])
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")  # every warning issued is recorded: "once" is the code's own
    sims = [pkm_sim.Simulator("3prrr", dt=1e-3) for _ in range(2)]  # the default backend, twice
    ref = pkm_sim.Simulator("3prrr", dt=1e-3, backend="numpy")
    for s in sims + [ref]:
        s.reset(X0, ZETA)
    runs = [[s.step(e) for e in EFFORTS] for s in sims + [ref]]
    q, qd, qdd = dy.complete_state(sims[0].robot, X0, (0.1, -0.05, 0.3), (0.5, 0.2, -1.0), ZETA)
    ffs = []
    for _ in range(2):
        c = Controller("3prrr", ControllerConfig(feedforward=True))
        ffs += [c.feedforward(q, qd, qdd).tolist() for _ in range(2)]
print(json.dumps({
    "warnings": [[w.category.__name__, str(w.message)] for w in caught],
    "backends": [s.backend for s in sims],
    "numba_blocked": sys.modules.get("numba", "absent") is None,
    "q": [[st.q.tolist() for st in run] for run in runs],  # per simulator: its states' q
    "qd": [[st.qd.tolist() for st in run] for run in runs],
    "ff": ffs,
}))
"""


def _run_without_numba(**env: str) -> dict:
    r = subprocess.run([sys.executable, "-c", _CHILD, json.dumps([X0, ZETA, EFFORTS])], cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": str(ROOT), **env},
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def _compiled_reference() -> tuple[np.ndarray, np.ndarray]:
    """The same runs here, where numba is present: the compiled kernels."""
    sim = pkm_sim.Simulator("3prrr", dt=1e-3)
    assert sim.backend == "fast"
    sim.reset(X0, ZETA)
    qs = np.array([sim.step(e).q for e in EFFORTS])
    c = Controller("3prrr", ControllerConfig(feedforward=True))
    q, qd, qdd = dy.complete_state(sim.robot, X0, (0.1, -0.05, 0.3), (0.5, 0.2, -1.0), ZETA)
    return qs, c.feedforward(q, qd, qdd)


def test_without_numba_the_numpy_reference_runs_with_one_warning_each():
    out = _run_without_numba()
    assert out["numba_blocked"]
    assert out["backends"] == ["numpy", "numpy"]  # backend "fast" requested (the default), numpy ran
    kinds = [w for w in out["warnings"] if w[0] == "NumpyFallbackWarning"]
    assert len(kinds) == 2, out["warnings"]  # one for the simulator, one for the feed-forward: not per instance
    sim_msg, ff_msg = (m for _, m in kinds)
    for msg in (sim_msg, ff_msg):
        assert msg.startswith("numba cannot be imported (")
        assert "pip install numba" in msg and "apt install python3-numba" in msg
    assert "the simulator steps with the numpy reference model" in sim_msg and "about 150 times slower" in sim_msg
    assert "feed-forward uses the numpy reference" in ff_msg and "about 3 times slower" in ff_msg
    # both default simulators ran the numpy reference itself: bit for bit backend="numpy"
    assert out["q"][0] == out["q"][1] == out["q"][2] and out["qd"][0] == out["qd"][2]
    # and the motion of the compiled kernels (same method; they agree to rounding, tests/model/test_fast.py)
    qs, ff = _compiled_reference()
    np.testing.assert_allclose(np.array(out["q"][0]), qs, rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.array(out["ff"]), np.tile(ff, (4, 1)), rtol=0, atol=1e-9 * max(1.0, np.abs(ff).max()))



_PLANNER_CHILD = r"""
import json, sys, warnings
sys.modules["numba"] = None
import numpy as np
from pkm_planner.setpoints import GridSetpoints, Planner
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    out = []
    for _ in range(2):
        p = Planner("3prrr", strategy="gradient")
        g = GridSetpoints(p, 200_000)
        out.append([g.get(k).position.tolist() for k in range(0, 400, 40)])
    integration = p.strategy.integration
print(json.dumps({"warnings": [[w.category.__name__, str(w.message)] for w in caught], "positions": out,
                  "integration": integration}))
"""


def test_without_numba_the_planner_integrates_the_flow_in_python_with_one_warning():
    """The planner's gradient flow and setpoints without numba: the readable Python integration and the
    numpy completion, one warning saying so; the setpoints are those of the compiled path to rounding."""
    r = subprocess.run([sys.executable, "-c", _PLANNER_CHILD], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["integration"] == "python"
    kinds = [m for c, m in out["warnings"] if c == "NumpyFallbackWarning"]
    assert len(kinds) == 1 and "gradient flow (eq. 22) integrates in Python" in kinds[0], out["warnings"]
    from pkm_planner.setpoints import GridSetpoints, Planner

    g = GridSetpoints(Planner("3prrr", strategy="gradient"), 200_000)
    ref = [g.get(k).position.tolist() for k in range(0, 400, 40)]
    np.testing.assert_allclose(np.array(out["positions"][0]), np.array(ref), rtol=0, atol=1e-12)
    assert out["positions"][0] == out["positions"][1]
