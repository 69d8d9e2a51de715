"""The worked examples in the docstrings of the central functions run and give the stated output."""
from __future__ import annotations

import doctest
import importlib

import pytest

#: module -> the functions whose docstring carries a worked example (each must have one)
EXAMPLES = {
    "pkm_sim.kinematics.ik": ("inverse_kinematics",),
    "pkm_sim.kinematics.jacobians": ("normalized_A_rows",),
    "pkm_sim.kinematics.singularity": ("type2_margin",),
    "pkm_sim.dynamics.inertia": ("mass_matrix",),
    "pkm_sim.dynamics.constraints": ("constraints",),
    "pkm_sim.dynamics.inverse": ("inverse_dynamics",),
    "pkm_sim.integrators": ("make_integrator",),
    "pkm_sim.simulator": ("Simulator.step",),
    "pkm_ros.colours": ("margin_colour",),
    "pkm_sim.disturbance": ("Disturbance.factor",),
    "pkm_sim.ros.efforts": ("EffortInput.parse",),
    "pkm_sim.sim_time": ("seconds_to_ns", "period_ns"),
    "pkm_sim.run_control": ("RunControl", "EffortWatch", "StartGate"),
    "pkm_sim.period_clock": ("PeriodClock.summary",),
    "pkm_control.pid": ("VectorPid.compute",),
    "pkm_planner.trajectory": ("quintic",),
    "pkm_planner.setpoints": ("Planner.setpoint",),
}


@pytest.mark.parametrize("module", sorted(EXAMPLES))
def test_docstring_examples(module):
    mod = importlib.import_module(module)
    tests = {t.name.split(".", len(module.split(".")))[-1]: t
             for t in doctest.DocTestFinder().find(mod, module) if t.examples}
    missing = [name for name in EXAMPLES[module] if name not in tests]
    assert not missing, f"{module}: no worked example in {missing}"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for t in tests.values():
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0 and result.attempted >= len(EXAMPLES[module])
