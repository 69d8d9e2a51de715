"""Numerical forward kinematics (eq. 6): Newton on the loop closure, and every assembly mode of a
configuration by the two-circle construction of chains 1 and 2 and a bracketing search on chain 3."""
from __future__ import annotations

import math

import numpy as np

from ..errors import ConvergenceError
from ..numerics import wrap_angle
from ..robot import RobotDescription
from .geometry import _HALF_PI, _base_points, _e, _platform_points
from .inputs import _vector, _zeta

__all__ = ["loop_residuals", "forward_kinematics", "only_assembly_mode_near", "assembly_modes"]


def _elbows(robot: RobotDescription, theta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    return _base_points(robot, zeta) + robot.l2 * _e(theta)


def _loop(robot: RobotDescription, pose: np.ndarray, elbows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half squared loop residual g_i = (|C_i - B_i|^2 - l3^2)/2 (m^2) and its Jacobian dg/dX (3, 3).

    dg_i/dX = [d_x, d_y, h d . e(alpha + gamma_i + pi)] with d = C_i - B_i; at a
    solution d = l3 e(beta_i), so the Jacobian is A of eq. 7.
    """
    d = _platform_points(robot, pose) - elbows
    g = 0.5 * (np.sum(d**2, axis=-1) - robot.l3**2)
    de = robot.h * _e(pose[2] + robot.gamma + math.pi)  # d/dalpha of h e(alpha + gamma + pi/2)
    jac = np.column_stack([d[:, 0], d[:, 1], np.sum(d * de, axis=-1)])
    return g, jac


def loop_residuals(robot: RobotDescription, pose, theta, zeta, *, check_stroke: bool = True) -> np.ndarray:
    """Eq. 6 (corrected): |C_i - B_i| - l3 per chain, m, shape (3,); zero when the loops close."""
    X = _vector(pose, "pose")
    th = _vector(theta, "theta")
    z = _zeta(robot, zeta, check_stroke)
    d = _platform_points(robot, X) - _elbows(robot, th, z)
    return np.hypot(d[:, 0], d[:, 1]) - robot.l3


def forward_kinematics(
    robot: RobotDescription,
    theta,
    zeta,
    guess,
    *,
    tol: float = 1e-12,
    max_iter: int = 50,
    check_stroke: bool = True,
) -> np.ndarray:
    """Eq. 6 (with the missing alpha restored): the pose [x, y, alpha] (m, m, rad) for theta (3,) rad and zeta (3,) m.

    Newton's method from ``guess`` (m, m, rad) on g_i = (|C_i - B_i|^2 - l3^2)/2
    with the analytic Jacobian (A of eq. 7 at the solution) and step halving
    when a step does not reduce |g|.  Converged when max_i ||C_i - B_i| - l3| <= ``tol`` (m).
    The solution is the assembly mode Newton reaches from the guess (see
    :func:`assembly_modes` for all of them).  alpha is not wrapped: it stays on
    the 2 pi branch of the guess.

    Raises :class:`~pkm_sim.errors.ConvergenceError` after ``max_iter`` iterations,
    when no step along the Newton direction reduces |g| (a local minimum that is
    not a solution), or if the Jacobian becomes singular.
    """
    th = _vector(theta, "theta")
    z = _zeta(robot, zeta, check_stroke)
    X = _vector(guess, "guess").copy()
    if not (tol > 0.0 and math.isfinite(tol)):
        raise ValueError(f"tol: expected a finite number > 0 (m), got {tol!r}")
    elbows = _elbows(robot, th, z)
    g, jac = _loop(robot, X, elbows)
    reason = f"{max_iter} Newton iterations"
    for _ in range(max_iter + 1):
        err = float(np.max(np.abs(np.sqrt(np.maximum(2.0 * g + robot.l3**2, 0.0)) - robot.l3)))
        if err <= tol:
            return X
        try:
            step = np.linalg.solve(jac, g)
        except np.linalg.LinAlgError:
            reason = "a singular Jacobian"
            break
        # step halving keeps Newton from leaping to a far assembly mode
        lam, norm0 = 1.0, float(np.linalg.norm(g))
        g_new, jac_new = _loop(robot, X - step, elbows)
        while np.linalg.norm(g_new) >= norm0 and lam >= 1e-6:
            lam *= 0.5
            g_new, jac_new = _loop(robot, X - lam * step, elbows)
        if lam < 1e-6:
            reason = "a local minimum of the residual that is not a solution"
            break
        X, g, jac = X - lam * step, g_new, jac_new
    raise ConvergenceError(
        f"forward kinematics did not converge (stopped by {reason}): loop residual {err!r} m > tol {tol!r} m "
        f"at {X.tolist()!r} (theta = {th.tolist()!r} rad, zeta = {z.tolist()!r} m, guess = "
        f"{np.asarray(guess).tolist()!r}); the actuators may admit no assembly, or the guess is too far"
    )


def _two_circle_positions(robot: RobotDescription, alpha: np.ndarray, elbows: np.ndarray):
    """Platform centre for orientation(s) ``alpha`` closing chains 1 and 2.

    |C_i - B_i| = l3 puts [x, y] on a circle of radius l3 around P_i = B_i - h e(alpha + gamma_i + pi/2).
    Returns the two intersections X_+, X_- (..., 2) of the circles of chains 1
    and 2 and the value k^2 = l3^2 - |P_2 - P_1|^2 / 4 (they exist where k^2 >= 0).
    """
    p = elbows - robot.h * _e(alpha[..., None] + robot.gamma + _HALF_PI)  # (..., 3, 2)
    mid = 0.5 * (p[..., 0, :] + p[..., 1, :])
    u = p[..., 1, :] - p[..., 0, :]
    dist = np.hypot(u[..., 0], u[..., 1])
    k2 = robot.l3**2 - 0.25 * dist**2
    k = np.sqrt(np.maximum(k2, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.stack([-u[..., 1], u[..., 0]], axis=-1) / dist[..., None]
    return mid + k[..., None] * n, mid - k[..., None] * n, k2, p


def _chain3_residual(robot: RobotDescription, alpha, elbows: np.ndarray, sign: float):
    """g_3 (m^2) on circle-intersection branch ``sign`` (+1/-1) of chains 1-2 at ``alpha`` (rad)."""
    xp, xm, k2, p = _two_circle_positions(robot, np.asarray(alpha, dtype=float), elbows)
    xy = xp if sign > 0 else xm
    d = xy - p[..., 2, :]
    return 0.5 * (np.sum(d**2, axis=-1) - robot.l3**2), k2


def _assembly_brackets(robot: RobotDescription, elbows: np.ndarray, n_alpha: int, alpha_range):
    """The grid cells of :func:`assembly_modes` where chain 3's residual changes sign on a branch of chains
    1-2 ((sign, a0, a1) brackets), the grid, the cells where the circles of chains 1 and 2 stop meeting
    ((sign, j)), the residual on the grid per branch and where the circles meet."""
    if int(n_alpha) < 16:
        raise ValueError(f"n_alpha: expected an integer >= 16, got {n_alpha!r}")
    grid = np.linspace(-math.pi, math.pi, int(n_alpha) + 1)
    if alpha_range is not None:
        lo, hi = (float(v) for v in alpha_range)
        j0 = max(int(np.searchsorted(grid, lo, side="right")) - 1, 0)
        j1 = min(int(np.searchsorted(grid, hi, side="left")), grid.size - 1)
        grid = grid[j0:j1 + 1]
    k2 = _two_circle_positions(robot, grid, elbows)[2]
    ok = k2 >= 0.0  # orientations where the circles of chains 1 and 2 meet
    brackets: list[tuple[float, float, float]] = []
    edges: list[tuple[float, int]] = []
    f_of = {}
    for sign in (1.0, -1.0):
        f = f_of[sign] = _chain3_residual(robot, grid, elbows, sign)[0]
        both = ok[:-1] & ok[1:]
        for j in np.flatnonzero(both & ((f[:-1] == 0.0) | (f[:-1] * f[1:] < 0.0))):
            brackets.append((sign, grid[j], grid[j + 1]))
        edges += [(sign, int(j)) for j in np.flatnonzero(ok[:-1] != ok[1:])]
    return brackets, grid, edges, f_of, ok


def only_assembly_mode_near(robot: RobotDescription, theta, zeta, pose, alpha_range: tuple[float, float], *,
                            n_alpha: int = 3600) -> bool:
    """True if, for the actuators theta (3,) rad and zeta (3,) m, the scan of :func:`assembly_modes`
    over ``alpha_range`` (rad) meets no mode but the one of ``pose`` (m, m, rad; an assembly of those
    actuators): a single sign change, in the cell of the pose's orientation on its branch, and no edge
    of the circles' domain.  False where another mode may lie there (then :func:`assembly_modes` says)."""
    th = _vector(theta, "theta")
    z = _vector(zeta, "zeta")
    X = _vector(pose, "pose")
    elbows = _elbows(robot, th, z)
    brackets, _, edges, _, _ = _assembly_brackets(robot, elbows, n_alpha, alpha_range)
    if edges or len(brackets) != 1:
        return False
    sign, a0, a1 = brackets[0]
    al = float(wrap_angle(X[2]))
    if not a0 <= al <= a1:
        return False
    xp, xm, _, _ = _two_circle_positions(robot, np.array(al), elbows)
    mine = 1.0 if np.hypot(*(xp - X[:2])) <= np.hypot(*(xm - X[:2])) else -1.0
    return mine == sign


def assembly_modes(
    robot: RobotDescription,
    theta,
    zeta,
    *,
    n_alpha: int = 3600,
    tol: float = 1e-12,
    check_stroke: bool = True,
    alpha_range: tuple[float, float] | None = None,
) -> np.ndarray:
    """All assembly modes: every pose (n, 3) (m, m, rad, alpha wrapped) with |C_i - B_i| = l3 for i = 1, 2, 3.

    For fixed actuators theta (3,) rad and zeta (3,) m the elbows B_i are known.
    For each orientation alpha, chains 1 and 2 put [x, y] on two circles whose
    intersections are the two branches X_+(alpha), X_-(alpha); chain 3's residual
    g_3 is then a scalar function of alpha on each branch.  Sign changes on a
    grid of ``n_alpha`` orientations over [-pi, pi], including the ends of the
    intervals where the circles meet, are bracketed and refined with Brent's
    method, then polished by :func:`forward_kinematics` and deduplicated.
    A planar 3-RRR-type mechanism has at most 6 real modes.  Double roots
    (modes exactly on a type-II singularity) may be missed.  Returns shape
    (0, 3) if the actuators admit no assembly; rows sorted by alpha.  ``alpha_range`` (lo, hi) (rad,
    within [-pi, pi]) scans only the cells of that grid which meet [lo, hi]: the same modes there,
    for a fraction of the cost.
    """
    from scipy.optimize import brentq  # imported here: scipy.optimize is slow to import

    th = _vector(theta, "theta")
    z = _zeta(robot, zeta, check_stroke)
    elbows = _elbows(robot, th, z)
    brackets, grid, edges, f_of, ok = _assembly_brackets(robot, elbows, n_alpha, alpha_range)
    for sign, j in edges:
        # the circles stop meeting inside this cell: bracket up to the exact edge
        a0, a1 = grid[j], grid[j + 1]
        edge = brentq(lambda al: _two_circle_positions(robot, np.array(al), elbows)[2], a0, a1, xtol=1e-15)
        inside, f_in = (a0, f_of[sign][j]) if ok[j] else (a1, f_of[sign][j + 1])
        f_edge = float(_chain3_residual(robot, edge, elbows, sign)[0])
        if f_in * f_edge <= 0.0:
            brackets.append((sign, min(inside, edge), max(inside, edge)))
    modes: list[np.ndarray] = []
    for sign, a0, a1 in brackets:
        def fa(al: float, sign: float = sign) -> float:
            return float(_chain3_residual(robot, al, elbows, sign)[0])

        try:
            al = a0 if fa(a0) == 0.0 else brentq(fa, a0, a1, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        except ValueError:  # edge of the circles' domain rounded the wrong way
            continue
        xp, xm, _, _ = _two_circle_positions(robot, np.array(al), elbows)
        guess = np.array([*(xp if sign > 0 else xm), al])
        try:
            X = forward_kinematics(robot, th, z, guess, tol=tol, check_stroke=False)
        except ConvergenceError:
            X = guess  # Newton failed (A nearly singular): keep Brent's root if it closes the loops
        X[2] = float(wrap_angle(X[2]))
        if np.linalg.norm(X[:2] - guess[:2]) > 1e-6 or abs(float(wrap_angle(X[2] - al))) > 1e-6:
            X = guess  # Newton left the bracketed root for another mode: same fallback
        d = _platform_points(robot, X) - elbows
        if np.max(np.abs(np.hypot(d[:, 0], d[:, 1]) - robot.l3)) > 1e-10:
            continue
        if all(np.linalg.norm(X[:2] - m[:2]) > 1e-8 or abs(float(wrap_angle(X[2] - m[2]))) > 1e-8 for m in modes):
            modes.append(X)
    if not modes:
        return np.zeros((0, 3))
    out = np.array(modes)
    return out[np.argsort(out[:, 2])]
