"""Security: optional API keys, CORS off unless configured, mesh ids that cannot escape the
data directory, no pickle or code execution from anything a client sends, loopback bind."""

from __future__ import annotations

import http.client
import json
import logging
import pickle
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import httpx
import pytest

from _service_server import CUBE, MESHES, REPO, Server, assert_problem
from graspq.service import security
from graspq.service.settings import Settings
from graspq.service.store import MeshStore, UnknownMesh

KEYS = ["k-one-0123456789", "k-two-abcdefghijklmnop"]
LAB = "http://lab.example"


@pytest.fixture(scope="module")
def secured(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("secured") / "data",
               {"GRASPQ_API_KEYS": ",".join(KEYS), "GRASPQ_CORS_ORIGINS": LAB})
    yield s
    s.stop()


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("plain") / "data")
    yield s
    s.stop()


QUALITY = {"contacts": CUBE, "metrics": ["epsilon_l1"]}


# ----------------------------------------------------------------------- API keys

def test_api_keys_required_when_set(secured):
    c = httpx.Client(base_url=secured.url, timeout=30)
    assert c.get("/healthz").status_code == 200 and c.get("/readyz").status_code == 200  # open
    # the docs page and its document are open, and offer both ways of sending a key
    assert c.get("/docs").status_code == 200
    assert c.get("/static/swagger-ui/swagger-ui-bundle.js").status_code == 200
    # so are the viewer page and its assets (its API calls carry the key from its key box)
    assert c.get("/viewer").status_code == 200 and c.get("/static/viewer/api.js").status_code == 200
    assert "x-api-key" in c.get("/static/viewer/api.js").text
    spec = c.get("/openapi.json").json()
    assert set(spec["components"]["securitySchemes"]) == {"bearer", "apiKey"}
    assert spec["paths"]["/healthz"]["get"]["security"] == [] and spec["security"]
    for method, path in (("POST", "/v1/quality"), ("GET", "/v1/meshes"), ("GET", "/metrics"),
                         ("DELETE", "/v1/meshes/" + "ab" * 32), ("GET", "/v1/nothing"),
                         ("GET", "/static/swagger-ui/../../v1/meshes"), ("GET", "/docs/../v1/meshes"),
                         ("GET", "/static/viewer/../../v1/meshes"), ("GET", "/viewer/../v1/meshes")):
        r = c.request(method, path, json=QUALITY if method == "POST" else None)
        body = assert_problem(r, 401, "authorization")
        assert body["errors"][0]["reason"] == "missing" and r.headers["www-authenticate"].startswith("Bearer")
    for bad in ({"authorization": "Bearer nope"}, {"x-api-key": KEYS[0][:-1]}, {"x-api-key": KEYS[0] + "x"},
                {"authorization": f"Basic {KEYS[0]}"}, {"authorization": f"Bearer {KEYS[0].upper()}"}):
        r = c.post("/v1/quality", json=QUALITY, headers=bad)
        assert_problem(r, 401, "authorization")
    for raw in ("/static/swagger-ui/../../v1/meshes", "/static/swagger-ui/%2e%2e/%2e%2e/v1/meshes",
                "/static/viewer/../../v1/meshes", "/static/viewer/%2e%2e/%2e%2e/v1/meshes",
                "/docs/../v1/meshes", "/healthz/../v1/meshes"):  # sent byte for byte: no way around the key
        conn = http.client.HTTPConnection("127.0.0.1", secured.port, timeout=30)
        conn.request("GET", raw)
        resp = conn.getresponse()
        text = resp.read().decode(errors="replace")
        conn.close()
        assert resp.status in (401, 404), (raw, resp.status)
        assert '"items"' not in text
    ok1 = c.post("/v1/quality", json=QUALITY, headers={"authorization": f"Bearer {KEYS[0]}"})
    ok2 = c.post("/v1/quality", json=QUALITY, headers={"x-api-key": KEYS[1]})
    assert ok1.status_code == ok2.status_code == 200 and ok1.json()["epsilon_l1"] == ok2.json()["epsilon_l1"]
    # a bad request with a good key is a 422 as usual, not a 401
    assert_problem(c.post("/v1/quality", json={"contacts": []}, headers={"x-api-key": KEYS[1]}), 422, "contacts")
    text = c.get("/metrics", headers={"x-api-key": KEYS[0]}).text
    assert "graspq_unauthorized_total" in text


def test_keys_compared_against_every_key_in_constant_time(monkeypatch):
    calls = []
    real = security.hmac.compare_digest
    monkeypatch.setattr(security.hmac, "compare_digest", lambda a, b: calls.append((len(a), len(b))) or real(a, b))
    digests = [security._digest(k) for k in KEYS]
    for presented in (KEYS[0], KEYS[1], "x", "y" * 1000):
        calls.clear()
        security.key_matches(presented.encode(), digests)
        assert calls == [(32, 32)] * len(KEYS)  # fixed-length digests, every key, no early exit
    assert security.key_matches(KEYS[1].encode(), digests) and not security.key_matches(b"k-one", digests)


def test_keys_are_never_logged(tmp_path):
    """The service's loggers at DEBUG see requests with good and bad keys; no key appears."""
    from fastapi.testclient import TestClient

    from graspq.service.app import create_app

    records: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(self.format(record) + json.dumps(getattr(record, "fields", {}), default=str))

    s = Settings(data_dir=tmp_path / "d", api_keys=",".join(KEYS), log_level="debug")
    assert KEYS[0] not in repr(s) and KEYS[0] not in str(s.model_dump())
    handler = Keep(level=logging.DEBUG)
    logging.getLogger().addHandler(handler)
    logging.getLogger("graspq").addHandler(handler)
    try:
        with TestClient(create_app(s)) as c:
            assert c.post("/v1/quality", json=QUALITY, headers={"x-api-key": KEYS[0]}).status_code == 200
            assert c.post("/v1/quality", json=QUALITY, headers={"authorization": f"Bearer {KEYS[1]}"}).status_code == 200
            assert c.post("/v1/quality", json=QUALITY, headers={"x-api-key": KEYS[1] + "zz"}).status_code == 401
    finally:
        logging.getLogger().removeHandler(handler)
        logging.getLogger("graspq").removeHandler(handler)
    text = "\n".join(records)
    assert '"status": 200' in text and '"status": 401' in text  # the access log did run
    for k in KEYS:
        assert k not in text and k[:8] not in text


# --------------------------------------------------------------------------- CORS

def test_cors_off_by_default(plain):
    c = plain.client
    r = c.post("/v1/quality", json=QUALITY, headers={"origin": "http://evil.example"})
    assert r.status_code == 200 and "access-control-allow-origin" not in r.headers
    pre = c.options("/v1/quality", headers={"origin": "http://evil.example", "access-control-request-method": "POST"})
    assert "access-control-allow-origin" not in pre.headers and pre.status_code >= 400


def test_cors_only_for_configured_origins(secured):
    c = httpx.Client(base_url=secured.url, timeout=30)
    pre = c.options("/v1/quality", headers={"origin": LAB, "access-control-request-method": "POST",
                                            "access-control-request-headers": "x-api-key, content-type"})
    assert pre.status_code == 200 and pre.headers["access-control-allow-origin"] == LAB
    assert "POST" in pre.headers["access-control-allow-methods"]
    r = c.post("/v1/quality", json=QUALITY, headers={"origin": LAB, "x-api-key": KEYS[0]})
    assert r.status_code == 200 and r.headers["access-control-allow-origin"] == LAB
    for evil in ("http://evil.example", "http://lab.example.evil.example", "null"):
        r = c.post("/v1/quality", json=QUALITY, headers={"origin": evil, "x-api-key": KEYS[0]})
        assert "access-control-allow-origin" not in r.headers
        pre = c.options("/v1/quality", headers={"origin": evil, "access-control-request-method": "POST"})
        assert pre.headers.get("access-control-allow-origin") != evil and pre.status_code == 400


# ------------------------------------------------------------------ path escapes

TRAVERSALS = ["../../../etc/passwd", "..%2F..%2F..%2Fetc%2Fpasswd", "%2e%2e%2f%2e%2e%2fetc%2fpasswd",
              "..%252F..%252Fetc%252Fpasswd", "....//....//etc/passwd", "..\\..\\secret", "%2e%2e",
              "..%c0%af..%c0%afsecret", "/etc/passwd", "%2Fetc%2Fpasswd", "ab" * 31 + "/..",
              "ab" * 32 + "%00.obj", "ab" * 32 + "/../../secret", "ab" * 32 + ".obj"]


@pytest.mark.parametrize("mesh_id", TRAVERSALS)
def test_mesh_ids_cannot_escape_the_data_directory(plain, mesh_id, tmp_path_factory):
    secret = plain.data_dir.parent / "secret"
    secret.write_text("do not serve or delete me")
    c = plain.client
    for method in ("GET", "DELETE"):
        # http.client sends the path byte for byte (httpx would remove dot segments first)
        conn = http.client.HTTPConnection("127.0.0.1", plain.port, timeout=30)
        conn.request(method, f"/v1/meshes/{mesh_id}")
        r = conn.getresponse()
        text = r.read().decode()
        conn.close()
        assert r.status in (404, 405, 422), (method, mesh_id, r.status)
        assert r.getheader("content-type").startswith("application/problem+json")
        assert "do not serve" not in text
    raw = mesh_id.replace("%2F", "/").replace("%2f", "/")
    for path, body in (("/v1/quality", {**QUALITY, "mesh_id": raw}),
                       ("/v1/grasps/synthesize", {"mesh_id": raw, "gripper": {"type": "parallel_jaw"}}),
                       ("/v1/grasps/rank", {"mesh_id": raw, "grasps": [{"contacts": CUBE}]})):
        assert_problem(c.post(path, json=body), 422, "mesh_id")
    assert secret.read_text() == "do not serve or delete me"
    assert c.get("/healthz").status_code == 200


def test_store_builds_paths_only_from_valid_ids(tmp_path):
    store = MeshStore(tmp_path / "d", 1000)
    try:
        for bad in TRAVERSALS + ["", "A" * 64, "g" * 64, "a" * 65]:
            assert store.record(bad) is None
            with pytest.raises(UnknownMesh):
                store._path(bad, "obj")
            with pytest.raises(UnknownMesh):
                store.get(bad)
            assert store.delete(bad) is False
        good = "ab" * 32
        with pytest.raises(UnknownMesh):
            store._path(good, "../obj")
        assert store._path(good, "obj").resolve().is_relative_to(store.root)
    finally:
        store.close()


# ------------------------------------------------------- no pickle, no code from clients

class _Boom:
    def __reduce__(self):  # unpickling this would run a shell command
        return (subprocess.call, (["touch", str(Path("/tmp/graspq-pickle-ran"))],))


PICKLE = pickle.dumps(_Boom())


def _glb_with_uri(uri: str) -> bytes:
    doc = {"asset": {"version": "2.0"}, "buffers": [{"uri": uri, "byteLength": 44}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}],
           "scenes": [{"nodes": [0]}]}
    js = json.dumps(doc).encode()
    js += b" " * ((4 - len(js) % 4) % 4)
    return b"glTF" + struct.pack("<II", 2, 20 + len(js)) + struct.pack("<I", len(js)) + b"JSON" + js


AUDIT = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import trimesh
    from graspq.meshes.loading import MeshError, load_mesh
    M = Path(sys.argv[1])
    good = {"stl": (M / "trimesh_unit_cube.STL").read_bytes(), "obj": (M / "ycb_tennis_ball.obj").read_bytes(),
            "ply": (M / "trimesh_bunny.ply").read_bytes(),
            "off": b"OFF\\n4 4 0\\n0 0 0\\n1 0 0\\n0 1 0\\n0 0 1\\n3 0 2 1\\n3 0 1 3\\n3 0 3 2\\n3 1 2 3\\n",
            "glb": trimesh.creation.box().export(file_type="glb")}
    hostile = [(fmt, bytes.fromhex(h)) for fmt, h in json.loads(sys.argv[2])]
    def load_all():
        n = 0
        for fmt, data in list(good.items()) + hostile:
            try:
                load_mesh(data, format=fmt)
                n += 1
            except MeshError:
                pass
        return n
    load_all()  # warm-up: lazy imports happen here, before the hook
    events = []
    WATCH = ("pickle.", "exec", "compile", "subprocess.", "os.system", "os.exec", "os.posix_spawn",
             "os.spawn", "open", "marshal.load", "ctypes.", "socket.", "urllib.", "shutil.")
    sys.addaudithook(lambda name, args: events.append([name, repr(args)[:200]])
                     if name.startswith(WATCH) else None)
    loaded = load_all()
    print(json.dumps({"loaded": loaded, "events": events}))
""")


def test_no_pickle_eval_or_file_access_when_loading_any_accepted_format(tmp_path):
    """An audit hook (PEP 578) watches every accepted format being parsed, real meshes and
    hostile ones (a pickle with each extension, a GLB pointing at /etc/passwd): no
    unpickling, no exec/compile, no process, no file opened, no socket."""
    hostile = [(fmt, PICKLE) for fmt in ("stl", "obj", "ply", "off", "glb")]
    hostile += [("glb", _glb_with_uri("/etc/passwd")), ("glb", _glb_with_uri("file:///etc/passwd")),
                ("glb", _glb_with_uri("http://127.0.0.1:9/x.bin")), ("obj", b"mtllib /etc/passwd\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")]
    out = subprocess.run([sys.executable, "-c", AUDIT, str(MESHES), json.dumps([(f, d.hex()) for f, d in hostile])],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["loaded"] >= 5  # the five good meshes (and the obj whose mtllib is skipped)
    assert report["events"] == [], report["events"]
    assert not Path("/tmp/graspq-pickle-ran").exists()


def test_pickle_uploads_are_refused(plain):
    for fmt in ("stl", "obj", "ply", "off", "glb"):
        r = plain.client.post("/v1/meshes", params={"format": fmt}, content=PICKLE)
        assert_problem(r, 422, "data")
        files = {"file": (f"evil.{fmt}", PICKLE, "application/octet-stream")}
        assert_problem(plain.client.post("/v1/meshes", files=files), 422, "data")
    for fmt in ("pkl", "npz", "npy", "dae", "3mf", "drc", "binvox", "urdf"):  # never accepted at all
        r = plain.client.post("/v1/meshes", params={"format": fmt}, content=PICKLE)
        assert_problem(r, 415, "format")
    assert not Path("/tmp/graspq-pickle-ran").exists()


# --------------------------------------------------------------------------- bind

def test_binds_to_loopback_by_default(plain, monkeypatch):
    for k in ("GRASPQ_HOST",):
        monkeypatch.delenv(k, raising=False)
    assert Settings().host == "127.0.0.1"
    port_hex = f"{plain.port:04X}"
    listening = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            if state == "0A" and local.endswith(":" + port_hex):
                listening.append(local.split(":")[0])
    assert listening == ["0100007F"], listening  # 127.0.0.1 only (not 0.0.0.0 or ::)
    help_text = subprocess.run([sys.executable, "-m", "graspq.cli", "serve", "--help"], cwd=REPO,
                               capture_output=True, text=True, timeout=60).stdout
    assert "127.0.0.1" in help_text
