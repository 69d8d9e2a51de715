"""The field ranges of the simulator's services (pkm_sim.service_limits), which the simulator and
``pkm`` both apply: each bad value refused with the reason."""
from __future__ import annotations

import math

from pkm_sim.service_limits import MAX_STEPS, check_disturbance, check_disturbance_id, check_steps


def test_service_field_ranges():
    assert check_steps(1) is None and check_steps(MAX_STEPS) is None
    for bad in (0, -5, 2**64 - 1, MAX_STEPS + 1, 1.5, True):
        assert check_steps(bad) and "steps" in check_steps(bad)
    assert check_disturbance_id(0) is None and check_disturbance_id(7) is None
    for bad in (-3, 2**32 - 1, 2**31):
        assert check_disturbance_id(bad)
    z = (0.0, 0.0, 0.0)
    assert check_disturbance(z, (0.0, 0.0, 0.1), -1.0, -1.0, 0.0) is None
    assert check_disturbance(z, (0.0, 0.0, 0.1), -1.0, 0.5, 0.0) is None
    assert "duration" in check_disturbance(z, (0.0, 0.0, 0.1), -1.0, 0.0, 0.0)
    assert "max_torque" in check_disturbance(z, (0.0, 0.0, 1e12), 0.0, -1.0, 0.0, 1000.0, 100.0)


def test_reset_request_fields_are_checked_with_the_reason():
    from pkm_sim.service_limits import check_reset

    assert check_reset([0.1, 0.0, 0.4], [0.0, 0.0, 0.0], [1, -1, 1]) is None
    assert check_reset([0.1, math.inf, 0.4], [0.0] * 3, [1, 1, 1]) == \
        "pose = [0.1, inf, 0.4]; valid: 3 finite numbers or empty"
    assert check_reset([0.1, 0.0, 0.4], [0.0] * 2, [1, 1, 1]) == "zeta = [0.0, 0.0]; valid: 3 finite numbers or empty"
    assert check_reset([0.1, 0.0, 0.4], [0.0] * 3, [1, 0, 1]) == "branches = [1, 0, 1]; valid: each +1 or -1"
