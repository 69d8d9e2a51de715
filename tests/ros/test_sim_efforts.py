"""The simulator node's effort input (pkm_sim.ros.efforts): by actuator name, checked and clamped."""
from __future__ import annotations

import math

import numpy as np
import pytest


def test_effort_input_maps_names_refuses_and_clamps():
    """pkm_sim.ros.efforts (the simulator node's effort parsing): by name into actuator order, the
    rest 0; unknown or repeated names, a wrong count and non-finite values refused with the reason;
    values beyond the limits clamped, the asked ones returned for the warning."""
    from pkm_sim.ros.efforts import EffortInput

    inp = EffortInput(np.array([1.0, 2.0, 3.0, 10.0, 20.0, 30.0]))
    out, asked = inp.parse(["zeta_3", "theta_2"], np.array([5.0, -1.5]))
    assert out.tolist() == [0.0, -1.5, 0.0, 0.0, 0.0, 5.0] and asked is None
    out, asked = inp.parse([], np.array([2.0, -3.0, 0.0, 0.0, 25.0, 0.0]))  # no names: actuator order
    assert out.tolist() == [1.0, -2.0, 0.0, 0.0, 20.0, 0.0] and asked.tolist() == [2.0, -3.0, 0.0, 0.0, 25.0, 0.0]
    for names, e, why in ((["theta_1", "beta_1"], [0.0, 0.0], "valid names are"),
                          (["theta_1", "theta_1"], [0.0, 0.0], "valid names are"),
                          (["theta_1"], [0.0, 0.0], "2 efforts for 1 actuators"),
                          ([], [0.0] * 5, "5 efforts for 6 actuators"),
                          (["theta_1"], [math.nan], "non-finite efforts")):
        with pytest.raises(ValueError, match=why):
            inp.parse(names, np.array(e))
