"""Run one benchmark script on two checkouts, alternating, and print their figures side
by side: the "before and after" of a change that must not move the numbers.

    .venv/bin/python bench/before_after.py --before ../old core --quick
    .venv/bin/python bench/before_after.py --before ../old --before-script bench/http.py \
        http_service --duration 20 --workload mesh --client wrk

Each checkout runs its own ``bench/<name>.py`` with its own ``.venv/bin/python``, in
turn, ``--rounds`` times (before, after, before, after, ...), so that load on the
machine affects both alike. Every timing leaf of the scripts' JSON (keys ending in
``_ms``, ``_s`` or ``rps``/``per_s``) is paired by its path; per path the median over the rounds
(or, with ``--statistic min``, the least) is reported with after/before. Prints JSON and writes bench/results/before_after-<name>.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMING = ("_ms", "_s", "rps", "per_s", "_s_per_grasp")


def run(tree: Path, script: str, args: list[str]) -> dict:
    cmd = [str(tree / ".venv" / "bin" / "python"), str(tree / script), *args]
    r = subprocess.run(cmd, cwd=tree, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr[-4000:]}")
    return json.loads(r.stdout[r.stdout.index("{"):])


def leaves(x, path: str = "") -> dict[str, float]:
    """Numeric timing leaves of a JSON document, by slash-joined path."""
    out: dict[str, float] = {}
    if isinstance(x, dict):
        for k, v in x.items():
            out.update(leaves(v, f"{path}/{k}"))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            out.update(leaves(v, f"{path}[{i}]"))
    elif isinstance(x, (int, float)) and not isinstance(x, bool) and path.endswith(TIMING):
        out[path] = float(x)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", type=Path, required=True, help="the other checkout (with its own .venv)")
    ap.add_argument("--before-script", default=None, help="its script path if renamed (e.g. bench/http.py)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--statistic", choices=("median", "min"), default="median",
                    help="per path, over the rounds (min: least disturbed by load on a shared machine)")
    ap.add_argument("name", help="bench script name without .py: core, synthesis, http_service, ...")
    args, rest = ap.parse_known_args(argv)
    after_script = f"bench/{args.name}.py"
    before_script = args.before_script or after_script
    runs: dict[str, list[dict]] = {"before": [], "after": []}
    for i in range(args.rounds):
        for side, tree, script in (("before", args.before.resolve(), before_script), ("after", ROOT, after_script)):
            print(f"round {i + 1}/{args.rounds}: {side}", file=sys.stderr)
            runs[side].append(leaves(run(tree, script, rest)))
    common = sorted(set.intersection(*(set(r) for r in runs["before"] + runs["after"])))
    table = {}
    pick = statistics.median if args.statistic == "median" else min
    for path in common:
        b = pick(r[path] for r in runs["before"])
        a = pick(r[path] for r in runs["after"])
        table[path] = {"before": b, "after": a, "after_over_before": (a / b) if b else None}
    result = {"benchmark": args.name, "args": rest, "rounds": args.rounds, "statistic": args.statistic,
              "before": str(args.before),
              "figures": table, "runs": runs}
    text = json.dumps(result, indent=1)
    print(text)
    out = ROOT / "bench" / "results" / f"before_after-{args.name}.json"
    out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
