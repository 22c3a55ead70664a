"""The examples/ folder runs: the worked example's output is the one docs/dynamics.md shows,
and the CLI's example request is a valid /v1/quality body (tests/test_cli.py runs it)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_drill_carry_prints_what_docs_dynamics_shows():
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "drill_carry.py")], capture_output=True,
                       text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout)
    doc = (ROOT / "docs" / "dynamics.md").read_text()
    shown = json.loads(re.search(r"Its output \(`[^`]*examples/drill_carry\.py`.*?```json\n(.*?)```", doc, re.S).group(1))
    assert untimed(got) == untimed(shown)


def untimed(x):
    """The document without its timings (keys ending in _ms), which differ run to run."""
    if isinstance(x, dict):
        return {k: untimed(v) for k, v in x.items() if not k.endswith("_ms")}
    return [untimed(v) for v in x] if isinstance(x, list) else x
