"""The SLSQP solution of the max-min problem of the package docstring: starting points, refinement,
the robust phase for the deflected margins and the relax phase."""
from __future__ import annotations

import itertools
import math
import time
import warnings
from dataclasses import replace
from typing import Any

import numpy as np
from scipy.optimize import minimize

from pkm_sim.errors import UnreachablePoseError
from pkm_sim.robot import RobotDescription

from ..trajectory import PosePath, quintic
from .basis import ZetaProfile, design, path_moves
from .options import OptimizationResult, OptimizerOptions
from .samples import ProfileSamples

__all__ = ["optimize", "robust_constant", "ROBUST_GRID"]


ROBUST_GRID = 9  #: values per active slider of the robust attempt's grid of constant positions


def robust_constant(smp: ProfileSamples, s1_eff: np.ndarray, act: np.ndarray, zlim: float, start) -> tuple:
    """(zeta (3,), its deflected margin, its margin): of the constant slider positions on a grid of
    :data:`ROBUST_GRID` values per active slider (within +-zlim; only ``start`` where one is imposed), the
    one that keeps the largest deflected margin over the samples, the legs' reach bound s1_eff (N, 1) kept
    (a position that misses it scores -1 - the miss)."""
    if start is not None:
        combos = np.asarray(start, dtype=float)[act][None, :]
    else:
        vals = zlim * np.linspace(-1.0, 1.0, ROBUST_GRID)
        vals[np.abs(vals) < 1e-15] = 0.0
        combos = np.array(list(itertools.product(vals, repeat=act.size)))
    C, Ns = combos.shape[0], smp.X.shape[0]
    Zc = np.zeros((C, 3))
    Zc[:, act] = combos
    big = smp.with_poses(np.repeat(smp.X, C, axis=0))
    Zt = np.tile(Zc, (Ns, 1))
    mg, _, s2, _, _ = big.evaluate(Zt, gradient=False)
    md = big.deflected(Zt, gradient=False)[0].min(axis=1).reshape(Ns, C)
    viol = np.maximum(s1_eff[:, :, None] - s2[:, act].reshape(Ns, C, act.size), 0.0).sum(axis=-1)
    score = np.where(viol > 0.0, -1.0 - viol, md).min(axis=0)
    j = int(np.argmax(score))
    return Zc[j], float(score[j]), float(mg.reshape(Ns, C)[:, j].min())


def _slsqp(fun, jac, x0: np.ndarray, bounds: list, constraints: list, opts: OptimizerOptions):
    """scipy's SLSQP from ``x0`` (its RuntimeWarnings silenced): (the solution clipped to ``bounds``, the result)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds, constraints=constraints,
                     options={"maxiter": opts.maxiter, "ftol": opts.ftol})
    return np.clip(r.x, [b[0] for b in bounds], [b[1] for b in bounds]), r


def optimize(robot: RobotDescription, path: PosePath, s, opts: OptimizerOptions, start) -> OptimizationResult:
    wall0 = time.perf_counter()
    active = np.asarray(robot.prismatic_active, dtype=bool)
    act = np.flatnonzero(active)
    na = act.size
    half = 0.5 * robot.stroke
    zlim = half - opts.stroke_clearance  # m
    moves = path_moves(path)
    n_poses = path.poses.shape[0]
    nb = opts.n_bumps if moves else 0
    n_par = n_poses + len(moves) * nb
    s1sq = opts.leg_reach_threshold**2
    amax = opts.max_acceleration
    vmax = opts.max_velocity
    robust_possible = any(v != 0.0 for v in opts.design_wrench)
    stage = {"robust": False}  # the deflected-margin constraints are added only where the nominal optimum misses them

    smp = ProfileSamples(robot, path, s, moves, opts.sample_dt, opts)
    N = smp.X.shape[0]
    # per-sample lower bound on sin^2(beta - theta): s1^2, lowered below where the start grid shows
    # it cannot be met (set with the starting points; keeps the SLSQP subproblems consistent)
    s1_eff = np.full((N, 1), s1sq)
    Phi, _, _ = design(moves, n_poses, nb, smp.k, smp.tau)
    # The linear constraints use the sample grid too: between samples dt apart a polynomial
    # profile overshoots a sampled bound by at most dt^2/8 max|f''| (about 6e-5 m for the stroke at
    # 20 m/s^2 and 5 ms, taken off the stroke bound; a few hundredths of m/s^2 for the acceleration);
    # the result is checked on the dense grid.
    lin_rows = np.flatnonzero((smp.tau > 0.0) & (smp.tau < 1.0))  # the knots have variable bounds
    if lin_rows.size == 0:
        lin_rows = np.arange(smp.tau.size)
    PhiD, PhiDd, PhiDdd = design(moves, n_poses, nb, smp.k[lin_rows], smp.tau[lin_rows])

    # variables x = [u (n_par, na) row-major, t]; zeta_active = half * Phi @ u
    nx = n_par * na + 1

    def unpack(x: np.ndarray) -> np.ndarray:
        return x[:-1].reshape(n_par, na)

    def zeta_of(u: np.ndarray, M: np.ndarray) -> np.ndarray:
        Z = np.zeros((M.shape[0], 3))
        Z[:, act] = half * (M @ u)
        return Z

    cache: dict[str, Any] = {}

    def kin(x: np.ndarray):
        """margin, its gradient, sin^2, its gradient, reachable (and the deflected margins) at every sample."""
        if cache.get("x") is None or not np.array_equal(cache["x"], x):
            cache["x"] = x.copy()
            cache["Z"] = zeta_of(unpack(x), Phi)
            cache["val"] = smp.evaluate(cache["Z"])
            cache["defl"] = None
        if stage["robust"] and cache["defl"] is None:
            cache["defl"] = smp.deflected(cache["Z"])
        return cache["val"]

    a_ref = amax
    wsm = opts.smoothing / (PhiDdd.shape[0] * na)

    def objective(x):
        u = unpack(x)
        acc = half * (PhiDdd @ u) / a_ref
        return -x[-1] + wsm * float(np.sum(acc * acc))

    def objective_grad(x):
        u = unpack(x)
        acc = half * (PhiDdd @ u) / a_ref
        g = np.zeros(nx)
        g[:-1] = (2.0 * wsm * half / a_ref * (PhiDdd.T @ acc)).ravel()
        g[-1] = -1.0
        return g

    def linear(M: np.ndarray, bound: float):
        """bound - |half M u| >= 0 as two stacked linear constraints (A x + b >= 0), and each row's sample."""
        nM = M.shape[0]
        A = np.zeros((2 * nM * na, nx))
        for c in range(na):
            blk = np.zeros((nM, n_par, na))
            blk[:, :, c] = half * M
            A[c * nM:(c + 1) * nM, :-1] = -blk.reshape(nM, -1)
            A[(na + c) * nM:(na + c + 1) * nM, :-1] = blk.reshape(nM, -1)
        return A, np.full(2 * nM * na, bound), np.tile(lin_rows, 2 * na)

    lin_A, lin_b, lin_j = [], [], []
    if moves:  # knots are bounded by the variable bounds; the bumps need the dense stroke check
        # on the samples the stroke less the clearance, or less the most a profile with |zeta''| <= amax overshoots
        # between samples dt apart, dt^2 amax / 8, where that is more (6e-5 m at 5 ms: inside the 1e-4 m
        # clearance; 2.5e-4 m at 10 ms: not)
        z_samples = half - max(opts.stroke_clearance, opts.sample_dt ** 2 * amax / 8.0)
        for M, bound in ((PhiD, z_samples), (PhiDdd, 0.995 * amax)) + (((PhiDd, 0.995 * vmax),) if vmax > 0.0 else ()):
            A, b, j = linear(M, bound)  # 0.5 % for the peaks between the samples
            lin_A.append(A), lin_b.append(b), lin_j.append(j)
    LA = np.vstack(lin_A) if lin_A else np.zeros((0, nx))
    Lb = np.concatenate(lin_b) if lin_b else np.zeros(0)
    Lj = np.concatenate(lin_j) if lin_j else np.zeros(0, dtype=int)
    floor = opts.deflected_margin

    def _all_kinds(rows: np.ndarray) -> dict[str, np.ndarray]:
        return {k: rows for k in ("margin", "reach", "deflected", "linear")}

    def constraints_at(sets: dict[str, np.ndarray]) -> list[dict]:
        """The constraints of the samples in ``sets`` (per kind: the active set, see ``solve``)."""
        out = []
        Rm, Rr, Rd = sets["margin"], sets["reach"], sets["deflected"]
        if Rm.size:
            Pm = Phi[Rm]

            def c_margin(x):
                return kin(x)[0][Rm] - x[-1]

            def c_margin_jac(x):
                dm = kin(x)[1][Rm]
                J = np.zeros((Rm.size, nx))
                J[:, :-1] = (half * Pm[:, :, None] * dm[:, None, act]).reshape(Rm.size, -1)
                J[:, -1] = -1.0
                return J

            out.append({"type": "ineq", "fun": c_margin, "jac": c_margin_jac})
        if Rr.size:
            Pr = Phi[Rr]

            def c_reach(x):
                return (kin(x)[2][Rr][:, act] - s1_eff[Rr]).ravel()

            def c_reach_jac(x):
                ds2 = kin(x)[3][Rr]
                J = np.zeros((Rr.size, na, n_par, na))
                for c in range(na):
                    J[:, c, :, c] = half * Pr * ds2[:, act[c], None]
                jac = np.zeros((Rr.size * na, nx))
                jac[:, :-1] = J.reshape(Rr.size * na, -1)
                return jac

            out.append({"type": "ineq", "fun": c_reach, "jac": c_reach_jac})
        if stage["robust"] and Rd.size:
            Pd = Phi[Rd]

            def c_defl(x):
                kin(x)
                return cache["defl"][0][Rd].ravel() - floor

            def c_defl_jac(x):
                kin(x)
                dmd = cache["defl"][1][Rd]  # (R, 2, 3)
                J = np.zeros((Rd.size, 2, nx))
                for k in range(2):
                    J[:, k, :-1] = (half * Pd[:, :, None] * dmd[:, k][:, None, act]).reshape(Rd.size, -1)
                return J.reshape(2 * Rd.size, nx)

            out.append({"type": "ineq", "fun": c_defl, "jac": c_defl_jac})
        sel = np.isin(Lj, sets["linear"])
        if sel.any():
            A, b = LA[sel], Lb[sel]
            out.append({"type": "ineq", "fun": lambda x: A @ x + b, "jac": lambda x: A})
        return out

    def violated(x: np.ndarray) -> np.ndarray:
        """The samples at which x violates a constraint (to 1e-9, 1e-12 for the linear ones)."""
        m, _, s2, _, ok = kin(x)
        bad = (m < x[-1] - 1e-9) | np.any(s2[:, act] < s1_eff - 1e-9, axis=1) | ~ok
        if stage["robust"]:
            bad |= np.any(cache["defl"][0] < floor - 1e-9, axis=1)
        if Lj.size:
            bad[Lj[(LA @ x + Lb) < -1e-12]] = True
        return np.flatnonzero(bad)

    # the active set: every coarse sample (about 12 per move) and the ends of the moves, grown by the
    # samples a solution violates, so that SLSQP's subproblems hold a fraction of the constraints (its
    # cost per iteration grows with their number, ~7 us each)
    coarse = np.unique(np.r_[np.arange(0, N, max(1, N // (12 * max(1, len(moves))))),
                             np.flatnonzero((smp.tau == 0.0) | (smp.tau == 1.0)), N - 1])

    def solve(fun, jac, x0, bounds, rounds: int = 6, run_opts: OptimizerOptions = opts):
        """SLSQP on the active set, grown until no sample is violated; the whole set where it never settles
        (after ``rounds`` rounds; none with fewer than 6: a capped attempt).  Where SLSQP finds the
        constraints incompatible (status 4) more rows cannot help: it stops there."""
        rows = np.union1d(coarse, violated(x0))
        x, r, nit = x0, None, 0
        for _ in range(rounds):
            x, r = _slsqp(fun, jac, x, bounds, constraints_at(_all_kinds(rows)), run_opts)
            nit += int(r.nit)
            bad = violated(x)
            if bad.size == 0 or np.isin(bad, rows).all() or r.status == 4:
                return x, r, nit
            rows = np.union1d(rows, np.clip(np.r_[bad - 1, bad, bad + 1], 0, N - 1))
        if rounds < 6:
            return x, r, nit
        x, r = _slsqp(fun, jac, x, bounds, constraints_at(_all_kinds(np.arange(N))), run_opts)
        return x, r, nit + int(r.nit)

    u_knot = zlim / half
    bounds = []
    for p in range(n_par):
        for c in range(na):
            if p == 0 and start is not None:
                v = float(start[act[c]]) / half
                bounds.append((v, v))
            elif p < n_poses:
                bounds.append((-u_knot, u_knot))
            else:
                bounds.append((-2.0, 2.0))
    bounds.append((-2.0, 1e3))

    # ---- starting points: best constant zeta of a grid, and the per-pose best -----------------
    vals = zlim * np.linspace(-1.0, 1.0, opts.n_start) if opts.n_start > 1 else np.zeros(1)
    vals[np.abs(vals) < 1e-15] = 0.0
    combos = np.array(list(itertools.product(vals, repeat=na)))  # (C, na)
    if start is not None:
        combos = np.vstack([combos, start[act][None, :]])
    C = combos.shape[0]
    Zc = np.zeros((C, 3))
    Zc[:, act] = combos
    Ns = smp.X.shape[0]
    big = smp.with_poses(np.repeat(smp.X, C, axis=0))
    mg, _, s2, _, _ = big.evaluate(np.tile(Zc, (Ns, 1)), gradient=False)
    mg = mg.reshape(Ns, C)
    s2c = s2[:, act].reshape(Ns, C, na)
    reach_s2 = np.max(np.min(s2c, axis=-1), axis=1)  # (Ns,) best min-over-chains sin^2 on the grid
    lowered = reach_s2 < s1sq
    if np.any(lowered):  # the leg reach bound cannot be met there (at least on the grid): ask for 98 % of the best
        s1_eff[lowered, 0] = np.maximum(0.98 * reach_s2[lowered], 1e-6)
    viol = np.maximum(s1_eff[:, :, None] - s2c, 0.0).sum(axis=-1)
    score_pose = np.where(viol > 0.0, -1.0 - viol, mg)  # (Ns, C): per sample
    score_const = score_pose.min(axis=0)
    if start is not None:  # constant profiles must start at the imposed zeta
        keep = np.all(np.abs(combos - start[act][None, :]) < 1e-15, axis=1)
        score_const = np.where(keep, score_const, -np.inf)
    jbest = int(np.argmax(score_const))
    best_const = Zc[jbest]

    def x_from(knots_act: np.ndarray, t_init: float) -> np.ndarray:
        u = np.zeros((n_par, na))
        u[:n_poses] = knots_act / half
        return np.append(u.ravel(), t_init)

    starts: list[tuple[str, np.ndarray]] = []
    starts.append(("best_constant", x_from(np.repeat(best_const[act][None, :], n_poses, axis=0), score_const[jbest])))
    # the per-pose best of the grid at each pose of the path (the samples at tau = 0 and 1)
    pose_rows = []
    for kp in range(n_poses):
        if moves:
            j = np.flatnonzero((smp.k == min(kp, len(moves) - 1)) & (smp.tau == (0.0 if kp < len(moves) else 1.0)))[0]
        else:
            j = 0
        pose_rows.append(j)
    kn = combos[np.argmax(score_pose[pose_rows], axis=1)]
    if start is not None:
        kn[0] = start[act]
    if not np.allclose(kn, best_const[act][None, :]):
        starts.append(("per_pose_best", x_from(kn, 0.0)))
    # greedy quintic: from the first knot (imposed, else the best constant), move by move the grid
    # end knot whose plain quintic transition keeps the best minimum margin (within the acceleration bound)
    if moves:
        kg = np.zeros((n_poses, na))
        kg[0] = start[act] if start is not None else best_const[act]
        for k, (_, T) in enumerate(moves):
            rows = np.flatnonzero(smp.k == k)
            sq = quintic(smp.tau[rows])[0]
            Zk = np.zeros((rows.size * C, 3))
            Zk[:, act] = (kg[k][None, None, :] + (combos[None, :, :] - kg[k][None, None, :]) * sq[:, None, None]).reshape(-1, na)
            mk, _, s2k, _, _ = smp.with_poses(np.repeat(smp.X[rows], C, axis=0)).evaluate(Zk, gradient=False)
            vk = np.maximum(s1_eff[rows][:, :, None] - s2k[:, act].reshape(rows.size, C, na), 0.0).sum(axis=-1)
            sc = np.where(vk > 0.0, -1.0 - vk, mk.reshape(rows.size, C)).min(axis=0)
            quintic_peak = 10.0 / math.sqrt(3.0) * np.max(np.abs(combos - kg[k][None, :]), axis=1) / T**2
            sc = np.where(quintic_peak <= 0.995 * amax, sc, -np.inf)
            kg[k + 1] = combos[int(np.argmax(sc))]
        if not any(np.allclose(unpack(x0)[:n_poses] * half, kg) for _, x0 in starts):
            starts.append(("greedy_quintic", x_from(kg, 0.0)))

    def metrics(x: np.ndarray) -> tuple[float, bool, float]:
        """(min margin on the samples, feasible, worst violation) of x (the deflected margins' floor included
        once the nominal optimum missed it)."""
        m, _, s2, _, ok = kin(x)
        v = max(0.0, float(np.max(s1_eff - s2[:, act])))
        if Lj.size:
            v = max(v, float(np.max(-(LA @ x + Lb))))
        if stage["robust"]:
            v = max(v, float(np.max(floor - cache["defl"][0])))
        if not np.all(ok):
            v = max(v, 1.0 + float(np.mean(~ok)))
        return float(np.min(m)), v <= 1e-6, v

    def score(feasible: bool, margin: float, violation: float) -> tuple[int, float]:
        """Feasible beats infeasible; then the larger margin, or the smaller violation."""
        return (1, margin) if feasible else (0, -violation)

    history: dict[str, Any] = {}
    if np.any(lowered):
        history["leg_reach_bound_lowered"] = {"n_samples": int(lowered.sum()),
                                              "min_bound": float(np.sqrt(s1_eff.min())),
                                              "t_s": [float(smp.t[j]) for j in np.flatnonzero(lowered)[:5]]}

    def refine(points: list[tuple[str, np.ndarray]], rounds: int = 6, run_opts: OptimizerOptions = opts) -> tuple:
        best: tuple | None = None  # (score, feasible, margin, name, x, msg, nit)
        for name, x0 in points:
            x0 = x0.copy()
            m0, f0, v0 = metrics(x0)
            x0[-1] = min(m0, bounds[-1][1]) if m0 > bounds[-1][0] else bounds[-1][0]
            cand = [(score(f0, m0, v0), f0, m0, name, x0, "start point", 0)]
            x1, r, nit1 = solve(objective, objective_grad, x0, bounds, rounds, run_opts)
            m1, f1, v1 = metrics(x1)
            cand.append((score(f1, m1, v1), f1, m1, name + "+slsqp", x1, str(r.message), nit1))
            history[name + ("+deflected" if stage["robust"] else "")] = {
                "start_margin": m0, "start_feasible": f0, "margin": m1, "feasible": f1, "violation": v1,
                "status": int(r.status), "message": str(r.message), "nit": nit1}
            for c in cand:  # a better score by more than rounding (1e-7 relative) replaces the best
                if best is None or c[0][0] > best[0][0] or (
                        c[0][0] == best[0][0] and c[0][1] > best[0][1] + 1e-7 * max(1.0, abs(best[0][1]))):
                    best = c
        assert best is not None
        return best

    refined = starts
    if opts.refine_starts:  # the best-scoring starting points only (ties in their order)
        scores = [score(*metrics(x0)) for _, x0 in starts]
        refined = [starts[i] for i in sorted(range(len(starts)), key=lambda i: scores[i], reverse=True)[:opts.refine_starts]]
    best = refine(refined)
    if robust_possible and best[1]:
        stage["robust"] = True  # the deflected states of the nominal optimum: at the floor already, or not
        m_def = float(np.min(smp.deflected(zeta_of(unpack(best[4]), Phi), gradient=False)[0]))
        history["deflected_margin_nominal"] = m_def
        if m_def < floor:  # robustness costs margin here: the floor imposed, from the start grid's most robust point
            nominal = best
            zr, m_r, margin_r = robust_constant(smp, s1_eff, act, zlim, start)
            history["robust_constant"] = {"zeta": zr.tolist(), "deflected_margin": m_r, "margin": margin_r}
            if m_r > 0.0:  # else no constant position keeps the deflected states off type II: no attempt
                x_r = x_from(np.repeat(zr[act][None, :], n_poses, axis=0), max(0.0, margin_r))
                best = refine([("robust_constant", x_r)], rounds=2,
                              run_opts=replace(opts, maxiter=min(opts.maxiter, 30)))
            if not best[1] or best is nominal:  # no profile found keeps the floor: the nominal one, said so (feasible False)
                history["deflected_floor_unmet"] = {"floor": floor, "deflected_margin": m_def}
                best = nominal
                stage["robust"] = False
    _, feasible_s, margin_s, chosen, xb, msg, nit = best

    # ---- phase 2: the gentlest profile that keeps (1 - relax) of the best minimum margin ---------
    if opts.relax > 0.0 and feasible_s and moves and margin_s > 0.0:
        target = (1.0 - opts.relax) * margin_s
        bounds2 = bounds[:-1] + [(target, target)]
        x0 = xb.copy()
        x0[-1] = target

        def energy(x):
            acc = half * (PhiDdd @ unpack(x)) / a_ref
            return float(np.sum(acc * acc)) / acc.size

        def energy_grad(x):
            acc = half * (PhiDdd @ unpack(x)) / a_ref
            g = np.zeros(nx)
            g[:-1] = (2.0 * half / a_ref / acc.size * (PhiDdd.T @ acc)).ravel()
            return g

        x2, r, nit2 = solve(energy, energy_grad, x0, bounds2)
        m2, f2, v2 = metrics(x2)
        history["relax"] = {"target": target, "margin": m2, "feasible": f2, "violation": v2,
                            "energy_before": energy(xb), "energy_after": energy(x2), "status": int(r.status),
                            "message": str(r.message), "nit": nit2}
        if f2 and m2 >= target - 1e-6 and energy(x2) < energy(xb):
            margin_s, chosen, xb, msg, nit = m2, chosen + "+relax", x2, str(r.message), nit + nit2

    u = unpack(xb)
    knots = np.zeros((n_poses, 3))
    knots[:, act] = half * u[:n_poses]
    bumps = np.zeros((len(moves), nb, 3))
    if nb:
        bumps[:, :, act] = half * u[n_poses:].reshape(len(moves), nb, na)
    if start is not None:
        knots[0] = start
    profile = ZetaProfile(tuple(moves), knots, bumps)

    # ---- report on the dense grid ------------------------------------------------------------
    dn = ProfileSamples(robot, path, s, moves, opts.dense_dt, opts)
    Zd, Zdd_v, Zdd_a = profile.sample(dn.t)
    md, _, s2d, _, okd = dn.evaluate(Zd, gradient=False)
    if not np.all(okd):
        j = int(np.flatnonzero(~okd)[0])
        raise UnreachablePoseError(
            f"strategy 'optimized': no slider profile found keeps the path reachable for robot {robot.name!r}: at "
            f"t = {float(dn.t[j])!r} s the pose {dn.X[j].tolist()!r} (m, m, rad) is unreachable with zeta = "
            f"{Zd[j].tolist()!r} m (best of {len(starts)} start(s): {chosen}; SLSQP: {msg})"
        )
    jmin = int(np.argmin(md))
    reach = np.sqrt(np.maximum(s2d[:, act], 0.0))
    defl = dn.deflected(Zd, gradient=False)[0].min(axis=1) if robust_possible else md
    feas = bool(
        np.all(np.abs(Zd[:, act]) <= half + 1e-12)
        and float(np.max(np.abs(Zdd_a[:, act]))) <= amax * (1 + 1e-3)
        and (vmax <= 0.0 or float(np.max(np.abs(Zdd_v[:, act]))) <= vmax * (1 + 1e-3))
        and float(reach.min()) >= 0.99 * opts.leg_reach_threshold  # imposed on the samples: 1 % dip between them
        and (not robust_possible or float(defl.min()) >= 0.99 * floor)
    )
    if np.any(np.abs(Zd[:, act]) > half):
        raise RuntimeError(f"optimized profile leaves the stroke (|zeta| max {np.abs(Zd).max()!r} m > {half!r} m)")
    if not feas:
        warnings.warn(
            f"strategy 'optimized' on robot {robot.name!r}: the best profile found violates a constraint "
            f"(min |sin(beta - theta)| = {float(reach.min()):.3g} vs {opts.leg_reach_threshold}, peak |zeta_dd| = "
            f"{float(np.abs(Zdd_a[:, act]).max()):.3g} vs {amax} m/s^2"
            + (f", deflected margin {float(defl.min()):.3g} vs {floor}" if robust_possible else "") + ")"
            + (f"; the leg reach bound cannot be met at {history['leg_reach_bound_lowered']['n_samples']} sample(s) and "
               f"was lowered there to {history['leg_reach_bound_lowered']['min_bound']:.3g}"
               if "leg_reach_bound_lowered" in history else ""), RuntimeWarning, stacklevel=3)
    return OptimizationResult(
        profile=profile, robot=robot.name, branches=tuple(s), options=opts,
        start_zeta=None if start is None else tuple(float(v) for v in start),
        min_margin=float(md[jmin]), t_min_margin=float(dn.t[jmin]), min_margin_samples=float(margin_s),
        min_leg_reach=float(reach.min()), peak_acceleration=float(np.abs(Zdd_a[:, act]).max()),
        peak_velocity=float(np.abs(Zdd_v[:, act]).max()), feasible=feas, start=chosen,
        best_constant_zeta=tuple(float(v) for v in best_const), best_constant_margin=float(score_const[jbest]),
        message=msg, n_iterations=nit, wall_time_s=time.perf_counter() - wall0, history=history,
        min_deflected_margin=float(defl.min()),
    )
