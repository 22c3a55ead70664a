"""The ``graspq`` command line.

``graspq analyze [FILE]`` reads one grasp as JSON (a file, or standard input),
validates it with the HTTP schemas and prints its closure tests, quality measures and,
when external wrenches are given, the optimal contact forces
(:func:`graspq.api.domain_report.analysis_report`). ``graspq serve`` runs the HTTP
service; ``graspq rank`` ranks grasps for a whole manifest of objects (see
:mod:`graspq.batch`) and
``graspq synthesize`` synthesizes grasps on one mesh.
"""

from __future__ import annotations

import argparse
import json
import sys

from graspq import __version__

#: what ``graspq --help`` says (plain text: the module docstring is reStructuredText)
DESCRIPTION = ("GraspQ on the command line: analyse one grasp, serve the REST API, rank or synthesize "
               "grasps for a manifest of objects, synthesize grasps on one mesh.")


def _report(path: str, indent: int) -> int:
    """``graspq analyze``: the grasp JSON at ``path`` (``-``: stdin), validated as the
    HTTP schemas validate, and its report on stdout. Exit 2 on unreadable or bad input."""
    from pydantic import ValidationError

    from graspq.api.domain_report import analysis_report
    from graspq.api.fields import schema_errors
    from graspq.api.schemas_report import ReportRequest
    from graspq.errors import GraspQError

    try:
        text = sys.stdin.read() if path == "-" else open(path, encoding="utf-8").read()
    except OSError as exc:
        print(f"graspq: cannot read {path}: {exc.strerror}", file=sys.stderr)
        return 2
    try:
        request = json.loads(text)
    except json.JSONDecodeError as exc:
        print(f"graspq: {path} is not valid JSON: {exc}", file=sys.stderr)
        return 2
    try:
        report = analysis_report(ReportRequest.model_validate(request))
    except ValidationError as exc:
        for e in schema_errors(exc.errors()):
            print(f"graspq: invalid grasp: {e.field}: {e.message}", file=sys.stderr)
        return 2
    except GraspQError as exc:
        print(f"graspq: invalid grasp: {exc.field}: {exc.message}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=indent or None, allow_nan=False))
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command; Ctrl-C is one line and exit 130, not a traceback (``graspq rank``
    handles it itself, writing what finished; ``serve`` is stopped by its server)."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("graspq: interrupted", file=sys.stderr)
        return 130


def _main(argv: list[str] | None) -> int:
    from graspq.batch.trimesh_log import drop_sampling_shortfall

    drop_sampling_shortfall()  # trimesh's "only got N/M samples!" is noise on a command's stderr
    parser = argparse.ArgumentParser(prog="graspq", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"graspq {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("analyze", help="closure, quality and forces of one grasp given as JSON",
                       description="Grasp JSON as the body of POST /v1/quality (see examples/cube_grasp.json), "
                                   "optionally with external_wrenches, objective and max_normal_force as for "
                                   "POST /v1/forces. Prints a JSON report: every quality measure and, with "
                                   "external wrenches, under forces what POST /v1/forces answers.")
    p.add_argument("file", nargs="?", default="-", help="grasp JSON file, or - for stdin")
    p.add_argument("--indent", type=int, default=2, help="JSON indentation (0 for one line)")
    s = sub.add_parser("serve", help="run the HTTP service (REST API v1, docs at /docs)",
                       description="Settings also come from GRASPQ_* environment variables; flags win.")
    s.add_argument("--host", default=None, help="address to bind (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=None, help="port (default 8000)")
    s.add_argument("--workers", type=int, default=None, help="worker processes (default 1)")
    s.add_argument("--data-dir", default=None, help="mesh store directory (default ./graspq-data)")
    from graspq.batch import commands as batch_commands

    batch_commands.add_parsers(sub)
    args = parser.parse_args(argv)

    if args.command in ("rank", "synthesize"):
        return batch_commands.dispatch(args)

    if args.command == "serve":
        import os

        from graspq.service.server import serve

        host = args.host or os.environ.get("GRASPQ_HOST", "127.0.0.1")
        if host not in ("127.0.0.1", "localhost", "::1") and not os.environ.get("GRASPQ_API_KEYS"):
            print(f"graspq: warning: serving on {host} without API keys: anyone who can reach it "
                  "can use it (set GRASPQ_API_KEYS, see README, Operations)", file=sys.stderr)

        return serve(args.host, args.port, args.workers, args.data_dir)

    if args.command == "analyze":
        return _report(args.file, args.indent)
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
