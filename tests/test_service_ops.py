"""Health, readiness, metrics, the offline docs page, the OpenAPI document and the client."""

from __future__ import annotations

import asyncio
import re

import httpx
import pytest
from openapi_spec_validator import validate

from _service_server import CUBE, MESHES, http, server  # noqa: F401
from graspq.client import APIError, AsyncGraspQClient, GraspQClient


def test_health_ready_metrics(http):
    assert http.get("/healthz").json() == {"status": "ok"}
    r = http.get("/readyz")
    assert r.status_code == 200 and r.json()["status"] == "ready"
    http.post("/v1/quality", json={"contacts": CUBE, "metrics": ["epsilon_l1"]})
    text = http.get("/metrics").text
    assert 'graspq_http_requests_total{method="POST",route="/v1/quality",status="200"}' in text
    assert "graspq_http_request_seconds_bucket" in text
    # every answer carries a request id: the client's own, or a fresh one
    assert http.get("/healthz", headers={"x-request-id": "abc-123"}).headers["x-request-id"] == "abc-123"
    ids = {http.get("/healthz").headers["x-request-id"] for _ in range(3)}
    assert len(ids) == 3 and all(len(i) == 16 for i in ids)
    assert http.get("/v1/nothing").headers["x-request-id"]


def test_docs_are_offline(http):
    r = http.get("/docs")
    assert r.status_code == 200
    html = r.text
    assert "swagger-ui-bundle.js" in html
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html), html
    assert not re.search(r"https?://", html), html
    for asset in re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)["']""", html):
        assert http.get(asset).status_code == 200, asset
    js = http.get("/static/swagger-ui/swagger-ui-bundle.js")
    assert js.status_code == 200 and len(js.content) > 100_000


def test_openapi_document_validates(http):
    spec = http.get("/openapi.json").json()
    assert spec["openapi"].startswith("3.1")
    validate(spec)
    paths = spec["paths"]
    for p in ("/v1/meshes", "/v1/meshes/{mesh_id}", "/v1/grasp-map", "/v1/quality", "/v1/forces",
              "/v1/grasps/synthesize", "/v1/grasps/rank", "/healthz", "/readyz", "/metrics"):
        assert p in paths, p
    contact = spec["components"]["schemas"]["Contact"]["properties"]
    for name, prop in contact.items():
        assert prop.get("description"), name
    assert "INTO" in contact["normal"]["description"] and contact["position"]["examples"]
    assert "[force; torque]" in spec["info"]["description"]


def test_sync_and_async_client(server):
    with GraspQClient(server.url) as c:
        assert c.health()["status"] == "ok"
        mesh = c.upload_mesh(MESHES / "trimesh_unit_cube.STL", units="cm")
        assert mesh["faces"] == 12 and c.get_mesh(mesh["mesh_id"])["mesh_id"] == mesh["mesh_id"]
        q = c.quality(CUBE, metrics=["force_closure", "epsilon_l1"])
        assert q["force_closure"]["closed"] is True
        f = c.forces(CUBE, external_wrenches=[[0, 0, -1, 0, 0, 0]])
        assert f["results"][0]["status"] == "optimal"
        assert c.grasp_map(CUBE)["rank"] == 6
        carried = c.forces(CUBE, motion={"linear_acceleration": [0, 0, 1.0]}, body={"mass": 1.0, "inertia": [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]]})
        w = carried["results"][0]["external_wrench"]
        assert carried["results"][0]["status"] == "optimal" and w[2] == pytest.approx(-1.0 * (9.81 + 1.0))
        png = c.plot(CUBE, width=320, height=160)
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        assert mesh["mesh_id"] in {m["mesh_id"] for m in c.list_meshes(limit=500)["items"]}
        try:
            c.quality([dict(CUBE[0], normal=[0, 0, 0])])
        except APIError as exc:
            assert exc.status == 422 and exc.problem["errors"][0]["field"] == "contacts[0].normal"
        else:
            raise AssertionError("expected an APIError")
        c.delete_mesh(mesh["mesh_id"])

    async def run():
        async with AsyncGraspQClient(server.url) as c:
            results = await asyncio.gather(*(c.quality(CUBE, metrics=["epsilon_l1"]) for _ in range(4)))
            assert len({r["epsilon_l1"] for r in results}) == 1
            assert (await c.ready())["status"] == "ready"
    asyncio.run(run())


def test_metrics_add_up_over_workers(tmp_path):
    """With --workers 2, /metrics (answered by either worker) counts every worker's requests."""
    from _service_server import Server

    prom = tmp_path / "prometheus"
    prom.mkdir()
    s = Server(tmp_path / "data", {"GRASPQ_WORKERS": "2", "PROMETHEUS_MULTIPROC_DIR": str(prom)})
    try:
        n = 40
        for _ in range(n):  # a new connection each time, so both workers take some
            assert httpx.post(s.url + "/v1/quality", json={"contacts": CUBE, "metrics": ["sigma_min"]},
                              timeout=30).status_code == 200
        pids = {p.stem.rsplit("_", 1)[1] for p in prom.glob("counter_*.db")}
        assert len(pids) == 2, pids  # both workers wrote samples
        for _ in range(3):  # whichever worker answers, the sum is the same
            text = httpx.get(s.url + "/metrics", timeout=30).text
            m = re.search(r'^graspq_http_requests_total\{method="POST",route="/v1/quality",status="200"\} (\S+)$',
                          text, re.M)
            assert m and float(m.group(1)) == n, text[:2000]
    finally:
        s.stop()
