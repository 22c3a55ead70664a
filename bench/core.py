"""Benchmark of GraspQ's analysis core (solvers/) against naive baselines, in one run.

    .venv/bin/python bench/core.py            # full run, ~2 minutes on 2 cores
    .venv/bin/python bench/core.py --quick    # ~20 s smoke run

Prints one JSON document on stdout (progress goes to stderr) and writes it to
bench/results/core.json (``--quick``: bench/results/core-quick.json), written to a
``.tmp`` file first and renamed into place.

What is measured, for k in {3, 4, 8} contacts and m in {8, 16} pyramid edges:

* ``epsilon``: solvers.epsilon_l1 on a batch (vectorised screening, LP, qhull only on
  the rest) against the naive ``primitive_wrenches`` + ``epsilon_l1_baseline`` (one
  scipy ConvexHull per grasp), on a realistic candidate batch and on a batch of
  force-closed candidates only; values compared.
* ``force_closure_linear`` (k, m) and ``force_closure_exact`` (k; exact cones do not
  use m) on the realistic batch.
* ``socp``: optimal_forces(objective="min_normal_sum", cone="exact") for gravity
  [0, 0, -1] N plus small random torques, as "one wrench each on many grasps" (a loop
  of single-grasp calls), "many wrenches on one grasp" (one call with a list of
  wrenches), and, for information, "one wrench on a batch" (one batched call); against
  bench/baselines.rebuilt_min_normal_force (cvxpy, rebuilt per call); optimal
  objective values compared. The SOCP uses exact cones, so m does not apply.

* ``single_call`` (also alone: ``--single-only``, written to bench/results/core-single.json):
  one grasp per call against its floor in the same run, interleaved, thread CPU time,
  least over repeats per grasp: eps_L1 at k=4, m=8 vs its own final qhull call + its
  screening LP; at k=2 vs the batched per-grasp time; the min-normal-force SOCP at k=4 vs
  Clarabel's own solve time and vs cvxpy rebuilt per call; eps_L1 vs one plain ConvexHull
  of all primitive wrenches for k = 2..16, m in {4, 8, 16}; eps_Linf, the exact-cone
  interval and /v1/quality's default measures vs eps_L1 (or closure + eps_L1).

Candidates: contacts sampled uniformly on the surface of a box (half-extents
0.05 x 0.08 x 0.1 m) and a sphere (radius 0.05 m), half of the batch each, shuffled;
inward normals, friction 0.5, hard contacts, centre at the centroid, torque scale =
largest centre-to-vertex distance. SOCP grasps are candidates that are force closed
with inscribed 8-edge pyramids (hence robustly closed with exact cones), so every
wrench is feasible.

Timing: time.perf_counter; per-grasp time of a batched call = call time / batch size,
median and p90 over repeats; per-call loops give one sample per call. Fast path and
baseline alternate inside each repeat so that drift affects both alike. Ratios are
baseline median / fast median. Targets are reported as booleans, never asserted.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from baselines import epsilon_l1_baseline, rebuilt_min_normal_force
from graspq import solvers

ROOT = Path(__file__).resolve().parent.parent

SEED = 20240611
KS = (3, 4, 8)
MS = (8, 16)
FRICTION = 0.5
BOX_HALF = np.array([0.05, 0.08, 0.1])
SPHERE_R = 0.05
TORQUE_RANGE = 0.01  # N m: random torques uniform in [-0.01, 0.01] per axis
GRAVITY = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])

# Batch sizes and repeat budgets. Hull cost grows fast with k * m (8 x 16 = 128 points
# in 6-D: ~0.1 s per closed grasp), so the batch shrinks there.
FULL = {
    "eps_n": {(3, 8): 200, (3, 16): 100, (4, 8): 120, (4, 16): 50, (8, 8): 40, (8, 16): 16},
    "eps_closed_n": {(3, 8): 100, (3, 16): 50, (4, 8): 60, (4, 16): 24, (8, 8): 20, (8, 16): 10},
    "eps_reps": (3, 9), "eps_budget_s": 12.0,
    "closure_n": 300, "closure_reps": (5, 15), "closure_budget_s": 2.0,
    "socp_grasps": 120, "socp_reps": (3, 10), "socp_budget_s": 2.5,
    "socp_many_grasps": 6, "socp_many_wrenches": 50,
    "cvxpy_calls_each": 120, "cvxpy_many_per_grasp": 15,
    "socp_unfiltered": 120,
    "single_reps": 15, "single_grasps": 12, "single_hull_ks": tuple(range(2, 17)), "single_hull_ms": (4, 8, 16),
    "single_hull_grasps": 3, "single_hull_reps": 5, "single_linf_grasps": 8,
}
QUICK = {
    "eps_n": {(3, 8): 60, (3, 16): 30, (4, 8): 40, (4, 16): 16, (8, 8): 12, (8, 16): 5},
    "eps_closed_n": {(3, 8): 24, (3, 16): 12, (4, 8): 16, (4, 16): 8, (8, 8): 6, (8, 16): 3},
    "eps_reps": (2, 2), "eps_budget_s": 0.0,
    "closure_n": 60, "closure_reps": (2, 3), "closure_budget_s": 0.3,
    "socp_grasps": 25, "socp_reps": (2, 3), "socp_budget_s": 0.3,
    "socp_many_grasps": 2, "socp_many_wrenches": 20,
    "cvxpy_calls_each": 15, "cvxpy_many_per_grasp": 5,
    "socp_unfiltered": 20,
    "single_reps": 4, "single_grasps": 5, "single_hull_ks": (2, 4, 8, 16), "single_hull_ms": (4, 8, 16),
    "single_hull_grasps": 2, "single_hull_reps": 2, "single_linf_grasps": 3,
}


def log(msg: str):
    print(f"[bench +{time.perf_counter() - T_START:6.1f}s] {msg}", file=sys.stderr, flush=True)


T_START = time.perf_counter()


# --------------------------------------------------------------------------- candidates

def sample_box(rng, n, k, half=BOX_HALF):
    """(n, k) contacts uniform on the box surface: positions and inward normals."""
    h = np.asarray(half, float)
    areas = np.array([h[1] * h[2]] * 2 + [h[0] * h[2]] * 2 + [h[0] * h[1]] * 2)
    face = rng.choice(6, size=(n, k), p=areas / areas.sum())  # +x -x +y -y +z -z
    axis = face // 2
    sign = np.where(face % 2 == 0, 1.0, -1.0)
    p = rng.uniform(-1.0, 1.0, (n, k, 3)) * h
    np.put_along_axis(p, axis[..., None], (sign * h[axis])[..., None], axis=-1)
    normals = np.zeros((n, k, 3))
    np.put_along_axis(normals, axis[..., None], (-sign)[..., None], axis=-1)
    return p, normals


def sample_sphere(rng, n, k, r=SPHERE_R):
    u = rng.normal(size=(n, k, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    return r * u, -u


def candidates(rng, n, k):
    """A realistic candidate batch: half box, half sphere contacts, shuffled.

    Returns (grasp, is_box (n,) bool)."""
    nb = n // 2
    pb, nbx = sample_box(rng, nb, k)
    ps, nsp = sample_sphere(rng, n - nb, k)
    p = np.concatenate([pb, ps])
    nrm = np.concatenate([nbx, nsp])
    rho = np.r_[np.full(nb, np.linalg.norm(BOX_HALF)), np.full(n - nb, SPHERE_R)]
    is_box = np.r_[np.ones(nb, bool), np.zeros(n - nb, bool)]
    order = rng.permutation(n)
    g = solvers.make_grasp(p[order], nrm[order], friction=FRICTION, model="hard",
                           center=np.zeros(3), torque_scale=rho[order])
    return g, is_box[order]


def single(grasp, i):
    """Grasp i of a batch as a single (unbatched) grasp, the way a caller would build it."""
    return solvers.make_grasp(grasp.positions[i], grasp.normals[i], friction=grasp.friction[i],
                              model="hard", center=grasp.center[i],
                              torque_scale=float(grasp.torque_scale[i]))


def closed_pool(rng, n_needed, k, m, max_rounds=20):
    """Candidates (same distribution) that are force closed with inscribed m-pyramids."""
    picked_p, picked_n, picked_rho = [], [], []
    got = 0
    for _ in range(max_rounds):
        g, _ = candidates(rng, max(4 * n_needed, 50), k)
        closed = np.flatnonzero(solvers.force_closure_linear(g, m).closed)
        take = closed[: n_needed - got]
        picked_p.append(g.positions[take])
        picked_n.append(g.normals[take])
        picked_rho.append(g.torque_scale[take])
        got += len(take)
        if got >= n_needed:
            break
    return solvers.make_grasp(np.concatenate(picked_p), np.concatenate(picked_n), friction=FRICTION,
                              model="hard", center=np.zeros(3),
                              torque_scale=np.concatenate(picked_rho))


def random_wrenches(rng, n):
    w = np.tile(GRAVITY, (n, 1))
    w[:, 3:] = rng.uniform(-TORQUE_RANGE, TORQUE_RANGE, (n, 3))
    return w


def scaled(w, rho):
    """The wrench as optimal_forces scales it internally: torque entries divided by rho."""
    ws = np.array(w, float)
    ws[3:] /= rho
    return ws


# --------------------------------------------------------------------------- timing

def stats(samples_ms):
    a = np.asarray(samples_ms, float)
    return {"median_ms": round(float(np.median(a)), 4), "p90_ms": round(float(np.percentile(a, 90)), 4),
            "min_ms": round(float(a.min()), 4), "n_samples": int(a.size)}


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def repeat_pairs(fns, batch_sizes, reps, budget_s):
    """Run each fn once per repeat, alternating, for min..max repeats within the budget.

    Returns per-fn lists of per-grasp ms (call time / batch size) and each fn's first
    output."""
    lo, hi = reps
    samples = [[] for _ in fns]
    first = [None] * len(fns)
    t_begin = time.perf_counter()
    for r in range(hi):
        for j, (fn, n) in enumerate(zip(fns, batch_sizes)):
            gc.collect()
            dt, out = timed(fn)
            samples[j].append(dt * 1e3 / n)
            if r == 0:
                first[j] = out
        if r + 1 >= lo and time.perf_counter() - t_begin > budget_s:
            break
    return samples, first


def ratio(base, fast):
    return round(float(base["median_ms"] / fast["median_ms"]), 3) if fast["median_ms"] > 0 else None


# --------------------------------------------------------------------------- sections

def bench_epsilon(rng, cfg):
    out = {}
    for k in KS:
        for m in MS:
            n, nc = cfg["eps_n"][(k, m)], cfg["eps_closed_n"][(k, m)]
            g, is_box = candidates(rng, n, k)
            gcl = closed_pool(rng, nc, k, m)
            pb, nb = sample_box(rng, n, k)
            gbox = solvers.make_grasp(pb, nb, friction=FRICTION, model="hard", center=np.zeros(3),
                                      torque_scale=float(np.linalg.norm(BOX_HALF)))

            def fast(grasp=g):
                return np.asarray(solvers.epsilon_l1(grasp, m))

            def base(grasp=g):
                return epsilon_l1_baseline(solvers.primitive_wrenches(grasp, m))

            def fast_b(grasp=gbox):
                return np.asarray(solvers.epsilon_l1(grasp, m))

            def base_b(grasp=gbox):
                return epsilon_l1_baseline(solvers.primitive_wrenches(grasp, m))

            def fast_c(grasp=gcl):
                return np.asarray(solvers.epsilon_l1(grasp, m))

            def base_c(grasp=gcl):
                return epsilon_l1_baseline(solvers.primitive_wrenches(grasp, m))

            fast(g.select(slice(0, 2)))  # warm-up (HiGHS instance, imports)
            (sf, sb, sfb, sbb, sfc, sbc), (ef, eb, efb, ebb, efc, ebc) = repeat_pairs(
                [fast, base, fast_b, base_b, fast_c, base_c],
                [n, n, n, n, gcl.batch_size, gcl.batch_size],
                cfg["eps_reps"], cfg["eps_budget_s"])
            closed = ef > 0
            # Cross-check against the LP closure test (not timed): epsilon must be > 0
            # exactly on the closed grasps; a disagreement means a hull failed.
            lin_r = solvers.force_closure_linear(g, m).closed
            lin_c = solvers.force_closure_linear(gcl, m).closed

            def compare(a, b):
                d = np.abs(a - b)
                return {"max_abs_diff": float(d.max()), "bit_identical": bool(np.array_equal(a, b)),
                        "n_different": int((a != b).sum()),
                        "n_different_gt_1e-12": int((d > 1e-12).sum())}

            real = {"batch_size": n,
                    "closed_fraction": round(float(closed.mean()), 4),
                    "closed_fraction_box": round(float(closed[is_box].mean()), 4),
                    "closed_fraction_sphere": round(float(closed[~is_box].mean()), 4),
                    "fast": stats(sf), "baseline": stats(sb), "ratio": ratio(stats(sb), stats(sf)),
                    "values": compare(ef, eb),
                    "lp_closed_but_epsilon_zero": int((lin_r & ~closed).sum()),
                    "epsilon_positive_but_lp_not_closed": int((~lin_r & closed).sum())}
            only = {"batch_size": gcl.batch_size, "all_epsilon_positive": bool((efc > 0).all()),
                    "lp_closed_but_epsilon_zero": int((lin_c & (efc <= 0)).sum()),
                    "fast": stats(sfc), "baseline": stats(sbc), "ratio": ratio(stats(sbc), stats(sfc)),
                    "values": compare(efc, ebc)}
            box = {"batch_size": n, "closed_fraction": round(float((efb > 0).mean()), 4),
                   "fast": stats(sfb), "baseline": stats(sbb), "ratio": ratio(stats(sbb), stats(sfb)),
                   "values": compare(efb, ebb)}
            out[f"k{k}_m{m}"] = {"k": k, "m": m, "realistic": real, "box_candidates": box,
                                 "closed_only": only}
            log(f"epsilon k={k} m={m}: realistic fast {real['fast']['median_ms']:.3f} ms, "
                f"baseline {real['baseline']['median_ms']:.3f} ms, x{real['ratio']:.2f}, "
                f"closed {real['closed_fraction']:.2f}; box candidates x{box['ratio']:.2f} "
                f"(closed {box['closed_fraction']:.2f}); closed-only x{only['ratio']:.2f}")
    return out


def bench_closure(rng, cfg):
    lin, exact = {}, {}
    n = cfg["closure_n"]
    for k in KS:
        g, is_box = candidates(rng, n, k)
        solvers.force_closure_exact(g.select(slice(0, 2)))  # warm-up (Clarabel set-up for k)
        for m in MS:
            solvers.force_closure_linear(g.select(slice(0, 2)), m)
            (s,), (res,) = repeat_pairs([lambda: solvers.force_closure_linear(g, m)], [n],
                                        cfg["closure_reps"], cfg["closure_budget_s"])
            lin[f"k{k}_m{m}"] = {"k": k, "m": m, "batch_size": n, "time": stats(s),
                                 "closed_fraction": round(float(res.closed.mean()), 4),
                                 "closed_fraction_box": round(float(res.closed[is_box].mean()), 4),
                                 "closed_fraction_sphere": round(float(res.closed[~is_box].mean()), 4)}
            log(f"force_closure_linear k={k} m={m}: {stats(s)['median_ms']:.3f} ms/grasp")
        (s,), (res,) = repeat_pairs([lambda: solvers.force_closure_exact(g)], [n],
                                    cfg["closure_reps"], cfg["closure_budget_s"])
        # Diagnostic: circumscribed 64-edge pyramids contain the exact cones, so a grasp
        # they do not close cannot be force closed with exact cones either.
        circ = solvers.force_closure_linear(g, 64, "circumscribed")
        lin8 = solvers.force_closure_linear(g, 8)
        suspicious = res.closed & ~circ.closed
        exact[f"k{k}"] = {"k": k, "m": "exact cones (m not used)", "batch_size": n, "time": stats(s),
                          "closed_fraction": round(float(res.closed.mean()), 4),
                          "closed_fraction_box": round(float(res.closed[is_box].mean()), 4),
                          "closed_fraction_sphere": round(float(res.closed[~is_box].mean()), 4),
                          "closed_fraction_inscribed_m8": round(float(lin8.closed.mean()), 4),
                          "closed_but_not_by_circumscribed_m64": int(suspicious.sum()),
                          "their_margins": [float(x) for x in res.margin[suspicious][:10]],
                          "statuses": {str(st): int((res.status == st).sum()) for st in set(res.status)}}
        log(f"force_closure_exact k={k}: {stats(s)['median_ms']:.3f} ms/grasp, "
            f"{int(suspicious.sum())} closed only within solver tolerance")
    return lin, exact


def bench_socp(rng, cfg):
    out = {}
    for k in KS:
        n = cfg["socp_grasps"]
        pool = closed_pool(rng, n, k, 8)
        singles = [single(pool, i) for i in range(n)]
        W1 = random_wrenches(rng, n)
        G = [solvers.grasp_map(s) for s in singles]
        rho = pool.torque_scale

        # warm-up: Clarabel structure for this k, cvxpy's first canonicalisation
        solvers.optimal_forces(singles[0], W1[0])
        solvers.optimal_forces(pool.select(slice(0, 2)), W1[0])
        rebuilt_min_normal_force(G[0], pool.friction[0], scaled(W1[0], rho[0]))

        # (A) one wrench each on many grasps: loop of single-grasp calls, one sample per call
        lo, hi = cfg["socp_reps"]
        fastA, objA, statusA = [], np.full(n, np.nan), {}
        t_begin = time.perf_counter()
        for r in range(hi):
            gc.collect()
            for i in range(n):
                t0 = time.perf_counter()
                res = solvers.optimal_forces(singles[i], W1[i], objective="min_normal_sum", cone="exact")
                fastA.append((time.perf_counter() - t0) * 1e3)
                if r == 0:
                    objA[i] = res.objective_value if res.status == "optimal" else np.nan
                    statusA[res.status] = statusA.get(res.status, 0) + 1
            if r + 1 >= lo and time.perf_counter() - t_begin > cfg["socp_budget_s"]:
                break
        nb = min(n, cfg["cvxpy_calls_each"])
        baseA, bobjA = [], np.full(nb, np.nan)
        gc.collect()
        for i in range(nb):
            t0 = time.perf_counter()
            v = rebuilt_min_normal_force(G[i], pool.friction[i], scaled(W1[i], rho[i]))
            baseA.append((time.perf_counter() - t0) * 1e3)
            bobjA[i] = v

        # (B) many wrenches on one grasp: one call with R wrenches, time / R per sample
        ng, R = cfg["socp_many_grasps"], cfg["socp_many_wrenches"]
        WB = [random_wrenches(rng, R) for _ in range(ng)]
        fastB, relB, statusB = [], [], {}
        t_begin = time.perf_counter()
        first_results = [None] * ng
        for r in range(hi):
            gc.collect()
            for j in range(ng):
                t0 = time.perf_counter()
                res = solvers.optimal_forces(singles[j], WB[j], objective="min_normal_sum", cone="exact")
                fastB.append((time.perf_counter() - t0) * 1e3 / R)
                if r == 0:
                    first_results[j] = res
            if r + 1 >= lo and time.perf_counter() - t_begin > cfg["socp_budget_s"]:
                break
        baseB = []
        per = cfg["cvxpy_many_per_grasp"]
        gc.collect()
        for j in range(ng):
            for i in range(per):
                t0 = time.perf_counter()
                v = rebuilt_min_normal_force(G[j], pool.friction[j], scaled(WB[j][i], rho[j]))
                baseB.append((time.perf_counter() - t0) * 1e3)
                res = first_results[j][i]
                if res.status == "optimal" and np.isfinite(v):
                    relB.append(abs(res.objective_value - v) / max(abs(v), 1e-12))
        for results in first_results:
            for res in results:
                statusB[res.status] = statusB.get(res.status, 0) + 1

        # (C) for information: one wrench on a batch, one batched call
        (sC,), _ = repeat_pairs([lambda: solvers.optimal_forces(pool, GRAVITY)], [n],
                                cfg["socp_reps"], cfg["socp_budget_s"])

        # (D) for information: unfiltered candidates (many cannot resist the wrench)
        nu = cfg["socp_unfiltered"]
        cand, _ = candidates(rng, nu, k)
        cs = [single(cand, i) for i in range(nu)]
        WU = random_wrenches(rng, nu)
        fastD, statusD = [], {}
        gc.collect()
        for i in range(nu):
            t0 = time.perf_counter()
            res = solvers.optimal_forces(cs[i], WU[i])
            fastD.append((time.perf_counter() - t0) * 1e3)
            statusD[res.status] = statusD.get(res.status, 0) + 1

        both = np.isfinite(objA[:nb]) & np.isfinite(bobjA)
        relA = np.abs(objA[:nb][both] - bobjA[both]) / np.maximum(np.abs(bobjA[both]), 1e-12)
        fA, bA, fB, bB = stats(fastA), stats(baseA), stats(fastB), stats(baseB)
        out[f"k{k}"] = {
            "k": k, "m": "exact cones (m not used)",
            "one_wrench_each_on_many_grasps": {
                "grasps": n, "fast": fA, "baseline_cvxpy_rebuild": bA, "baseline_calls": nb,
                "ratio": ratio(bA, fA), "statuses": statusA,
                "objective_max_rel_diff": float(relA.max()) if relA.size else None,
                "objective_pairs_compared": int(relA.size)},
            "many_wrenches_on_one_grasp": {
                "grasps": ng, "wrenches_per_call": R, "fast_per_wrench": fB,
                "baseline_cvxpy_rebuild": bB, "baseline_calls": len(baseB),
                "ratio": ratio(bB, fB), "statuses": statusB,
                "objective_max_rel_diff": float(max(relB)) if relB else None,
                "objective_pairs_compared": len(relB)},
            "one_wrench_on_batch_one_call": {"grasps": n, "fast_per_grasp": stats(sC),
                                             "ratio_vs_baseline": ratio(bA, stats(sC))},
            "unfiltered_candidates_single_calls": {"grasps": nu, "fast": stats(fastD),
                                                   "statuses": statusD},
        }
        log(f"socp k={k}: per grasp {fA['median_ms']:.3f} ms vs cvxpy {bA['median_ms']:.2f} ms "
            f"(x{ratio(bA, fA):.1f}); per wrench {fB['median_ms']:.3f} ms (x{ratio(bB, fB):.1f})")
    return out


# --------------------------------------------------------------------------- single calls

def williams_orders(n: int) -> list[list[int]]:
    """Orders of n functions in which each runs as often just after each other one (a
    Williams design: n rows for even n, 2n for odd n; first row 0, 1, n-1, 2, n-2, ...,
    the others shifted, and for odd n their reverses too)."""
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(x + r) % n for x in first] for r in range(n)]
    return rows + [row[::-1] for row in rows] if n % 2 else rows


def interleaved(fns, reps, rotate=True):
    """Each fn once per repeat, alternating, ``reps`` times: per-fn lists of seconds (CPU
    time of this thread, which other processes on a shared machine disturb less than
    wall time) and each fn's first output.

    The order changes every repeat (:func:`williams_orders`), so each fn runs as often
    right after each other one: whatever runs just after a large hull was measured
    8-15 % slower (its caches cold), which a fixed order charges to one side only.
    ``rotate=False`` keeps the order (the SOCP's pair of calls, whose second must follow
    its first)."""
    samples = [[] for _ in fns]
    first = [None] * len(fns)
    orders = williams_orders(len(fns)) if rotate else [list(range(len(fns)))]
    for r in range(reps):
        for j in orders[r % len(orders)]:
            t0 = time.thread_time()
            out = fns[j]()
            samples[j].append(time.thread_time() - t0)
            if first[j] is None:
                first[j] = (out,)
    return samples, [f[0] for f in first]


def reps_for(fns, reps: int, budget_s: float = 0.01, cap: int = 60) -> int:
    """At least ``reps`` repeats, more for cheap calls (up to ``cap``): enough that each fn
    takes about ``budget_s`` in all. A least-of-5 of a 0.1 ms call is one burst of another
    process away from its value on this shared machine (k = 2 cells read 0.92x and 1.5x
    in two runs of the same code)."""
    longest = 0.0
    for fn in fns:
        t0 = time.thread_time()
        fn()
        longest = max(longest, time.thread_time() - t0)
    return int(min(cap, max(reps, np.ceil(budget_s / max(longest, 1e-6)))))


def per_grasp_ratio(num, den):
    """Median over grasps of (min over repeats of num) / (min over repeats of den)."""
    return round(float(np.median([min(a) / min(b) for a, b in zip(num, den)])), 3)


def ms(samples):
    return round(float(np.median([min(s) for s in samples])) * 1e3, 4)


def bench_single(rng, cfg):
    """The single-call table: one grasp per call, each against its floor, interleaved."""
    from graspq.api.measures import quality_measures
    from graspq.api.schemas import DEFAULT_QUALITY_METRICS
    from graspq.solvers import quality as Q
    from graspq.solvers.closure_fast import positive_span_lp
    from graspq.solvers.hull import hull_facets

    reps, n = cfg["single_reps"], cfg["single_grasps"]
    out = {}

    # eps_L1, k = 4, m = 8, closed grasps: the call against its own final qhull call + LP
    pool = closed_pool(rng, n, 4, 8)
    rows = {"call": [], "floor": []}
    for i in range(pool.batch_size):
        g = single(pool, i)
        W = solvers.primitive_wrenches(g, 8)
        _, _, chosen = Q.nearest_facet(W, edges=8)
        final = W.T[chosen]
        (c, h, lp), _ = interleaved([lambda: solvers.epsilon_l1(g, 8),
                                     lambda: hull_facets(final, premerge=False),
                                     lambda: positive_span_lp(W)], reps)
        rows["call"].append(c)
        rows["floor"].append([a + b for a, b in zip(h, lp)])
    r = per_grasp_ratio(rows["call"], rows["floor"])
    out["eps_l1_k4_m8_vs_final_qhull_plus_lp"] = {
        "grasps": pool.batch_size, "call_ms": ms(rows["call"]), "floor_ms": ms(rows["floor"]),
        "ratio": r, "target": 1.5, "met": r <= 1.5}

    # eps_L1, k = 2, m = 8: single calls against the batched per-grasp time
    cand, _ = candidates(rng, n, 2)
    singles = [single(cand, i) for i in range(n)]

    def loop():
        for s in singles:
            solvers.epsilon_l1(s, 8)

    (a, b), _ = interleaved([loop, lambda: solvers.epsilon_l1(cand, 8)], reps)
    r = round(min(a) / min(b), 3)
    out["eps_l1_k2_m8_single_vs_batched"] = {"grasps": n, "single_ms": round(min(a) / n * 1e3, 4),
                                             "batched_per_grasp_ms": round(min(b) / n * 1e3, 4),
                                             "ratio": r, "target": 3.0, "met": r <= 3.0}

    # min-normal-force SOCP, k = 4: the call against Clarabel's own solve time, and cvxpy
    pool = closed_pool(rng, n, 4, 8)
    W1 = random_wrenches(rng, n)
    calls, inside, cvx = [], [], []
    for i in range(pool.batch_size):
        g = single(pool, i)
        G, rho = solvers.grasp_map(g), float(pool.torque_scale[i])
        solver_ms = []

        def call(g=g, w=W1[i]):
            res = solvers.optimal_forces(g, w)
            solver_ms.append(res.solver_ms / 1e3)
            return res.objective_value

        # two calls per cvxpy rebuild: the second is not run cold after cvxpy's canonicalisation
        (c0, c, v), _ = interleaved([call, call, lambda: rebuilt_min_normal_force(G, pool.friction[i], scaled(W1[i], rho))],
                                    max(2, reps // 2), rotate=False)
        solver_ms[:] = solver_ms[1::2]
        calls.append(c)
        inside.append(solver_ms)
        cvx.append(v)
    r1, r2 = per_grasp_ratio(calls, inside), per_grasp_ratio(cvx, calls)
    out["socp_k4_vs_clarabel_solve"] = {"grasps": pool.batch_size, "call_ms": ms(calls), "clarabel_ms": ms(inside),
                                        "ratio": r1, "target": 1.5, "met": r1 <= 1.5}
    out["socp_k4_speedup_vs_cvxpy_rebuilt"] = {"cvxpy_ms": ms(cvx), "ratio": r2, "target": 15, "met": r2 >= 15}

    # eps_L1 against one plain ConvexHull of all primitive wrenches, every k and m
    cells, worst = {}, np.inf
    for m in cfg["single_hull_ms"]:
        for k in cfg["single_hull_ks"]:
            grasp = closed_pool(rng, cfg["single_hull_grasps"], k, m) if k > 2 else candidates(rng, 4, k)[0]
            fast, plain = [], []
            for i in range(grasp.batch_size):
                g = single(grasp, i)
                # the baseline as in the epsilon section: primitive wrenches, then one plain hull
                pair = [lambda: solvers.epsilon_l1(g, m),
                        lambda: epsilon_l1_baseline(solvers.primitive_wrenches(g, m))]
                (f, p), _ = interleaved(pair, reps_for(pair, cfg["single_hull_reps"]))
                fast.append(f)
                plain.append(p)
            ratios = [min(p) / min(f) for f, p in zip(fast, plain)]
            worst = min(worst, min(ratios))
            cells[f"k{k}_m{m}"] = {"grasps": grasp.batch_size, "closed": k > 2, "fast_ms": ms(fast),
                                   "plain_hull_ms": ms(plain), "min_speedup": round(min(ratios), 3),
                                   "median_speedup": round(float(np.median(ratios)), 3)}
        log(f"single: hull cells m={m} done, worst speedup so far {worst:.2f}")
    m8 = [v["median_speedup"] for key, v in cells.items() if key.endswith("_m8") and v["closed"]]
    out["eps_l1_vs_one_plain_hull"] = {"cells": cells, "worst_speedup": round(worst, 3), "met": worst >= 1.0}
    out["eps_l1_closed_m8_vs_qhull_offset"] = {"median_speedups": m8, "min_of_medians": round(min(m8), 3),
                                               "target": 3.0, "met": min(m8) >= 3.0}

    # eps_Linf, the exact-cone interval and /v1/quality's default set, against eps_L1
    pool = closed_pool(rng, cfg["single_linf_grasps"], 4, 8)
    e1, einf, ex, dflt, base = [], [], [], [], []
    for i in range(pool.batch_size):
        g = single(pool, i)
        (a, b, c, d, e), _ = interleaved([
            lambda: solvers.epsilon_l1(g, 8), lambda: solvers.epsilon_linf(g, 8),
            lambda: solvers.exact_cone_epsilon(g, m0=8),
            lambda: quality_measures(g, 8, set(DEFAULT_QUALITY_METRICS)),
            lambda: quality_measures(g, 8, {"force_closure", "epsilon_l1"})], max(2, reps // 3))
        e1.append(a), einf.append(b), ex.append(c), dflt.append(d), base.append(e)
    for name, s, ref, target in (("eps_linf_k4_m8_vs_eps_l1", einf, e1, 5.0),
                                 ("exact_cone_interval_vs_eps_l1", ex, e1, 10.0),
                                 ("quality_default_vs_closure_plus_eps_l1", dflt, base, 5.0)):
        r = per_grasp_ratio(s, ref)
        out[name] = {"grasps": pool.batch_size, "ms": ms(s), "reference_ms": ms(ref), "ratio": r,
                     "worst_ratio": round(max(min(a) / min(b) for a, b in zip(s, ref)), 3),
                     "target": target, "met": r <= target}
    for key, v in out.items():
        if "ratio" in v:
            log(f"single: {key}: x{v['ratio']} (target {v.get('target')}, met {v.get('met')})")
    return out


# --------------------------------------------------------------------------- report

def python_loop_s(n: int = 3_000_000) -> float:
    """Seconds for n additions in a plain Python loop, least of three: how fast this
    (shared, virtual) machine runs at the moment, to compare runs taken hours apart."""
    best = float("inf")
    for _ in range(3):
        t0, s = time.perf_counter(), 0
        for i in range(n):
            s += i
        best = min(best, time.perf_counter() - t0)
    return round(best, 3)


def machine_info():
    def ver(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    cpu = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = None
    return {
        "python": sys.version.split()[0], "implementation": platform.python_implementation(),
        "platform": platform.platform(), "cpu": cpu,
        "nproc": os.cpu_count(), "nproc_available": affinity,
        "numpy": ver("numpy"), "scipy": ver("scipy"), "clarabel": ver("clarabel"),
        "highspy": ver("highspy"), "cvxpy": ver("cvxpy"),
        "load_average_at_end": [round(x, 2) for x in os.getloadavg()],
        "python_loop_s_at_end": python_loop_s(),
        "blas_threads_env": {v: os.environ.get(v) for v in
                             ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
    }


def targets(eps, lin, socp):
    s4 = socp["k4"]
    A, B = s4["one_wrench_each_on_many_grasps"], s4["many_wrenches_on_one_grasp"]
    t = {
        "socp_k4_le_0.2ms": {
            "one_wrench_each_on_many_grasps": {"median_ms": A["fast"]["median_ms"],
                                               "met": A["fast"]["median_ms"] <= 0.2},
            "many_wrenches_on_one_grasp": {"median_ms": B["fast_per_wrench"]["median_ms"],
                                           "met": B["fast_per_wrench"]["median_ms"] <= 0.2},
        },
        "socp_k4_ge_25x_vs_cvxpy_rebuild": {
            "one_wrench_each_on_many_grasps": {"ratio": A["ratio"], "met": A["ratio"] >= 25},
            "many_wrenches_on_one_grasp": {"ratio": B["ratio"], "met": B["ratio"] >= 25},
        },
    }
    lin_cases = {key: {"median_ms": v["time"]["median_ms"], "met": v["time"]["median_ms"] <= 0.5}
                 for key, v in lin.items()}
    t["force_closure_linear_le_0.5ms"] = {"cases": lin_cases,
                                          "all_met": all(c["met"] for c in lin_cases.values())}
    # The target's batch: "a realistic candidate batch (most candidates not force closed)".
    # Every batch measured with a closed fraction below one half is held to the target;
    # the others are reported as outside its condition.
    eps_cases, outside = {}, {}
    for key, v in eps.items():
        for batch in ("realistic", "box_candidates"):
            r = v[batch]
            case = {"ratio": r["ratio"], "closed_fraction": r["closed_fraction"],
                    "max_abs_diff": r["values"]["max_abs_diff"],
                    "met": r["ratio"] >= 3 and r["values"]["max_abs_diff"] <= 1e-12}
            (eps_cases if r["closed_fraction"] < 0.5 else outside)[f"{key}_{batch}"] = case
    t["epsilon_most_not_closed_ge_3x_identical"] = {
        "cases": eps_cases, "all_met": all(c["met"] for c in eps_cases.values()),
        "batches_mostly_closed_not_held_to_target": outside,
    }
    return t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="~20 s smoke run (small batches)")
    ap.add_argument("--single-only", action="store_true", help="only the single-call table")
    ap.add_argument("--seed", type=int, default=SEED, help=f"random seed (default {SEED})")
    ap.add_argument("--out", type=Path, default=None,
                    help="output file (default bench/results/core.json, core-quick.json with --quick)")
    args = ap.parse_args(argv)
    cfg = QUICK if args.quick else FULL
    out_path = args.out or ROOT / "bench" / "results" / ("core-quick.json" if args.quick else "core.json")

    t0 = time.perf_counter()
    load_before = [round(x, 2) for x in os.getloadavg()]
    loop_before = python_loop_s()
    rng = np.random.default_rng(args.seed)
    log(f"{'quick' if args.quick else 'full'} run, seed {args.seed}")
    contention = {}

    def section(name, fn):
        # CPU time / wall time of this (single-threaded) process: well below 1 means
        # other processes took the CPU during the section and its timings are inflated.
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn(rng, cfg)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        contention[name] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                            "cpu_over_wall": round(cpu / wall, 3),
                            "load_average_after": [round(x, 2) for x in os.getloadavg()]}
        return out

    single_calls = section("single", bench_single)
    if args.single_only:
        text = json.dumps({"benchmark": "graspq-core-single", "seed": args.seed, "single_call": single_calls,
                           "machine": {**machine_info(), "load_average_at_start": load_before,
                                       "python_loop_s_at_start": loop_before,
                                       "contention_by_section": contention}}, indent=2)
        out_path = args.out or ROOT / "bench" / "results" / "core-single.json"
        out_path.write_text(text + "\n")
        print(text)
        return
    lin, exact = section("closure", bench_closure)
    socp = section("socp", bench_socp)
    eps = section("epsilon", bench_epsilon)
    report = {
        "benchmark": "graspq-core",
        "mode": "quick" if args.quick else "full",
        "seed": args.seed,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {**machine_info(), "load_average_at_start": load_before,
                    "python_loop_s_at_start": loop_before, "contention_by_section": contention},
        "setup": {
            "objects": {"box_half_extents_m": BOX_HALF.tolist(), "sphere_radius_m": SPHERE_R,
                        "mix": "half box, half sphere, shuffled",
                        "torque_scale_m": {"box": float(np.linalg.norm(BOX_HALF)), "sphere": SPHERE_R}},
            "friction": FRICTION, "model": "hard", "center": "object centroid (origin)",
            "wrench": "gravity [0,0,-1,0,0,0] N plus torques uniform in +-%g N m per axis" % TORQUE_RANGE,
            "socp_grasps": "candidates force closed with inscribed 8-edge pyramids",
            "timing": ("time.perf_counter; batched calls: call time / batch size, median and p90 "
                       "over repeats; per-call loops: one sample per call; ratio = baseline "
                       "median / fast median"),
            "epsilon_baseline_timed": "primitive_wrenches(grasp, m) + epsilon_l1_baseline(W)",
            "socp_baseline": "bench/baselines.rebuilt_min_normal_force(G, mu, w / torque scale)",
        },
        "epsilon_l1": eps,
        "force_closure_linear": lin,
        "force_closure_exact": exact,
        "min_normal_force_socp": socp,
        "single_call": single_calls,
        "targets": targets(eps, lin, socp),
        "total_seconds": round(time.perf_counter() - t0, 2),
    }
    text = json.dumps(report, indent=2)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.name + ".tmp")
    tmp.write_text(text + "\n")
    os.replace(tmp, out_path)
    print(text)
    log(f"done in {report['total_seconds']:.1f} s; wrote {out_path}")


if __name__ == "__main__":
    main()
