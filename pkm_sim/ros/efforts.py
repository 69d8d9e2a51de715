"""The actuator efforts a simulator takes, from a message's names and values (ROS-free).

Efforts come by actuator name (:data:`pkm_sim.robot.ACTUATOR_NAMES`, any subset in any order,
the rest 0; no names: the 6 in actuator order), N m on theta_i and N on zeta_i.  Non-finite
values and unknown or repeated names are refused; values beyond the robot's
``effort_limits`` are clamped (the simulator node warns, throttled).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from pkm_sim.robot import ACTUATOR_NAMES

__all__ = ["EffortInput"]


class EffortInput:
    """Efforts by name to the 6-vector in actuator order, clamped to ``limits`` (6,) (N m, N)."""

    def __init__(self, limits: np.ndarray) -> None:
        self.limits = np.asarray(limits, dtype=float)
        self._index: dict[tuple[str, ...], np.ndarray] = {}  # the valid name lists seen

    def parse(self, names: Sequence[str], e: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(the efforts (6,) in actuator order, clamped; the asked efforts if they were clamped, else None).

        ValueError with the reason if the message is refused.

        >>> inp = EffortInput(np.full(6, 10.0))
        >>> out, asked = inp.parse(["zeta_2", "theta_1"], np.array([20.0, -1.0]))
        >>> out.tolist(), asked.tolist()
        ([-1.0, 0.0, 0.0, 0.0, 10.0, 0.0], [-1.0, 0.0, 0.0, 0.0, 20.0, 0.0])
        """
        key = tuple(names)
        idx = self._index.get(key)
        if idx is None:
            if not names:
                idx = np.arange(6)
            else:
                if any(n not in ACTUATOR_NAMES for n in names) or len(set(names)) != len(names):
                    raise ValueError(f"names {list(names)}: valid names are {list(ACTUATOR_NAMES)}")
                idx = np.array([ACTUATOR_NAMES.index(n) for n in names])
            self._index[key] = idx
        if e.shape[0] != idx.shape[0] or (not names and e.shape[0] != 6):
            raise ValueError(f"{e.shape[0]} efforts for {len(names) or 6} actuators")
        if not np.all(np.isfinite(e)):
            raise ValueError(f"non-finite efforts {e.tolist()}")
        out = np.zeros(6)
        out[idx] = e
        lim = self.limits
        if np.any(np.abs(out) > lim):
            return np.clip(out, -lim, lim), out
        return out, None
