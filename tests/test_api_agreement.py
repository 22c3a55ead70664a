"""Library, HTTP, command line and client agree: rank takes `metrics` as the batch
manifest does, one default synthesis metric per gripper kind (and the docs say it),
`graspq analyze` answers forces in /v1/forces's shape, the geometry endpoint names its
keys, the command line's help is plain text, the torque-limit report's `binding` has a
relative tolerance, and the client reaches /geometry and the gripper boxes."""

from __future__ import annotations

import asyncio
import inspect
import json
import re
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from graspq.api import schemas as S
from graspq.batch.manifest import parse_line
from graspq.cli import main
from graspq.client import AsyncGraspQClient, GraspQClient
from graspq.meshes.metrics import DEFAULT_METRIC, DEFAULT_POINT_METRIC, names
from graspq.meshes.synthesis import synthesize_parallel_jaw, synthesize_point_contacts
from graspq.service.app import create_app
from graspq.service.settings import Settings
from graspq.solvers.forces import binding_joints

from _service_server import CUBE, MESHES, assert_problem, server, upload  # noqa: F401

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "cube_grasp.json"
BOTTLE = "ycb_mustard_bottle.obj"


@pytest.fixture(scope="module")
def http(tmp_path_factory):
    with TestClient(create_app(Settings(data_dir=str(tmp_path_factory.mktemp("agree") / "data")))) as c:
        yield c


@pytest.fixture(scope="module")
def bottle(http) -> str:
    r = upload(http, BOTTLE)
    assert r.status_code in (200, 201), r.text
    return r.json()["mesh_id"]


def contact_sets(n: int = 4) -> list[dict]:
    """Antipodal-ish contact pairs on the bottle's sides (scaled cubes around its middle)."""
    out = []
    for i in range(n):
        s = 0.02 + 0.004 * i
        out.append({"contacts": [{"position": [s, 0, 0.08], "normal": [-1, 0, 0]},
                                 {"position": [-s, 0, 0.08], "normal": [1, 0, 0]},
                                 {"position": [0, s, 0.09], "normal": [0, -1, 0]}]})
    return out


# ---------------------------------------------------------------------- rank's metrics

def test_rank_reports_further_metrics_from_one_evaluation(http, bottle):
    grasps = contact_sets()
    body = {"mesh_id": bottle, "grasps": grasps, "metric": "epsilon_l1", "metrics": ["delta_l1", "signed_epsilon_l1"]}
    r = http.post("/v1/grasps/rank", json=body)
    assert r.status_code == 200, r.text
    results = r.json()["results"]
    assert all(set(x["metrics"]) == {"delta_l1", "signed_epsilon_l1"} for x in results)
    for name in ("delta_l1", "signed_epsilon_l1"):  # the same values as ranking by that metric
        alone = http.post("/v1/grasps/rank", json={"mesh_id": bottle, "grasps": grasps, "metric": name}).json()
        by_index = {x["index"]: x["value"] for x in alone["results"]}
        for x in results:
            assert x["metrics"][name] == pytest.approx(by_index[x["index"]], rel=1e-9, abs=1e-12)
    # NDJSON carries them too
    lines = http.post("/v1/grasps/rank", json=body, headers={"accept": "application/x-ndjson"}).text.splitlines()
    assert [json.loads(x)["metrics"] for x in lines] == [x["metrics"] for x in results]


@pytest.mark.parametrize("metrics,field", [
    (["beauty"], "metrics[0]"),
    (["epsilon_l1", "force_closure"], "metrics[1]"),  # a quality measure, not a rank metric
    (["robust_epsilon"], "robust"),                   # robust metrics need `robust`
])
def test_rank_validates_metrics_as_the_manifest_does(http, bottle, metrics, field):
    grasps = contact_sets(1)
    assert_problem(http.post("/v1/grasps/rank", json={"mesh_id": bottle, "grasps": grasps, "metrics": metrics}),
                   422, field)
    failure = parse_line({"mesh": "x.obj", "grasps": grasps, "metrics": metrics}, 1, Path("/data"))
    assert failure.field == field


def test_rank_and_the_manifest_take_the_same_metric_names():
    manifest = parse_line({"mesh": "x.obj", "grasps": contact_sets(1), "metrics": list(names("rank"))},
                          1, Path("/data"), simulate=None)
    assert manifest.field == "robust"  # every name is known; the robust ones need `robust`
    req = S.RankRequest.model_validate({"mesh_id": "0" * 64, "grasps": contact_sets(1), "metrics": list(names("rank")),
                                        "robust": {"samples": 2}})
    assert tuple(req.metrics) == names("rank")


# ----------------------------------------------------------------- default metrics

def test_one_default_synthesis_metric_per_gripper_kind():
    assert DEFAULT_METRIC == "max_disturbance"
    assert inspect.signature(synthesize_parallel_jaw).parameters["metric"].default == DEFAULT_METRIC
    assert inspect.signature(synthesize_point_contacts).parameters["metric"].default == DEFAULT_POINT_METRIC
    jaw = S.SynthesizeRequest(mesh_id="0" * 64, gripper={"type": "parallel_jaw"})
    points = S.SynthesizeRequest(mesh_id="0" * 64, gripper={"type": "point_contacts"})
    assert (jaw.ranking_metric, points.ranking_metric) == (DEFAULT_METRIC, DEFAULT_POINT_METRIC)
    assert S.RankRequest.model_fields["metric"].default == DEFAULT_METRIC
    about = S.SynthesizeRequest.model_fields["metric"].description
    assert DEFAULT_METRIC in about and DEFAULT_POINT_METRIC in about


def test_the_docs_call_no_other_metric_the_default():
    texts = {p.name: p.read_text() for p in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]}
    for name, text in texts.items():
        for m in re.finditer(r"default[^.\n]{0,25}(robust[ -](ε|epsilon)|robust_epsilon)", text, re.I):
            pytest.fail(f"{name} calls robust epsilon the default: {m.group(0)!r}")
    assert "`max_disturbance`" in texts["dynamics.md"]
    assert "DEFAULT_POINT_METRIC" in texts["metrics.md"] and "DEFAULT_METRIC" in texts["metrics.md"]


def test_the_client_ranks_by_the_servers_default(server):
    with GraspQClient(server.url) as c:
        mesh = c.upload_mesh(MESHES / BOTTLE)["mesh_id"]
        assert c.rank(mesh, contact_sets(2))["metric"] == DEFAULT_METRIC
        assert c.rank(mesh, contact_sets(2), metric="epsilon_l1")["metric"] == "epsilon_l1"
        assert len(list(c.rank_stream(mesh, contact_sets(2)))) == 2


# ------------------------------------------------------------------ analyze = forces

def _shape(x):
    """The keys and lengths of a JSON value, the numbers left out."""
    if isinstance(x, dict):
        return {k: _shape(v) for k, v in x.items() if k not in ("timings_ms", "solve_ms")}
    if isinstance(x, list):
        return [_shape(v) for v in x]
    return type(x).__name__ if not isinstance(x, (int, float)) or isinstance(x, bool) else "number"


def _numbers(x):
    if isinstance(x, dict):
        return [n for k, v in sorted(x.items()) if k not in ("timings_ms", "solve_ms") for n in _numbers(v)]
    if isinstance(x, list):
        return [n for v in x for n in _numbers(v)]
    return [float(x)] if isinstance(x, (int, float)) and not isinstance(x, bool) else []


def test_analyze_answers_forces_as_the_forces_endpoint(http, capsys):
    assert main(["analyze", str(EXAMPLE), "--indent", "0"]) == 0
    report = json.loads(capsys.readouterr().out)
    grasp = json.loads(EXAMPLE.read_text())
    answer = http.post("/v1/forces", json=grasp)
    assert answer.status_code == 200, answer.text
    assert _shape(report["forces"]) == _shape(answer.json())
    np.testing.assert_allclose(_numbers(report["forces"]), _numbers(answer.json()), rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------- descriptions and help

def test_the_geometry_endpoint_names_its_keys(http):
    op = http.app.openapi()["paths"]["/v1/meshes/{mesh_id}/geometry"]["get"]
    assert "`vertices`" in op["summary"] and "`faces`" in op["summary"]
    assert "triangles" not in op["summary"].split("(")[0]  # the keys come first, not another word for them


RST = re.compile(r"``|:(func|mod|class|meth|data|attr):`")


def test_the_command_lines_help_is_plain_text(capsys):
    for argv in ([], ["analyze"], ["serve"], ["rank"], ["synthesize"]):
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        text = capsys.readouterr().out
        assert not RST.search(text), (argv, text)
        assert "future" not in text


def test_the_readme_describes_analyze_as_it_is():
    text = (REPO / "README.md").read_text()
    assert "future REST API" not in text
    line = next(x for x in text.splitlines() if "`graspq analyze FILE.json`" in x)
    assert "POST /v1/forces" in line


# ---------------------------------------------------------------- torque limits

def test_binding_joints_have_a_relative_tolerance():
    assert binding_joints([2.33333698, 2.33334, 2.33334], 2.33334).all()
    assert binding_joints([2.33333698e-6, 2.33334e-6, 1e-6], 2.33334e-6).tolist() == [True, True, False]
    assert binding_joints([0.0, 2.33, 1.0], 2.33).tolist() == [False, True, False]


def test_the_service_reports_binding_joints_with_that_tolerance(http):
    """Three identical levers under a symmetric load: every joint binds (their utilisations
    agree only to the solver's accuracy)."""
    a = 2 * np.pi * np.arange(3) / 3
    u = np.c_[np.cos(a), np.sin(a), np.zeros(3)]
    p = 0.05 * u + [0, 0, -0.02]
    t = np.c_[-np.sin(a), np.cos(a), np.zeros(3)]
    fingers = [{"joints": [{"type": "revolute", "axis": t[i].tolist(), "point": (p[i] + 0.04 * u[i]).tolist()}],
                "joint_angles": [0.0]} for i in range(3)]
    body = {"contacts": [{"position": p[i].tolist(), "normal": [0, 0, 1], "model": "frictionless"} for i in range(3)],
            "torque_scale": 0.05, "external_wrenches": [[0, 0, -0.981, 0, 0, 0]],
            "hand": {"fingers": fingers}, "joint_torque_limits": [0.04 * 0.981 / 3 * 3 / 7] * 3}
    r = http.post("/v1/forces", json=body)
    assert r.status_code == 200, r.text
    limit = r.json()["results"][0]["torque_limit"]
    assert limit["required_scaling"] == pytest.approx(7 / 3, rel=1e-6)
    assert limit["binding"] == [True, True, True]


# ------------------------------------------------------------------------ client

def test_the_client_reaches_the_geometry_and_the_gripper_boxes(server):
    with GraspQClient(server.url) as c:
        mesh = c.upload_mesh(MESHES / BOTTLE)["mesh_id"]
        geo = c.mesh_geometry(mesh)
        assert geo == httpx.get(f"{server.url}/v1/meshes/{mesh}/geometry").json()
        assert len(geo["vertices"]) == c.get_mesh(mesh)["vertices"] and len(geo["faces"][0]) == 3
        boxes = c.gripper_boxes(0.05)
        assert boxes["preset"] == "franka_panda" and boxes["opening"] == 0.05 and len(boxes["pads"]) == 2
        robotiq = c.gripper_boxes(0.06, {"type": "parallel_jaw", "preset": "robotiq_2f85"})
        assert robotiq["preset"] == "robotiq_2f85"
        with pytest.raises(Exception) as exc:
            c.gripper_boxes(1.5)
        assert exc.value.status == 422 and exc.value.problem["errors"][0]["field"] == "opening"

    async def run():
        async with AsyncGraspQClient(server.url) as a:
            return await a.mesh_geometry(mesh), await a.gripper_boxes(0.05)

    geo_async, boxes_async = asyncio.run(run())
    assert geo_async == geo and boxes_async == boxes
