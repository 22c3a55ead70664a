"""The ``graspq rank`` and ``graspq synthesize`` subcommands (argument parsing and
output; the work is in :mod:`graspq.batch.pipeline` and :mod:`graspq.batch.jobs`).

Exit status: 0 success; 1 some object failed (``rank``); 2 bad input or usage; 3 every
object complete but some synthesis found no grasp (each one warned about with the reason,
e.g. a unit its extent suggests; ``--allow-empty`` makes that 0); 130 / 143 stopped by
SIGINT (Ctrl-C) / SIGTERM, after writing what finished and ``summary.json``.
"""

from __future__ import annotations

import argparse
import json
import sys

from graspq.meshes.metrics import DEFAULT_METRIC, DEFAULT_POINT_METRIC

from .manifest import DEFAULT_CHUNK


def _request_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("synthesis request (graspq synthesize, and rank over a directory of meshes)")
    g.add_argument("--request", metavar="JSON", help=(
        "the whole synthesis body (POST /v1/grasps/synthesize less mesh_id) as JSON text or @FILE; "
        "the options below override its fields"))
    g.add_argument("--gripper", choices=["parallel_jaw", "point_contacts"], default=None,
                   help="gripper type (default parallel_jaw)")
    g.add_argument("--preset", choices=["franka_panda", "robotiq_2f85", "custom"], default=None,
                   help="parallel-jaw gripper preset (default franka_panda; docs/grippers.md)")
    g.add_argument("--pose-frame", choices=["grasp_center", "hand"], default=None,
                   help="frame of the poses written out: grasp_center (default) or hand")
    g.add_argument("--contacts", type=int, default=None, help="contacts per grasp for point_contacts (3 to 6)")
    g.add_argument("--count", type=int, default=None, help="grasps to return (default 10)")
    g.add_argument("--friction", type=float, default=None, help="friction coefficient mu (default 0.5)")
    g.add_argument("--metric", default=None,
                   help=f"a synthesis metric (default {DEFAULT_METRIC} for parallel jaws, {DEFAULT_POINT_METRIC} "
                        "for point contacts; docs/metrics.md)")
    g.add_argument("--robust-samples", type=int, default=None,
                   help="Monte Carlo samples per grasp for robust statistics (default: none)")
    g.add_argument("--cone-edges", type=int, default=None, help="friction pyramid edges m (default 8)")
    g.add_argument("--seed", type=int, default=None, help="random seed (default 0)")
    p.add_argument("--units", default="m", choices=["m", "cm", "mm", "in"], help="unit of the mesh file(s)")
    p.add_argument("--allow-empty", action="store_true", help=(
        "exit 0 even when a synthesis finds no grasp (default: exit 3, with a warning and its "
        "reason per mesh, e.g. an extent that suggests millimetres)"))


def add_parsers(sub) -> None:
    r = sub.add_parser("rank", help="rank or synthesize grasps for every object of a manifest, into Parquet",
                       description=("MANIFEST: a JSONL file (one object a line: id, mesh, units, and "
                                    "synthesize options or grasps to rank) or a directory of meshes. "
                                    "Writes DIR/objects/*.parquet, DIR/grasps.parquet and DIR/summary.json; "
                                    "rerunning skips complete objects. Exit 0 when every object is complete, "
                                    "1 when any failed, 2 on bad usage, 3 when a synthesis found no grasp "
                                    "(see --allow-empty), 130/143 when stopped by Ctrl-C/SIGTERM (what "
                                    "finished is written; rerun to resume)."))
    r.add_argument("manifest", help="JSONL manifest, or a directory of mesh files")
    r.add_argument("--out", required=True, metavar="DIR", help="output directory")
    r.add_argument("--scheduler", default=None, metavar="ADDR", help=(
        "tcp://HOST:8786 for an existing Dask cluster, local:N for a Dask LocalCluster of N workers; "
        "default: a local process pool"))
    r.add_argument("--workers", type=int, default=None, help="local pool processes (default: all CPUs)")
    r.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK, help=(
        f"grasps per task when ranking (default {DEFAULT_CHUNK}, the service's per-request limit)"))
    r.add_argument("--progress", choices=["auto", "rich", "json", "none"], default="auto",
                   help="progress display: rich bar on stderr (auto), JSON lines on stdout, or none")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    r.add_argument("--simulate", metavar="JSON", default=None, help=(
        "simulate every jaw grasp on MuJoCo (adds the sim_* columns): the settings of POST "
        "/v1/grasps/simulate less mesh_id and grasps, as JSON text or @FILE, e.g. '{\"density\": 500}' "
        "(exactly one of mass or density); a manifest line's own simulate takes precedence. "
        "Decompositions are cached in DIR/sim-cache"))
    _request_options(r)
    s = sub.add_parser("synthesize", help="synthesize ranked grasps on one mesh, as JSON",
                       description=("Prints (or writes with --out) the answer of POST /v1/grasps/synthesize. "
                                    "Exit 0, 2 on bad input, 3 when no grasp was found (with a warning "
                                    "and its reason on stderr; see --allow-empty)."))
    s.add_argument("mesh", help="mesh file (stl, obj, ply, off, glb)")
    s.add_argument("--scale", type=float, default=1.0, help="further scale factor")
    s.add_argument("--format", default=None, help="mesh format (default: from the extension)")
    s.add_argument("--out", default=None, metavar="FILE", help="write the JSON here instead of stdout")
    s.add_argument("--indent", type=int, default=2, help="JSON indentation (0 for one line)")
    _request_options(s)


def _request_body(args) -> dict:
    body: dict = {}
    if args.request:
        body = _json_option(args.request, "--request")
    if args.gripper is not None or "gripper" not in body:
        body["gripper"] = {"type": args.gripper or "parallel_jaw"}
    if args.preset is not None:
        if not isinstance(body["gripper"], dict):
            raise ValueError("`gripper` must be an object to take --preset")
        body["gripper"]["preset"] = args.preset
    if args.pose_frame is not None:
        body["pose_frame"] = args.pose_frame
    if args.contacts is not None:
        if not isinstance(body["gripper"], dict):
            raise ValueError("`gripper` must be an object to take --contacts")
        body["gripper"]["count"] = args.contacts
    for name in ("count", "friction", "metric", "cone_edges", "seed"):
        if getattr(args, name) is not None:
            body[name] = getattr(args, name)
    if args.robust_samples is not None:
        robust = body.get("robust") or {}
        if not isinstance(robust, dict):
            raise ValueError("`robust` must be an object to take --robust-samples")
        body["robust"] = {**robust, "samples": args.robust_samples}
    return body


def _json_option(text: str, name: str) -> dict:
    """An option's JSON object, from the text or from @FILE."""
    if text.startswith("@"):
        with open(text[1:], encoding="utf-8") as f:
            text = f.read()
    body = json.loads(text)
    if not isinstance(body, dict):
        raise ValueError(f"{name} must be a JSON object")
    return body


def _rank(args) -> int:
    from .interrupt import stop_on_signals
    from .pipeline import RunError, run
    from .progress import make_progress

    if args.chunk_size < 1:
        print("graspq: --chunk-size must be at least 1", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print("graspq: --workers must be at least 1", file=sys.stderr)
        return 2
    try:
        body = _request_body(args)
    except (OSError, ValueError) as exc:
        print(f"graspq: --request: {exc}", file=sys.stderr)
        return 2
    try:
        simulate = _json_option(args.simulate, "--simulate") if args.simulate is not None else None
    except (OSError, ValueError) as exc:
        print(f"graspq: --simulate: {exc}", file=sys.stderr)
        return 2
    with stop_on_signals() as stop:
        try:
            summary = run(args.manifest, args.out, scheduler=args.scheduler, workers=args.workers,
                          chunk_size=args.chunk_size, progress=make_progress(args.progress, args.quiet),
                          directory_request=body, units=args.units, simulate=simulate, stop=stop,
                          allow_empty=args.allow_empty)
        except RunError as exc:
            print(f"graspq: {exc}", file=sys.stderr)
            return stop.exit_status or 2
    o = summary["objects"]
    if summary["interrupted"]:  # always said, even with --quiet: the command did not finish
        print(f"graspq rank: interrupted ({summary['interrupted']['signal']}): {o['complete']}/{o['valid']} "
              f"objects complete, written to {args.out} (summary.json); rerun the same command to "
              "resume", file=sys.stderr)
        return summary["exit_status"]
    if not args.quiet and args.progress != "json":
        print(f"graspq rank: {o['complete']}/{o['valid']} objects complete ({o['skipped_already_complete']} "
              f"skipped, {o['done_this_run']} done now, {o['failed']} failed); "
              f"{summary['grasps']['rows_in_output']} grasps in {args.out}", file=sys.stderr)
        for f in summary["failures"][:20]:
            print(f"  line {f['line']} ({f.get('id') or 'no id'}): {f['field']}: {f['message']}", file=sys.stderr)
    if not args.quiet:  # also with --progress json, whose stdout is for the machine
        for w in summary["warnings"][:20]:
            print(f"graspq rank: warning: line {w['line']} ({w['id']}): {w['message']}", file=sys.stderr)
        if len(summary["warnings"]) > 20:
            print(f"graspq rank: warning: {len(summary['warnings']) - 20} more in summary.json", file=sys.stderr)
    return summary["exit_status"]


def _synthesize(args) -> int:
    from pathlib import Path

    from .jobs import run_synthesis
    from .manifest import LineFailure, parse_line

    try:
        body = _request_body(args)
    except (OSError, ValueError) as exc:
        print(f"graspq: --request: {exc}", file=sys.stderr)
        return 2
    line = {"mesh": str(Path(args.mesh).resolve()), "units": args.units, "scale": args.scale,
            "synthesize": body}
    if args.format:
        line["format"] = args.format
    spec = parse_line(line, 1, Path.cwd())
    if isinstance(spec, LineFailure):
        print(f"graspq: {spec.field}: {spec.message}", file=sys.stderr)
        return 2
    ok, result, warning = run_synthesis(spec)
    if not ok:
        print(f"graspq: {result['field']}: {result['message']}", file=sys.stderr)
        return 2
    text = json.dumps(result, indent=args.indent or None, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
    else:
        print(text)
    if warning is not None:
        print(f"graspq synthesize: warning: {args.mesh}: {warning['message']}", file=sys.stderr)
        return 0 if args.allow_empty else 3
    return 0


def dispatch(args) -> int:
    return _rank(args) if args.command == "rank" else _synthesize(args)
