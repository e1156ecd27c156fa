"""`make bench`: cost of one right-hand side and of the paper's scheme, one thread.

Prints a table for M = 149 points (Table I spacing; filament 4.625 um so that
the point count matches the paper's 149): the O(M^2) pair sum, the elastic
part, the whole right-hand side, pair interactions per second, and steps per
second of `euler` over two run lengths (a rate that does not fall with run
length shows that the stepping loop allocates nothing per step), and the same
for rkc2 and rosw (Table I, tilted, 1500 Hz), rosw's unit costs (a Jacobian; with the dense
W-matrix a W solve and an LU, with the HODLR one a W solve, a compression and an inverse: with
the RHS, the terms of its cost per step); then the motor-frame machinery (dense
Jacobian, eigenvalues, Newton, one omega_HB) at M = 145 and 289 (eps = 5 ds).
Timings are medians of repeated runs on a shared machine: compare ratios.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

# rosw's tableaus, each at the tolerance it is meant for (solver.integrators.rosw)
ROSW_SETTINGS = (("ros34pw2", 1e-3), ("ros34pw3", 1e-5), ("ros35pr", 5e-3))


def _median_time(fn, repeat=7, number=50):
    fn()  # warm (compiles on first call)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        ts.append((time.perf_counter() - t0) / number)
    return float(np.median(ts)), float(np.min(ts))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pipeline.reports.bench", description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=149, help="number of points M (default 149)")
    args = ap.parse_args(argv)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from solver.config import scene_from_dict
    from solver.elastic import point_loads, strains
    from solver.hydro import _pair_sum_soa, pack_sources, pair_sum
    from solver.integrators import REGISTRY, Stats
    from solver.rhs import rhs
    from solver.run import Problem
    from solver.version import code_version, machine

    ds = 0.03125
    scene = scene_from_dict({
        "rod": {"ds": ds, "filament_length": (args.points - 1) * ds},
        "initial": {"tilt_curvature": 0.1},
        "time": {"dt": 3e-8, "t_end": 1e-3, "output_interval": 1e-4},
    })
    p = Problem(scene)
    M = p.X.shape[0]
    p.evaluate(0.0)
    f, n = p.ws[5].copy(), p.ws[6].copy()
    u, w = np.empty((M, 3)), np.empty((M, 3))
    eps, mu = scene.eps, scene.fluid.mu
    Dh, kap, gam, Fh, Nh, fpt, npt, _ = p.ws
    a, b, Om, g0 = p.mat[3], p.mat[4], p.mat[5], p.mat[6]

    buf = p.ws[7]
    pack_sources(p.X, f, n, buf)
    t_pair, t_pair_min = _median_time(lambda: _pair_sum_soa(buf, eps, mu), number=200)
    t_pack, _ = _median_time(lambda: pair_sum(p.X, f, n, eps, mu, u, w, buf), number=200)

    def elastic():
        strains(p.X, p.D, ds, Dh, kap, gam)
        point_loads(p.X, Dh, kap, gam, a, b, Om, g0, Fh, Nh, fpt, npt)

    t_el, _ = _median_time(elastic, number=200)
    margs = p.motor_args(0.0)
    t_rhs, t_rhs_min = _median_time(lambda: rhs(p.X, p.D, 0.0, margs, p.mat, p.ws, p.u, p.w),
                                    number=200)
    pairs = M * M  # ordered (target, source) interactions, the self terms included
    rates = []
    for n_steps in (1000, 10000):
        q = Problem(scene)
        REGISTRY["euler"].advance(q, 0.0, 10 * 3e-8, Stats())  # warm
        t0 = time.perf_counter()
        REGISTRY["euler"].advance(q, 0.0, n_steps * 3e-8, Stats())
        rates.append(n_steps / (time.perf_counter() - t0))
    # rkc2: RHS evaluations per second over two run lengths (no per-step allocation
    # shows as a rate that does not fall with run length)
    from solver.run import simulate

    rk = []
    for t_end in (2e-3, 1e-2):
        sc = _tilted_scene(ds, args.points, integrator="rkc2", rtol=0.3, t_end=t_end,
                           output_interval=1e-3)
        simulate(sc, stop_time=1e-3)  # warm
        r = simulate(sc)
        rk.append((r.stats.rhs_evals / r.wall_time_s, r.stats.steps / r.wall_time_s,
                   r.wall_time_s / (t_end * 1e3)))
    # rosw: the same over two run lengths (Jacobians and LUs included), ROSW_SETTINGS
    ro = {}
    for tab, rtol in ROSW_SETTINGS:
        for t_end in (2e-3, 1e-2):
            sc = _tilted_scene(ds, args.points, integrator="rosw", rtol=rtol, atol=rtol / 10,
                               tableau=tab, t_end=t_end, output_interval=1e-3)
            simulate(sc, stop_time=1e-3)  # warm
            r = simulate(sc)
            st = r.stats
            ro.setdefault(tab, []).append(
                (st.steps / r.wall_time_s, st.rhs_evals / r.wall_time_s,
                 r.wall_time_s / (t_end * 1e3), st.jac_builds, st.lu_factorizations))
    lin = _rosw_unit_costs(ds, args.points, "dense")
    hod = _rosw_unit_costs(ds, args.points, "hodlr")
    rows = [
        ("points M", f"{M}"),
        ("pair sum (u, w at all points)", f"{t_pair * 1e3:.4f} ms (min {t_pair_min * 1e3:.4f})"),
        ("  per ordered pair", f"{t_pair / pairs * 1e9:.2f} ns"),
        ("  pair interactions per second", f"{pairs / t_pair:.3e}"),
        ("pair sum with packing to/from (M, 3)", f"{t_pack * 1e3:.4f} ms"),
        ("elastic strains + loads", f"{t_el * 1e3:.4f} ms"),
        ("whole right-hand side", f"{t_rhs * 1e3:.4f} ms (min {t_rhs_min * 1e3:.4f})"),
        ("euler steps/s, 1000-step run", f"{rates[0]:.0f}"),
        ("euler steps/s, 10000-step run", f"{rates[1]:.0f}"),
        ("wall time per simulated ms at dt = 3e-8 s", f"{1e-3 / 3e-8 / rates[1]:.2f} s"),
        ("rkc2 (rtol 0.3, 1500 Hz) RHS/s, 2 ms run", f"{rk[0][0]:.0f} ({rk[0][1]:.0f} steps/s)"),
        ("rkc2 (rtol 0.3, 1500 Hz) RHS/s, 10 ms run", f"{rk[1][0]:.0f} ({rk[1][1]:.0f} steps/s)"),
        ("rkc2 wall time per simulated ms", f"{rk[1][2]:.3f} s"),
    ]
    for tab, rtol in ROSW_SETTINGS:
        a, b = ro[tab]
        rows += [
            (f"rosw {tab} (rtol {rtol:g}, 1500 Hz) steps/s, 2 ms run",
             f"{a[0]:.0f} ({a[1]:.0f} RHS/s; {a[3]} Jacobians, {a[4]} LUs)"),
            (f"rosw {tab} (rtol {rtol:g}, 1500 Hz) steps/s, 10 ms run",
             f"{b[0]:.0f} ({b[1]:.0f} RHS/s; {b[3]} Jacobians, {b[4]} LUs)"),
            (f"rosw {tab} wall time per simulated ms", f"{b[2]:.3f} s"),
        ]
    rows += [
        ("rosw: one Jacobian", f"{lin['jac'] * 1e3:.2f} ms"),
        ("rosw dense W: one W solve (float32 LU, sgetrs)", f"{lin['solve'] * 1e3:.4f} ms"),
        ("rosw dense W: one LU (sgetrf)", f"{lin['lu'] * 1e3:.2f} ms"),
        ("rosw dense W: 4 RHS + 4 solves (one step's floor)",
         f"{(4 * t_rhs + 4 * lin['solve']) * 1e3:.3f} ms"),
        ("rosw HODLR W: one W solve (float32, sgemv per block)", f"{hod['solve'] * 1e3:.4f} ms"),
        ("rosw HODLR W: compressing a Jacobian / one inverse",
         f"{hod['compress'] * 1e3:.2f} ms / {hod['lu'] * 1e3:.2f} ms"),
        ("rosw HODLR W: 4 RHS + 4 solves (one step's floor)",
         f"{(4 * t_rhs + 4 * hod['solve']) * 1e3:.3f} ms"),
    ]
    rows += _bifurcation_rows(ds)
    rows += [("code", code_version()), ("machine (the timings depend on it)", machine())]
    width = max(len(r[0]) for r in rows)
    print(f"| {'quantity':<{width}} | value |")
    print(f"|{'-' * (width + 2)}|-------|")
    for k, v in rows:
        print(f"| {k:<{width}} | {v} |")
    return 0


def _tilted_scene(ds: float, points: int, **time_keys):
    """Table I's spacing with the bench's M, tilted (tilt_curvature 0.1), motor at 1500 Hz, and
    these [time] keys: the scene of the rkc2 and rosw rows."""
    from solver.config import scene_from_dict

    return scene_from_dict({
        "rod": {"ds": ds, "filament_length": (points - 1) * ds},
        "initial": {"tilt_curvature": 0.1}, "motor": {"frequency": 1500.0},
        "time": time_keys,
    })


def _rosw_unit_costs(ds: float, points: int, w_matrix: str) -> dict:
    """rosw's linear algebra on ``_tilted_scene`` with time.w_matrix (dense or hodlr): one
    Jacobian, one factorisation of W at h = 3e-5 s (the LU of W^T in float32, or the HODLR
    inverse, its compression timed apart) and one W solve with the frame turning
    (``w_solve``), each a median (s). With the right-hand side they are the whole of a step's
    cost: wall time ~ steps (4 RHS + 4 solves) + Jacobians + factorisations (+ compressions)
    (the README's cost anatomy)."""
    from solver.integrators import REGISTRY
    from solver.integrators.rosw import frame_rotations, w_solve
    from solver.run import Problem

    sc = _tilted_scene(ds, points, integrator="rosw", rtol=1e-3, atol=1e-4, t_end=1e-3,
                       w_matrix=w_matrix)
    prob = Problem(sc)
    stt = REGISTRY["rosw"].state(prob)
    stt.restart(prob, 0.0)
    motor = prob.motor_args(0.0)
    t_jac, _ = _median_time(lambda: stt.rebuild(prob, motor), repeat=5, number=10)
    t_lu, _ = _median_time(lambda: stt.factor(3e-5), repeat=5, number=10)
    t_compress = math.nan
    if stt.hd is not None:
        def both():
            stt.hd.invalidate()
            stt.factor(3e-5)
        t_both, _ = _median_time(both, repeat=5, number=10)
        t_compress = t_both - t_lu
        if stt.lin[0][0] != 1:
            raise RuntimeError("bench: the HODLR W-matrix was refused on the bench scene")
    M = prob.X.shape[0]
    first = 1 if prob.schedule.enabled else 0
    Q = np.zeros((M, 3, 3))
    frame_rotations(stt.wk[1], stt.wk[11], Q, first, True)
    rng = np.random.default_rng(0)
    rhs_v, out = rng.standard_normal((M, 6)), np.zeros((M, 6))
    t_solve, _ = _median_time(lambda: w_solve(stt.lin, Q, rhs_v, out, first), number=200)
    return {"jac": t_jac, "lu": t_lu, "solve": t_solve, "compress": t_compress}


def _bifurcation_rows(ds: float) -> list[tuple[str, str]]:
    """The motor-frame machinery at M = 145 and 289 (the whirling scene, untilted, 1400 Hz):
    the dense Jacobian (and its cost in right-hand sides; goal 20, limit 50), the rightmost
    eigenvalues, one Newton iteration, the steady state, and one omega_HB at M = 145."""
    from solver.bifurcation.hopf import hopf_point
    from solver.bifurcation.timing import timings
    from solver.config import load_scene

    rows = []
    for dsi in (ds, ds / 2):
        sc = load_scene("sweeps/scenes/whirling.toml", ["initial.tilt_curvature=0.0",
                                                         "motor.frequency=1400.0",
                                                         f"rod.ds={dsi}"])
        t = timings(sc, repeats=5)
        m = t["M"]
        rows += [
            (f"M = {m}: dense Jacobian ({t['dofs']} dofs)",
             f"{t['jacobian_s'] * 1e3:.1f} ms = {t['jacobian_rhs']:.0f} RHS"),
            (f"M = {m}: rightmost eigenvalues", f"{t['eig_s']:.2f} s ({t['eig_method']})"),
            (f"M = {m}: one Newton iteration", f"{t['newton_iteration_s'] * 1e3:.0f} ms"),
            (f"M = {m}: steady state from the helix",
             f"{t['steady_s']:.2f} s ({t['steady_iterations']} iterations)"),
        ]
    sc = load_scene("sweeps/scenes/whirling.toml", ["initial.tilt_curvature=0.0"])
    hp = hopf_point(sc, guess=1450.0)
    rows.append(("M = 145: one omega_HB (guess 1450 Hz)",
                 f"{hp.wall_time_s:.1f} s ({hp.omega_hb:.3f} Hz, {hp.evaluations} spectra)"))
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
