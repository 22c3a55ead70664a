"""README's curl examples, run as they stand (bash, curl, jq) against a real server."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess

import pytest
from PIL import Image

from _service_server import MESHES, REPO, http, server  # noqa: F401


def _examples() -> str:
    text = (REPO / "README.md").read_text()
    block = re.search(r"<!-- curl-examples:start -->\n```bash\n(.*?)```\n<!-- curl-examples:end -->", text, re.S)
    assert block, "README lost its curl-examples block"
    return block.group(1)


@pytest.mark.skipif(not (shutil.which("curl") and shutil.which("jq")) and not os.environ.get("CI"),
                    reason="curl and jq are installed by .ci/run's first step")
def test_readme_curl_examples_run(server, tmp_path):
    env = {**os.environ, "GRASPQ": server.url, "MESHES": str(MESHES)}
    r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", _examples()], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = r.stdout
    quality = json.loads(next(line for line in out.splitlines() if line.startswith('{"force_closure"')))
    assert quality["force_closure"]["closed"] and quality["epsilon_l1"] > 0
    assert "[0,0,-11.81,0,0,0]" in out  # m (g + a) downwards, no "-0"
    ranked = [json.loads(line) for line in out.splitlines() if line.startswith('{"index"')]
    assert sorted(x["index"] for x in ranked) == list(range(5))  # every pose comes back, sorted by value
    values = [x["value"] for x in ranked]
    assert values == sorted(values, reverse=True)
    simulated = json.loads(next(line for line in out.splitlines() if line.startswith('{"decomposition"')))
    assert simulated["decomposition"]["method"] == "coacd" and len(simulated["results"]) == 2
    assert all(set(r) == {"success", "reason", "slip_distance"} for r in simulated["results"])
    assert '"field":"contacts[0].normal"' in out
    with Image.open(tmp_path / "wrench_space.png") as im:
        assert im.size == (800, 400)
