"""Validation: how well does each analytic grasp metric predict simulated success?

For each YCB object (16,384-face scans from /work/shared/meshes, masses from
ycb_mass.json):

1. Candidates: every collision-free antipodal parallel-jaw pose the sampler finds
   (``meshes.parallel_jaw.sample_antipodal``: closing lines, each with 8 approach
   directions), not only the best ranked; when there are more than ``--candidates``,
   a seeded uniform subsample of that many.
2. Every metric of ``meshes.ranking.METRICS`` on every candidate
   (``meshes.ranking.rank_grasps``, soft-finger jaw contacts, friction ``--friction``,
   robust metrics at the default perturbation). Candidates whose jaws find no
   contacts get -inf (the lowest rank).
3. Simulated success of every candidate (``graspq.sim.simulate_grasps``, default
   protocol, the same friction).
4. ROC AUC of each metric against simulated success, per object and pooled: the
   Mann-Whitney U statistic divided by n_success * n_failure, ties counted half
   (scipy.stats.rankdata's average ranks). 0.5 is chance; NaN when an object's
   candidates all succeed or all fail.
5. The success rate of synthesis's top 10 (``synthesize_parallel_jaw(count=10)``, its
   default metric) per object, and with ``--top-metrics`` the same for other metrics.

Prints JSON and writes bench/results/validity.json. ``--markdown`` prints the README
tables from an existing results file instead. Usage:
``python bench/validity.py [--candidates 250] [--objects ...]`` or
``python bench/validity.py --markdown [bench/results/validity.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import rankdata

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from graspq.meshes.gripper import ParallelJawGripper  # noqa: E402
from graspq.meshes.loading import load_mesh  # noqa: E402
from graspq.meshes.parallel_jaw import sample_antipodal  # noqa: E402
from graspq.meshes.metrics import DEFAULT_METRIC, Task  # noqa: E402
from graspq.meshes.ranking import METRICS, evaluate  # noqa: E402
from graspq.meshes.synthesis import synthesize_parallel_jaw  # noqa: E402
from graspq.sim import Protocol, simulate_grasps  # noqa: E402

SHARED = ROOT.parent / "shared" / "meshes"
OBJECTS = ["ycb_banana", "ycb_bleach_cleanser", "ycb_cracker_box", "ycb_extra_large_clamp",
           "ycb_gelatin_box", "ycb_hammer", "ycb_mug", "ycb_mustard_bottle", "ycb_power_drill",
           "ycb_scissors", "ycb_sugar_box", "ycb_tennis_ball", "ycb_tomato_soup_can"]
RESULTS = ROOT / "bench" / "results" / "validity.json"


def roc_auc(score: np.ndarray, success: np.ndarray) -> float:
    """P(score of a success > score of a failure), ties counted half (Mann-Whitney U).

    >>> roc_auc(np.array([0.1, 0.4, 0.4, 0.9]), np.array([False, False, True, True]))
    0.875
    >>> bool(np.isnan(roc_auc(np.array([1.0, 2.0]), np.array([True, True]))))
    True
    """
    success = np.asarray(success, bool)
    n1, n0 = int(success.sum()), int((~success).sum())
    if n1 == 0 or n0 == 0:
        return float("nan")
    ranks = rankdata(np.asarray(score, float))  # average ranks: ties count half
    u = ranks[success].sum() - n1 * (n1 + 1) / 2
    return float(u / (n1 * n0))


def auc_difference_intervals(values: dict, success: list, baseline: str,
                             rounds: int = 2000, seed: int = 0) -> dict[str, list[float]]:
    """95 % interval of pooled AUC(m) - AUC(baseline) for every other metric m: a paired
    bootstrap, the candidates resampled with replacement within each object (``values[m]``
    and ``success`` are lists with one array per object); every metric sees the same
    resamples."""
    rng = np.random.default_rng(seed)
    others = [m for m in values if m != baseline]
    diffs: dict[str, list[float]] = {m: [] for m in others}
    for _ in range(rounds):
        pick = [rng.integers(len(s), size=len(s)) for s in success]
        ok = np.concatenate([s[i] for s, i in zip(success, pick)])
        auc = {m: roc_auc(np.concatenate([v[i] for v, i in zip(values[m], pick)]), ok)
               for m in [baseline, *others]}
        for m in others:
            diffs[m].append(auc[m] - auc[baseline])
    return {m: [round(float(q), 4) for q in np.percentile(d, [2.5, 97.5])] for m, d in diffs.items()}


def candidates(lm, gripper, friction: float, cap: int, seed: int):
    """All collision-free antipodal poses (twice the surface samples until at least
    ``cap`` are found, from 400 up to 6400), then a seeded subsample of ``cap``."""
    samples = 400
    for _ in range(5):
        found = sample_antipodal(lm.mesh, gripper, friction, samples=samples, seed=seed)
        if len(found) >= cap:
            break
        samples *= 2
    total = len(found)
    if total > cap:
        keep = np.sort(np.random.default_rng(seed).choice(total, cap, replace=False))
        found = found.take(keep)
    return found, total


def metric_values(lm, grasps, friction: float, gripper, seed: int, task: Task):
    """Every rank metric of every candidate in one evaluation (the check, the patches and
    the robust samples shared); invalid candidates get -inf. Also the check's reasons."""
    d = lm.grasp_defaults()
    ev = evaluate(lm.mesh, grasps, list(METRICS), d["center"], d["torque_scale"], friction=friction,
                  gripper=gripper, seed=seed, task=task)
    out = {m: np.array([-np.inf if x is None else float(x) for x in ev.values[m]]) for m in METRICS}
    return out, ev.reason


def validate_object(name: str, mass: float, args, cache_dir: Path) -> dict:
    gripper = ParallelJawGripper()
    lm = load_mesh(SHARED / f"{name}.obj")
    t = time.perf_counter()
    grasps, found = candidates(lm, gripper, args.friction, args.candidates, args.seed)
    t_sample = time.perf_counter() - t
    t = time.perf_counter()
    task = Task(mass, lm.center_of_mass)
    values, check = metric_values(lm, grasps, args.friction, gripper, args.seed, task)
    t_metrics = time.perf_counter() - t
    t = time.perf_counter()
    s = simulate_grasps(lm, grasps.poses(), grasps.opening, mass=mass, friction=args.friction,
                        gripper=gripper, cache_dir=cache_dir)
    t_sim = time.perf_counter() - t
    success = s.success
    d = lm.grasp_defaults()
    top_rates = {}
    for metric in args.top_metrics:
        top = synthesize_parallel_jaw(lm.mesh, d["center"], d["torque_scale"], count=10, gripper=gripper,
                                      friction=args.friction, seed=args.seed, task=task, metric=metric)
        top_sim = simulate_grasps(lm, top.grasps.poses(), top.grasps.opening, mass=mass,
                                  friction=args.friction, gripper=gripper, cache_dir=cache_dir)
        top_rates[metric] = round(float(top_sim.success.mean()), 4) if len(top.grasps) else None
    top = synthesize_parallel_jaw(lm.mesh, d["center"], d["torque_scale"], count=10, gripper=gripper,
                                  friction=args.friction, seed=args.seed, task=task)
    top_sim = simulate_grasps(lm, top.grasps.poses(), top.grasps.opening, mass=mass,
                              friction=args.friction, gripper=gripper, cache_dir=cache_dir)
    reasons: dict[str, int] = {}
    for o in s.outcomes:
        reasons[str(o.reason)] = reasons.get(str(o.reason), 0) + 1
    row = {
        "object": name, "mass_kg": mass, "faces": lm.num_faces, "candidates_found": found,
        "candidates": len(grasps), "success_rate": round(float(success.mean()), 4),
        "outcomes": reasons,
        "check": {str(k): int(v) for k, v in zip(*np.unique(check.astype(str), return_counts=True))},
        "auc": {m: roc_auc(v, success) for m, v in values.items()},
        "top10": {"metric": top.metric, "grasps": len(top.grasps),
                  "success_rate": round(float(top_sim.success.mean()), 4) if len(top.grasps) else None,
                  "by_metric": top_rates},
        "decomposition": s.decomposition.summary(),
        "seconds": {"sample": round(t_sample, 2), "metrics": round(t_metrics, 2),
                    "simulate": round(t_sim, 2),
                    "ms_per_grasp": round(1000 * t_sim / max(len(grasps), 1), 2)},
    }
    print(json.dumps({k: row[k] for k in ("object", "candidates", "success_rate", "top10", "seconds")}),
          file=sys.stderr, flush=True)
    return row, values, success


def markdown(results: dict) -> str:
    """The README tables: AUC per metric (objects as rows, pooled last), and top-10 success."""
    metrics = results["metrics"]
    fmt = lambda x: "-" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.2f}"  # noqa: E731
    lines = ["| object | candidates | success | " + " | ".join(metrics) + " | top-10 success |",
             "|---|---:|---:|" + "---:|" * len(metrics) + "---:|"]
    for r in results["objects"]:
        lines.append(f"| {r['object'].removeprefix('ycb_')} | {r['candidates']} | {r['success_rate']:.2f} | "
                     + " | ".join(fmt(r["auc"][m]) for m in metrics)
                     + f" | {fmt(r['top10']['success_rate'])} |")
    p = results["pooled"]
    lines.append(f"| **pooled** | {p['candidates']} | {p['success_rate']:.2f} | "
                 + " | ".join(f"**{fmt(p['auc'][m])}**" for m in metrics)
                 + f" | {fmt(p['top10_success_rate'])} |")
    others = sorted({m for r in results["objects"] for m in r["top10"].get("by_metric", {})})
    if others:  # the top 10 of synthesis ranked by other metrics (--top-metrics)
        main = results["objects"][0]["top10"]["metric"]
        lines += ["", f"| top-10 success, synthesis ranked by | {main} (default) | " + " | ".join(others) + " |",
                  "|---|---:|" + "---:|" * len(others)]
        for r in results["objects"]:
            t = r["top10"]
            lines.append(f"| {r['object'].removeprefix('ycb_')} | {fmt(t['success_rate'])} | "
                         + " | ".join(fmt(t["by_metric"].get(m)) for m in others) + " |")
        mean = lambda xs: float(np.mean([x for x in xs if x is not None]))  # noqa: E731
        lines.append(f"| **mean** | {fmt(mean([r['top10']['success_rate'] for r in results['objects']]))} | "
                     + " | ".join(fmt(mean([r["top10"]["by_metric"].get(m) for r in results["objects"]]))
                                  for m in others) + " |")
    return "\n".join(lines)


def _json_safe(x):
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", type=int, default=250)
    ap.add_argument("--objects", nargs="+", default=OBJECTS)
    ap.add_argument("--friction", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--top-metrics", nargs="*", default=[],
                    help="also the top-10 success of synthesis ranked by each of these metrics")
    ap.add_argument("--cache-dir", default=str(Path(os.environ.get("TMPDIR", "/tmp")) / "graspq-sim-cache"))
    ap.add_argument("--markdown", nargs="?", const=str(RESULTS), default=None,
                    help="print the markdown tables of a results file and exit")
    args = ap.parse_args(argv)
    if args.markdown:
        print(markdown(json.loads(Path(args.markdown).read_text())))
        return 0
    masses = json.loads((SHARED / "ycb_mass.json").read_text())
    t0 = time.perf_counter()
    rows, pooled_values, pooled_success, top = [], {m: [] for m in METRICS}, [], []
    for name in args.objects:
        row, values, success = validate_object(name, masses[name.removeprefix("ycb_")], args,
                                               Path(args.cache_dir))
        rows.append(row)
        for m in METRICS:
            pooled_values[m].append(values[m])
        pooled_success.append(success)
        if row["top10"]["success_rate"] is not None:
            top.append(row["top10"]["success_rate"])
    success = np.concatenate(pooled_success)
    out = {
        "benchmark": "ROC AUC of analytic grasp metrics against simulated success",
        "metrics": list(METRICS), "friction": args.friction, "seed": args.seed,
        "protocol": {k: v for k, v in vars(Protocol()).items()},
        "objects": rows,
        "pooled": {"candidates": int(len(success)), "success_rate": round(float(success.mean()), 4),
                   "auc": {m: roc_auc(np.concatenate(pooled_values[m]), success) for m in METRICS},
                   "top10_success_rate": round(float(np.mean(top)), 4) if top else None,
                   # is another metric's pooled AUC really better than the default's?
                   "auc_minus_default_95": auc_difference_intervals(pooled_values, pooled_success,
                                                                    DEFAULT_METRIC)},
        "seconds": round(time.perf_counter() - t0, 1),
        "machine": {"python": platform.python_version(), "nproc": os.cpu_count(),
                    "platform": platform.platform()},
    }
    out = _json_safe(out)
    text = json.dumps(out, indent=2)
    print(text)
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(text + "\n")
    print(markdown(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
