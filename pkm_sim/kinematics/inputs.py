"""Checks of the inputs of the kinematic functions: finite 3-vectors, branch signs and the sliders' stroke."""
from __future__ import annotations

import numpy as np

from ..robot import RobotDescription

__all__ = ["STROKE_TOL"]


#: m, tolerance on the stroke check (slack for numerical drift of a simulated zeta).
STROKE_TOL = 1e-9


def _vector(value, name: str, batch: bool = False) -> np.ndarray:
    """A finite float array of shape (3,) (or (..., 3) if ``batch``), else ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    shape_ok = (arr.ndim >= 1 and arr.shape[-1] == 3) if batch else arr.shape == (3,)
    if not shape_ok:
        want = "(..., 3)" if batch else "(3,)"
        raise ValueError(f"{name}: expected an array of shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        first = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"{name}: every entry must be finite, got {float(arr[first])!r} at index {first}")
    return arr


def _branches(robot: RobotDescription, branches) -> np.ndarray:
    """Branch signs (3,) of +1/-1; ``None`` means ``robot.default_branches``."""
    if branches is None:
        branches = robot.default_branches
    arr = np.asarray(branches, dtype=float)
    if arr.shape != (3,) or not np.all((arr == 1.0) | (arr == -1.0)):
        raise ValueError(f"branches: expected three signs, each +1 or -1 (one per chain), got {branches!r}")
    return arr


def _check_stroke(robot: RobotDescription, zeta: np.ndarray) -> None:
    """Raise ValueError if a slider position is outside its chain's range (see module doc)."""
    limits = robot.zeta_limits
    bad = (zeta < limits[:, 0] - STROKE_TOL) | (zeta > limits[:, 1] + STROKE_TOL)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        i = int(idx[-1])
        value = float(zeta[tuple(idx)])
        lo, hi = (float(v) for v in limits[i])
        kind = "active slider, stroke/2" if robot.prismatic_active[i] else "locked slider"
        raise ValueError(
            f"zeta: chain {i + 1} of robot {robot.name!r} has zeta_{i + 1} = {value!r} m; valid: "
            f"[{lo!r}, {hi!r}] m ({kind}); pass check_stroke=False to evaluate the bare geometry"
        )


def _zeta(robot: RobotDescription, zeta, check_stroke: bool, batch: bool = False) -> np.ndarray:
    z = _vector(zeta, "zeta", batch=batch)
    if check_stroke:
        _check_stroke(robot, z)
    return z
