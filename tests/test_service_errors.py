"""Bad inputs get the right 4xx with a problem+json body naming the field, and none of them
reaches the catch-all 500 handler (checked on /metrics at the end)."""

from __future__ import annotations

import re
import socket

import pytest

from _service_server import CUBE, MESHES, assert_problem, http, server, upload  # noqa: F401

JSON = {"content-type": "application/json"}


def post(http, path, text):
    return http.post(path, content=text.encode() if isinstance(text, str) else text, headers=JSON)


def test_malformed_json(http):
    body = assert_problem(post(http, "/v1/quality", '{"contacts": [ {"position": [1,0,0], '), 400, "body")
    assert "malformed" in body["detail"]
    assert_problem(post(http, "/v1/quality", b'\xff\xfe{}'), 400, "body")


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_non_finite_numbers(http, token):
    text = ('{"contacts": [{"position": [0.05, 0, 0], "normal": [-1, 0, 0]}, '
            '{"position": [-0.05, %s, 0], "normal": [1, 0, 0]}]}' % token)
    body = assert_problem(post(http, "/v1/quality", text), 422, "contacts[1].position[1]")
    assert body["errors"][0]["reason"] == "non_finite"
    assert_problem(post(http, "/v1/forces", '{"contacts": [{"position": [0,0,0], "normal": [1,0,0]}], '
                                            '"external_wrenches": [[0,0,NaN,0,0,0]]}'),
                   422, "external_wrenches[0][2]")


def test_zero_and_non_unit_normals(http):
    bad = [dict(CUBE[0]), dict(CUBE[1], normal=[0, 0, 0])]
    body = assert_problem(http.post("/v1/quality", json={"contacts": bad}), 422, "contacts[1].normal")
    assert "zero" in body["errors"][0]["message"]
    bad = [dict(CUBE[0], normal=[-2, 0, 0])]
    assert_problem(http.post("/v1/grasp-map", json={"contacts": bad}), 422, "contacts[0].normal")


def test_other_field_errors(http):
    assert_problem(http.post("/v1/quality", json={"contacts": CUBE, "metrics": ["beauty"]}), 422, "metrics[0]")
    assert_problem(http.post("/v1/quality", json={"contacts": CUBE, "friction": -1}), 422, "friction")
    assert_problem(http.post("/v1/quality", json={"contacts": [dict(CUBE[0], model="sticky")]}), 422,
                   "contacts[0].model")
    assert_problem(http.post("/v1/quality", json={"contacts": []}), 422, "contacts")
    assert_problem(http.post("/v1/quality", json={"contacts": CUBE, "dimension": 2}), 422, "contacts[0].position")
    soft = [dict(CUBE[0], model="soft")]  # a soft finger needs torsional friction > 0
    assert_problem(http.post("/v1/quality", json={"contacts": soft}), 422)
    assert_problem(http.post("/v1/quality", json={"contacts": CUBE, "snap": True}), 422, "snap")
    assert_problem(http.post("/v1/quality", json=[1, 2]), 422, "body")


def test_too_many_contacts(http):
    contacts = [CUBE[i % 4] for i in range(17)]  # the test server allows 16
    body = assert_problem(http.post("/v1/quality", json={"contacts": contacts}), 422, "contacts")
    assert body["errors"][0]["reason"] == "too_many"


def test_unknown_mesh(http):
    unknown = "ab" * 32
    assert_problem(http.get(f"/v1/meshes/{unknown}"), 404, "mesh_id")
    assert_problem(http.post("/v1/quality", json={"contacts": CUBE, "mesh_id": unknown}), 404, "mesh_id")
    assert_problem(http.post("/v1/grasps/rank", json={"mesh_id": unknown, "grasps": [{"contacts": CUBE}]}),
                   404, "mesh_id")
    # ids that are not 64 hex digits never reach the store (no path outside the data directory)
    assert http.get("/v1/meshes/..%2F..%2Fetc%2Fpasswd").status_code in (404, 422)
    assert_problem(http.get("/v1/meshes/..passwd"), 422, "mesh_id")
    assert_problem(http.get("/v1/meshes/" + "AB" * 32), 422, "mesh_id")
    assert_problem(http.post("/v1/quality", json={"contacts": CUBE, "mesh_id": "../../x"}), 422, "mesh_id")


def test_oversized_body(http, server):
    big = b'{"contacts": [' + b" " * (4 * 1024 * 1024 + 10) + b"]}"
    body = assert_problem(post(http, "/v1/quality", big), 413, "body")
    assert body["limit_bytes"] == 4 * 1024 * 1024

    def chunks():  # no Content-Length: the limit holds while streaming
        for _ in range(80):
            yield b" " * 65536
    assert_problem(http.post("/v1/meshes", params={"format": "stl"}, content=chunks()), 413, "body")
    # a declared length above the limit is refused before the body is sent
    with socket.create_connection(("127.0.0.1", server.port)) as s:
        s.sendall(b"POST /v1/meshes?format=stl HTTP/1.1\r\nHost: x\r\nContent-Length: 999999999\r\n\r\n")
        reply = s.recv(4096).decode()
    assert reply.startswith("HTTP/1.1 413") and "application/problem+json" in reply


def test_unsupported_format(http):
    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    assert_problem(http.post("/v1/meshes", params={"format": "dwg"}, content=data), 415, "format")
    assert_problem(http.post("/v1/meshes", content=data), 422, "format")
    r = http.post("/v1/meshes", files={"file": ("part.dwg", data)})
    assert_problem(r, 415, "format")
    assert_problem(http.post("/v1/meshes", params={"format": "stl", "units": "furlong"}, content=data),
                   422, "units")


def test_corrupt_mesh(http):
    body = assert_problem(http.post("/v1/meshes", params={"format": "stl"}, content=b"solid x\nfacet garbage\n" * 10),
                          422, "data")
    assert body["errors"][0]["reason"]
    good = (MESHES / "trimesh_bunny.ply").read_bytes()
    assert_problem(http.post("/v1/meshes", params={"format": "ply"}, content=good[: len(good) // 3]), 422, "data")
    assert_problem(http.post("/v1/meshes", params={"format": "obj"}, content=b""), 422, "data")
    assert_problem(http.post("/v1/meshes", params={"format": "glb"}, content=b"glTF" + b"\0" * 40), 422, "data")


def test_unknown_route_and_method(http):
    assert_problem(http.get("/v1/nothing"), 404)
    assert_problem(http.get("/v1/quality"), 405)


def test_zz_no_bad_input_reached_the_catch_all(http):
    # runs last in this module (same server): every bad input above was a 4xx, not a 500
    text = http.get("/metrics").text
    m = re.search(r"^graspq_unhandled_exceptions_total (\S+)$", text, re.M)
    assert m and float(m.group(1)) == 0.0
    assert not re.search(r'status="5\d\d"', text)
