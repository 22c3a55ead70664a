"""A catalogue of malformed and hostile requests against a real server.

Each row is one request and the documented answer: its 4xx status and the field the
problem+json body must name. Every request must be answered within the server's time
limit, and /healthz must still answer afterwards. tests/test_service_errors.py covers the
basic cases (malformed JSON, NaN in a position, a zero normal, too many contacts, an
unknown mesh, an oversized body, an unsupported format, a truncated PLY); these are
the rest.
"""

from __future__ import annotations

import gzip
import json
import struct
import time
import zlib
from dataclasses import dataclass, field

import pytest

from _service_server import CUBE, MESHES, Server, assert_problem

TIME_LIMIT_S = 30.0
LIMITS = {"GRASPQ_MAX_FACES": "5000", "GRASPQ_TIME_LIMIT_S": str(TIME_LIMIT_S),
          "GRASPQ_MAX_WRENCHES": "100"}
BODY_LIMIT = 4 * 1024 * 1024  # the test server's (tests/_service_server.py)
JSON = {"content-type": "application/json"}
W = [[0, 0, -9.81, 0, 0, 0]]
UNKNOWN = "ab" * 32


@dataclass
class Case:
    name: str
    method: str
    path: str
    status: int
    field: str | None
    kw: dict = field(default_factory=dict)


def q(body, **kw) -> dict:
    """kwargs for a /v1/quality-like request with a raw text body or a JSON object."""
    if isinstance(body, (bytes, str)):
        return {"content": body.encode() if isinstance(body, str) else body, "headers": {**JSON, **kw}}
    return {"json": body}


def c(i: int, **over) -> dict:
    return {**CUBE[i], **over}


def glb(doc: dict, bin_chunk: bytes, total: int | None = None) -> bytes:
    """A GLB container (header, JSON chunk, BIN chunk), optionally lying about its length."""
    js = json.dumps(doc).encode()
    js += b" " * ((4 - len(js) % 4) % 4)
    body = struct.pack("<I", len(js)) + b"JSON" + js + struct.pack("<I", len(bin_chunk)) + b"BIN\0" + bin_chunk
    return b"glTF" + struct.pack("<II", 2, total if total is not None else 12 + len(body)) + body


TRIANGLE_DOC = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
                "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
                "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                               "max": [1, 1, 0], "min": [0, 0, 0]},
                              {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
                "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                                {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
                "buffers": [{"byteLength": 44}]}
TRIANGLE_BIN = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3H", 0, 1, 2) + b"\0\0"
BIG_DECLARED = json.loads(json.dumps(TRIANGLE_DOC))
BIG_DECLARED["buffers"][0]["byteLength"] = 10 ** 9
BIG_DECLARED["bufferViews"][0]["byteLength"] = 10 ** 9 - 100
BIG_DECLARED["accessors"][0]["count"] = 10 ** 7

PLY_LIE = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           b"property float z\nelement face 100000000\nproperty list uchar int vertex_indices\nend_header\n"
           + b"\0" * 36)


def mesh(fmt: str, data: bytes, **params) -> dict:
    return {"params": {"format": fmt, **params}, "content": data,
            "headers": {"content-type": "application/octet-stream"}}


def gz_json(obj_bytes: bytes, encoding: str = "gzip") -> dict:
    data = gzip.compress(obj_bytes) if encoding == "gzip" else zlib.compress(obj_bytes, 9)
    return {"content": data, "headers": {**JSON, "content-encoding": encoding}}


BOMB = b'{"contacts": [' + b" " * (BODY_LIMIT * 12) + b"]}"  # 48 MB of spaces, ~50 kB gzipped
NESTED = b'{"contacts": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"  # 200 kB, nested 100,000 deep
GARBAGE = bytes((i * 7919 + 13) % 256 for i in range(8192))

CASES = [
    # ---- wrong types and missing fields
    Case("contacts-is-a-string", "POST", "/v1/quality", 422, "contacts", q({"contacts": "four"})),
    Case("position-of-strings", "POST", "/v1/quality", 422, "contacts[0].position[0]",
         q({"contacts": [c(0, position=["x", 0, 0])]})),
    Case("normal-is-an-object", "POST", "/v1/quality", 422, "contacts[0].normal",
         q({"contacts": [c(0, normal={"x": -1})]})),
    Case("friction-is-a-list", "POST", "/v1/quality", 422, "friction", q({"contacts": CUBE, "friction": [0.5]})),
    Case("metrics-is-a-string", "POST", "/v1/quality", 422, "metrics", q({"contacts": CUBE, "metrics": "epsilon_l1"})),
    Case("missing-contacts", "POST", "/v1/quality", 422, "contacts", q({"friction": 0.5})),
    Case("missing-normal", "POST", "/v1/grasp-map", 422, "contacts[0].normal",
         q({"contacts": [{"position": [0, 0, 0]}]})),
    Case("missing-external-wrenches", "POST", "/v1/forces", 422, "external_wrenches", q({"contacts": CUBE})),
    Case("body-is-null", "POST", "/v1/quality", 422, "body", q("null")),
    Case("body-is-a-number", "POST", "/v1/forces", 422, "body", q("42")),
    Case("empty-body", "POST", "/v1/quality", 422, "body", q(b"")),
    Case("unknown-field", "POST", "/v1/quality", 422, "contacts[0].pressure",
         q({"contacts": [c(0, pressure=3)]})),
    Case("position-of-length-4", "POST", "/v1/quality", 422, "contacts[0].position",
         q({"contacts": [c(0, position=[0, 0, 0, 0])]})),
    Case("mixed-2d-and-3d-contacts", "POST", "/v1/quality", 422, "contacts[1].position",
         q({"contacts": [CUBE[0], {"position": [0, 0], "normal": [1, 0]}]})),
    Case("wrench-of-wrong-length", "POST", "/v1/forces", 422, "external_wrenches[0]",
         q({"contacts": CUBE, "external_wrenches": [[0, 0, -1]]})),
    Case("integer-overflow-cone-edges", "POST", "/v1/quality", 422, "cone_edges",
         q({"contacts": CUBE, "cone_edges": 10 ** 40})),
    # ---- NaN, infinity and huge arrays
    Case("nan-in-normal", "POST", "/v1/quality", 422, "contacts[2].normal[1]",
         q('{"contacts": [%s, %s, {"position": [0, 0.05, 0], "normal": [0, NaN, 0]}]}'
           % (json.dumps(CUBE[0]), json.dumps(CUBE[1])))),
    Case("overflowing-friction", "POST", "/v1/quality", 422, "friction",
         q('{"contacts": %s, "friction": 1e999}' % json.dumps(CUBE))),
    Case("minus-infinity-in-center", "POST", "/v1/grasp-map", 422, "center[0]",
         q('{"contacts": %s, "center": [-Infinity, 0, 0]}' % json.dumps(CUBE))),
    Case("nan-torque-scale", "POST", "/v1/forces", 422, "torque_scale",
         q('{"contacts": %s, "external_wrenches": [[0,0,-1,0,0,0]], "torque_scale": NaN}' % json.dumps(CUBE))),
    Case("huge-wrench-list", "POST", "/v1/forces", 422, "external_wrenches",
         q({"contacts": CUBE, "external_wrenches": W * 50_000})),
    Case("huge-contact-list", "POST", "/v1/quality", 422, "contacts", q({"contacts": [CUBE[0]] * 20_000})),
    Case("huge-position-array", "POST", "/v1/quality", 422, "contacts[0].position",
         q({"contacts": [c(0, position=[0.0] * 100_000)]})),
    Case("deeply-nested-json", "POST", "/v1/quality", 400, "body", q(NESTED)),
    Case("position-beyond-the-sanity-bound", "POST", "/v1/quality", 422, "contacts[0].position[0]",
         q({"contacts": [c(0, position=[7e227, 0, 0])] + CUBE[1:], "snap": True, "mesh_id": UNKNOWN})),
    # ---- geometry that the math cannot take
    Case("normal-beyond-the-unit-tolerance", "POST", "/v1/quality", 422, "contacts[0].normal",
         q({"contacts": [c(0, normal=[-1.002, 0, 0])]})),  # within 1e-3 of unit it is normalised
    Case("tiny-normal", "POST", "/v1/quality", 422, "contacts[1].normal",
         q({"contacts": [CUBE[0], c(1, normal=[1e-300, 0, 0])]})),
    Case("coincident-contacts", "POST", "/v1/quality", 422, "contacts[3]",
         q({"contacts": [CUBE[0], CUBE[1], CUBE[2], CUBE[0]]})),
    Case("point-pushed-from-both-sides", "POST", "/v1/forces", 422, "contacts[1]",
         q({"contacts": [CUBE[0], c(0, normal=[1, 0, 0])], "external_wrenches": W})),
    Case("tangent-along-normal", "POST", "/v1/quality", 422, "contacts[0].tangent",
         q({"contacts": [c(0, tangent=[-2, 0, 0])] + CUBE[1:]})),
    Case("negative-friction-per-contact", "POST", "/v1/quality", 422, "contacts[0].friction",
         q({"contacts": [c(0, friction=-0.1)] + CUBE[1:]})),
    Case("negative-torsional-friction", "POST", "/v1/quality", 422, "torsional_friction",
         q({"contacts": CUBE, "torsional_friction": -0.01})),
    Case("zero-torque-scale", "POST", "/v1/quality", 422, "torque_scale", q({"contacts": CUBE, "torque_scale": 0})),
    Case("two-cone-edges", "POST", "/v1/quality", 422, "cone_edges", q({"contacts": CUBE, "cone_edges": 2})),
    Case("negative-max-normal-force", "POST", "/v1/forces", 422, "max_normal_force",
         q({"contacts": CUBE, "external_wrenches": W, "max_normal_force": -5})),
    # ---- unknown enum values
    Case("unknown-contact-model", "POST", "/v1/quality", 422, "contact_model",
         q({"contacts": CUBE, "contact_model": "velcro"})),
    Case("unknown-objective", "POST", "/v1/forces", 422, "objective",
         q({"contacts": CUBE, "external_wrenches": W, "objective": "cheapest"})),
    Case("unknown-dimension", "POST", "/v1/grasp-map", 422, "dimension", q({"contacts": CUBE, "dimension": 4})),
    Case("unknown-gripper-type", "POST", "/v1/grasps/synthesize", 422, "gripper",
         q({"mesh_id": UNKNOWN, "gripper": {"type": "suction"}})),
    Case("unknown-rank-metric", "POST", "/v1/grasps/rank", 422, "metric",
         q({"mesh_id": UNKNOWN, "grasps": [{"contacts": CUBE}], "metric": "beauty"})),
    Case("unknown-units", "POST", "/v1/meshes", 422, "units", mesh("stl", b"solid x", units="cubit")),
    Case("max-margin-without-bound", "POST", "/v1/forces", 422, "max_normal_force",
         q({"contacts": CUBE, "external_wrenches": W, "objective": "max_margin"})),
    Case("paging-limit-too-big", "GET", "/v1/meshes", 422, "limit", {"params": {"limit": 10 ** 6}}),
    # ---- meshes: empty, corrupt, garbage with a valid extension, lying sizes, too many faces
    Case("empty-raw-stl", "POST", "/v1/meshes", 422, "data", mesh("stl", b"")),
    Case("binary-stl-with-no-triangles", "POST", "/v1/meshes", 422, "data", mesh("stl", b"\0" * 84)),
    Case("stl-header-claims-a-billion", "POST", "/v1/meshes", 413, "data",
         mesh("stl", b"\0" * 80 + struct.pack("<I", 10 ** 9) + b"\0" * 50)),
    Case("garbage-with-ply-extension", "POST", "/v1/meshes", 422, "data",
         {"files": {"file": ("part.ply", GARBAGE, "application/octet-stream")}}),
    Case("garbage-with-stl-extension", "POST", "/v1/meshes", 413, "data",
         {"files": {"file": ("part.stl", GARBAGE, "application/octet-stream")}}),
    Case("garbage-off", "POST", "/v1/meshes", 422, "data", mesh("off", GARBAGE)),
    Case("garbage-glb", "POST", "/v1/meshes", 422, "data", mesh("glb", GARBAGE)),
    Case("obj-face-index-out-of-range", "POST", "/v1/meshes", 422, "data",
         mesh("obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n")),
    Case("obj-nan-vertex", "POST", "/v1/meshes", 422, "data",
         mesh("obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")),
    Case("glb-buffer-larger-than-file", "POST", "/v1/meshes", 413, "data",
         mesh("glb", glb(BIG_DECLARED, TRIANGLE_BIN))),
    Case("glb-total-length-lies", "POST", "/v1/meshes", 422, "data",
         mesh("glb", glb(TRIANGLE_DOC, TRIANGLE_BIN, total=10 ** 9)[:200])),
    Case("ply-declares-1e8-faces", "POST", "/v1/meshes", 413, "data", mesh("ply", PLY_LIE)),
    Case("mesh-over-the-face-limit", "POST", "/v1/meshes", 413, "data",
         mesh("obj", (MESHES / "ycb_banana.obj").read_bytes())),
    Case("multipart-without-file", "POST", "/v1/meshes", 422, "file",
         {"files": {"upload": ("a.stl", b"solid x")}}),
    # ---- compressed and nested payloads beyond the body limit
    Case("gzip-bomb", "POST", "/v1/quality", 413, "body", gz_json(BOMB)),
    Case("deflate-bomb", "POST", "/v1/meshes?format=stl", 413, "body", gz_json(BOMB, "deflate")),
    Case("stacked-encodings", "POST", "/v1/quality", 415, "content-encoding",
         {"content": gzip.compress(gzip.compress(BOMB)), "headers": {**JSON, "content-encoding": "gzip, gzip"}}),
    Case("unknown-encoding", "POST", "/v1/quality", 415, "content-encoding",
         {"content": b"\x00" * 10, "headers": {**JSON, "content-encoding": "br"}}),
    Case("corrupt-gzip", "POST", "/v1/quality", 400, "body",
         {"content": b"\x1f\x8b\x08\x00garbage", "headers": {**JSON, "content-encoding": "gzip"}}),
    Case("truncated-gzip", "POST", "/v1/quality", 400, "body",
         {"content": gzip.compress(json.dumps({"contacts": CUBE}).encode())[:-12],
          "headers": {**JSON, "content-encoding": "gzip"}}),
    # ---- paths
    Case("encoded-traversal", "GET", "/v1/meshes/..%2F..%2F..%2Fetc%2Fpasswd", 404, "path"),
    Case("mesh-id-with-nul", "GET", "/v1/meshes/" + "a" * 63 + "%00", 422, "mesh_id"),
    Case("delete-uppercase-id", "DELETE", "/v1/meshes/" + "AB" * 32, 422, "mesh_id"),
    Case("wrong-method", "PUT", "/v1/meshes", 405, "method"),
]


@pytest.fixture(scope="module")
def hostile_server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("hostile") / "data", LIMITS)
    yield s
    try:
        assert s.unhandled() == 0, "an input reached the catch-all 500 handler"
    finally:
        s.stop()


def test_catalogue_is_big_enough():
    assert len(CASES) >= 40 and len({x.name for x in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[x.name for x in CASES])
def test_hostile_request(hostile_server, case):
    http = hostile_server.client
    t0 = time.monotonic()
    r = http.request(case.method, case.path, **case.kw)
    elapsed = time.monotonic() - t0
    body = assert_problem(r, case.status, case.field)
    assert elapsed < TIME_LIMIT_S, (case.name, elapsed)
    assert body["type"].startswith("https://graspq.dev/problems/") and body["detail"]
    health = http.get("/healthz", timeout=5)
    assert health.status_code == 200 and health.json() == {"status": "ok"}


def test_gzip_bodies_that_fit_are_accepted(hostile_server):
    http = hostile_server.client
    plain = http.post("/v1/quality", json={"contacts": CUBE, "metrics": ["epsilon_l1"]}).json()
    for enc in ("gzip", "deflate"):
        r = http.post("/v1/quality", **gz_json(json.dumps({"contacts": CUBE, "metrics": ["epsilon_l1"]}).encode(), enc))
        assert r.status_code == 200, r.text
        assert r.json()["epsilon_l1"] == plain["epsilon_l1"]
    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    r = http.post("/v1/meshes", params={"format": "stl"}, content=gzip.compress(data),
                  headers={"content-encoding": "gzip"})
    assert r.status_code in (200, 201), r.text
    assert r.json()["faces"] == 12


def test_every_hostile_input_left_no_mesh_behind(hostile_server):
    items = hostile_server.client.get("/v1/meshes").json()["items"]
    assert all(m["faces"] > 0 for m in items)
    assert len(items) <= 1  # at most the gzip-uploaded cube
