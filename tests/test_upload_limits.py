"""Mesh uploads: the budget is checked before parsing, parsing never stalls analysis
requests, concurrent uploads of one mesh create it once, upload options are read
case-insensitively, and every refused body is logged and counted."""

from __future__ import annotations

import gzip
import json
import logging
import struct
import threading
import time

import httpx
import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient

from graspq.errors import MeshError
from graspq.meshes import loading
from graspq.meshes.loading import load_mesh
from graspq.service.app import create_app
from graspq.service.settings import Settings

from _service_server import CUBE, MESHES, Server, assert_problem

QUALITY = {"contacts": CUBE, "metrics": ["force_closure", "epsilon_l1"]}


def vertex_lines(n: int, seed: int = 0) -> bytes:
    """An OBJ of ``n`` vertex lines and no face."""
    v = np.random.default_rng(seed).random((n, 3))
    return "".join(f"v {a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in v).encode()


def stl_declaring(faces: int) -> bytes:
    return b"\0" * 80 + struct.pack("<I", faces) + b"\0" * 50


def _error(data, **kw) -> MeshError:
    with pytest.raises(MeshError) as info:
        load_mesh(data, **kw)
    return info.value


# ------------------------------------------------------------------ the loader's budget


def test_budget_lives_in_limits():
    from graspq.limits import MESH_LIMITS

    assert (MESH_LIMITS.faces, MESH_LIMITS.vertices) == (loading.DEFAULT_MAX_FACES, 3 * MESH_LIMITS.faces)
    assert Settings().max_vertices == MESH_LIMITS.vertices
    assert Settings().max_mesh_bytes == MESH_LIMITS.bytes


def test_vertex_lines_over_the_budget_are_refused_before_parsing(monkeypatch):
    monkeypatch.setattr(loading, "_parse", lambda *a: pytest.fail("parsed"))
    err = _error(vertex_lines(2001), format="obj", max_vertices=2000)
    assert (err.reason, err.status, err.details) == ("too_many_vertices", 413,
                                                     {"vertices": 2001, "max_vertices": 2000})
    # within the vertex budget, no face at all: empty at once, without parsing
    err = _error(vertex_lines(2000), format="obj", max_vertices=2000)
    assert (err.reason, err.status) == ("empty", 422)


def test_every_format_declares_its_vertices():
    ply = (b"ply\nformat ascii 1.0\nelement vertex 9999999\nproperty float x\nproperty float y\n"
           b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
    off = b"OFF\n9999999 1 0\n0 0 0\n"
    doc = {"asset": {"version": "2.0"},
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "accessors": [{"count": 9999999, "type": "VEC3", "componentType": 5126},
                         {"count": 3, "type": "SCALAR", "componentType": 5125}]}
    for data, fmt in ((ply, "ply"), (off, "off"), (json.dumps(doc).encode(), "gltf")):
        assert _error(data, format=fmt).reason == "too_many_vertices", fmt


def test_binary_stl_declaring_2_to_the_31_faces_is_too_many():
    err = _error(stl_declaring(2**31), format="stl")
    assert (err.reason, err.status, err.details["faces"]) == ("too_many_faces", 413, 2**31)
    # a consistent binary header declaring none is empty before parsing
    assert _error(b"\0" * 84, format="stl").reason == "empty"


def test_byte_budget(tmp_path):
    from graspq.meshes.loading import check_budget

    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    err = _error(data, format="stl", max_bytes=len(data) - 1)
    assert (err.reason, err.status) == ("too_large", 413)
    path = tmp_path / "cube.stl"
    path.write_bytes(data)
    assert _error(path, max_bytes=100).reason == "too_large"  # from the file's size, unread
    assert load_mesh(path, max_bytes=len(data)).num_faces == 12
    check_budget(data, "stl")  # a real mesh passes


# ------------------------------------------------------------- a real server on loopback


def _inverted_sphere(seed: int) -> bytes:
    """About 2 s of loading: 81,920 faces, half of them flipped (the winding repair walks them)."""
    m = trimesh.creation.icosphere(subdivisions=6)
    faces = m.faces.copy()
    flip = np.random.default_rng(seed).random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, ::-1]
    return trimesh.Trimesh(m.vertices, faces, process=False).export(file_type="stl")


def _post_mesh(url: str, data: bytes, fmt: str, **params) -> httpx.Response:
    with httpx.Client(base_url=url, timeout=120) as c:
        return c.post("/v1/meshes", params={"format": fmt, **params}, content=data)


def _quality_latency(client: httpx.Client) -> float:
    t0 = time.perf_counter()
    r = client.post("/v1/quality", json=QUALITY)
    assert r.status_code == 200, r.text
    return time.perf_counter() - t0


@pytest.fixture(scope="module")
def budget_server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("uploads") / "data",
               {"GRASPQ_MAX_FACES": "100000", "GRASPQ_MAX_VERTICES": "300000",
                "GRASPQ_THREADS": "2", "GRASPQ_MAX_BODY_BYTES": str(16 * 1024 * 1024)})
    yield s
    s.stop()


def test_uploads_do_not_stall_analysis(budget_server):
    s = budget_server
    files = [_inverted_sphere(seed) for seed in (1, 2)]
    for _ in range(3):  # warm up
        _quality_latency(s.client)
    baseline = float(np.median([_quality_latency(s.client) for _ in range(5)]))
    bound = max(1.0, 10 * baseline)
    results: list[httpx.Response] = []
    threads = [threading.Thread(target=lambda d=d: results.append(_post_mesh(s.url, d, "stl")))
               for d in files]
    for t in threads:
        t.start()
    latencies = []
    while any(t.is_alive() for t in threads):
        latencies.append(_quality_latency(s.client))
    for t in threads:
        t.join()
    assert sorted(r.status_code for r in results) == [201, 201], [r.text for r in results]
    assert latencies, "the uploads ended before any analysis request"
    assert max(latencies) < bound, (max(latencies), baseline, latencies)


def test_vertex_only_obj_is_refused_at_once(budget_server):
    s = budget_server
    t0 = time.perf_counter()
    r = _post_mesh(s.url, vertex_lines(300_001), "obj")
    assert_problem(r, 413, "data")
    assert r.json()["type"].endswith("mesh-too-many-vertices")
    r = _post_mesh(s.url, vertex_lines(100_000), "obj")
    assert_problem(r, 422, "data")
    assert r.json()["type"].endswith("mesh-empty")
    assert time.perf_counter() - t0 < 10


def test_binary_stl_declaring_2_to_the_31_faces_over_http(budget_server):
    r = _post_mesh(budget_server.url, stl_declaring(2**31), "stl")
    assert_problem(r, 413, "data")
    assert r.json()["type"].endswith("mesh-too-many-faces")


def test_eight_parallel_uploads_create_once(budget_server):
    data = (MESHES / "ycb_tennis_ball.obj").read_bytes()
    barrier = threading.Barrier(8)
    results: list[httpx.Response] = []
    lock = threading.Lock()

    def go():
        with httpx.Client(base_url=budget_server.url, timeout=120) as c:
            barrier.wait()
            r = c.post("/v1/meshes", params={"format": "obj", "units": "m", "scale": 1.0017}, content=data)
        with lock:
            results.append(r)

    threads = [threading.Thread(target=go) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    codes = sorted(r.status_code for r in results)
    assert codes == [200] * 7 + [201], [r.text for r in results]
    assert len({r.json()["mesh_id"] for r in results}) == 1


def test_upload_options_case_insensitive_and_unsupported_format(budget_server):
    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    r = _post_mesh(budget_server.url, data, "STL", units="CM")
    assert r.status_code in (200, 201), r.text
    assert (r.json()["format"], r.json()["units"]) == ("stl", "cm")
    again = _post_mesh(budget_server.url, data, "stl", units="cm")
    assert again.status_code == 200 and again.json()["mesh_id"] == r.json()["mesh_id"]
    for fmt in ("3mf", "dae", "STEP"):
        assert_problem(_post_mesh(budget_server.url, data, fmt), 415, "format")
    assert_problem(_post_mesh(budget_server.url, data, "stl", units="furlong"), 422, "units")


# ------------------------------------------------------------ refused bodies leave a trace


class _Records(logging.Handler):
    def __init__(self):
        super().__init__()
        self.records: list[dict] = []

    def emit(self, record):
        self.records.append(getattr(record, "fields", {}))


def test_refused_bodies_are_logged_and_counted(tmp_path):
    limit = 64 * 1024
    app = create_app(Settings(data_dir=tmp_path / "d", max_body_bytes=limit))
    handler = _Records()
    access = logging.getLogger("graspq.access")
    access.addHandler(handler)
    try:
        with TestClient(app) as c:
            big = json.dumps({"contacts": CUBE, "pad": "x" * (2 * limit)}).encode()
            refusals = [
                (c.post("/v1/quality", content=big, headers={"content-type": "application/json"}), 413),
                (c.post("/v1/quality", content=gzip.compress(b" " * (20 * limit)),
                        headers={"content-type": "application/json", "content-encoding": "gzip"}), 413),
                (c.post("/v1/quality", content=b"{}", headers={"content-type": "application/json",
                                                                "content-encoding": "br"}), 415),
                (c.post("/v1/quality", content=b"\x1f\x8b not gzip",
                        headers={"content-type": "application/json", "content-encoding": "gzip"}), 400),
            ]
            for r, status in refusals:
                assert_problem(r, status)
                assert r.headers.get("x-request-id")
            metrics = c.get("/metrics").text
    finally:
        access.removeHandler(handler)
    logged = [(x["status"], x.get("reason")) for x in handler.records if x.get("path") == "/v1/quality"]
    assert logged == [(413, "body_too_large"), (413, "inflated_body_too_large"),
                      (415, "unsupported_content_encoding"), (400, "corrupt_content_encoding")]
    for status, count in ((413, 2.0), (415, 1.0), (400, 1.0)):
        line = f'graspq_http_requests_total{{method="POST",route="rejected",status="{status}"}} {count}'
        assert line in metrics, (line, metrics)
