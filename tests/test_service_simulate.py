"""POST /v1/grasps/simulate against a real server: grasps synthesised on two YCB meshes
simulated as synthesis returned them, deterministic answers, the decomposition cache,
bad inputs named by field, and the time limit on a mesh's first decomposition."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from _service_server import CUBE, MESHES, Server, assert_problem, http, server, upload  # noqa: F401
from graspq.client import AsyncGraspQClient, GraspQClient
from graspq.errors import Pending
from graspq.meshes.loading import load_mesh
from graspq.meshes.gripper import ParallelJawGripper
from graspq.sim import DecompositionParams, Protocol, decompose

MASS = json.loads((MESHES / "ycb_mass.json").read_text())  # kg, by name without ycb_
# a shorter protocol (two shakes, shorter lift and hold): still closes, lifts against gravity and shakes
SHORT = {"shake_axes": ["x", "rz"], "lift_time": 0.3, "hold_time": 0.05}
POSE = {"position": [0.0, 0.0, 0.0], "quaternion_xyzw": [0.0, 0.0, 0.0, 1.0]}


@pytest.fixture(scope="module")
def meshes(http):
    return {name: upload(http, f"ycb_{name}.obj").json()["mesh_id"] for name in ("tennis_ball", "mustard_bottle")}


def _synthesized(http, mesh_id: str, count: int = 4) -> list[dict]:
    r = http.post("/v1/grasps/synthesize", json={"mesh_id": mesh_id, "gripper": {"type": "parallel_jaw"},
                                                 "count": count, "seed": 2})
    assert r.status_code == 200, r.text
    return [g["pose"] for g in r.json()["grasps"]]


def _without_wall(b: dict) -> dict:
    b = json.loads(json.dumps(b))
    for r in b["results"]:
        r.pop("wall_ms")
    b.pop("timings_ms")
    b["decomposition"].pop("cached")
    return b


@pytest.mark.parametrize("name", ["tennis_ball", "mustard_bottle"])
def test_simulate_synthesized_grasps(http, meshes, name):
    poses = _synthesized(http, meshes[name])
    assert len(poses) >= 2
    poses.append({"position": [0.5, 0.5, 0.5], "matrix": np.eye(3).tolist()})  # between the jaws: nothing
    req = {"mesh_id": meshes[name], "mass": MASS[name], "grasps": poses, "protocol": SHORT}
    first = http.post("/v1/grasps/simulate", json=req)
    assert first.status_code == 200, first.text
    a = first.json()
    assert len(a["results"]) == len(poses)
    held = [r["success"] for r in a["results"][:-1]]
    assert sum(held) >= len(held) - 1  # synthesised grasps of these two objects hold (docs/simulation.md)
    for r, pose in zip(a["results"][:-1], poses):
        if r["success"]:
            assert r["reason"] is None and r["lost_at"] is None and r["contact_points"] >= 1
            assert r["slip_distance"] < Protocol().max_slip and r["opening"] <= pose["opening"] + 1e-9
    assert a["results"][-1] | {"wall_ms": 0} == {
        "success": False, "reason": "no_contact", "lost_at": "close", "slip_distance": None, "slip_rotation": None,
        "contact_points": 0, "approach_collision": False, "opening": a["results"][-1]["opening"], "sim_time_s":
        a["results"][-1]["sim_time_s"], "wall_ms": 0}
    assert a["mass"] == MASS[name] and a["friction"] == 0.5
    used = Protocol().with_grip_force(ParallelJawGripper().grip_force)  # the Franka Hand's 70 N
    assert a["protocol"] == {**{k: list(v) if isinstance(v, tuple) else v for k, v in used.__dict__.items()},
                             **SHORT}
    assert a["decomposition"]["method"] == "coacd" and a["decomposition"]["parts"] >= 1
    mesh = http.get(f"/v1/meshes/{meshes[name]}").json()
    assert np.allclose(a["center"], mesh["center_of_mass"]) and a["torque_scale"] == mesh["characteristic_length"]
    # the same request again: the same answer, the decomposition from the cache
    b = http.post("/v1/grasps/simulate", json=req).json()
    assert b["decomposition"]["cached"] and _without_wall(a) == _without_wall(b)


def test_client_simulate_sync_and_async(server, meshes):
    import asyncio

    poses = _synthesized(server.client, meshes["tennis_ball"], 2)
    with GraspQClient(server.url) as c:
        sync = c.simulate(meshes["tennis_ball"], poses, mass=0.058, protocol=SHORT)

    async def go():
        async with AsyncGraspQClient(server.url) as c:
            return await c.simulate(meshes["tennis_ball"], poses, density=500.0, protocol=SHORT)

    a = asyncio.run(go())
    assert len(sync["results"]) == len(a["results"]) == len(poses)
    assert sync["mass"] == 0.058 and a["mass"] != 0.058


def test_simulate_bad_inputs(http, meshes):
    base = {"mesh_id": meshes["tennis_ball"], "mass": 0.058, "grasps": [POSE]}
    post = lambda **change: http.post("/v1/grasps/simulate", json={**base, **change})  # noqa: E731
    assert_problem(post(mesh_id="0" * 64), 404, "mesh_id")
    assert_problem(post(grasps=[{"position": [0, 0, 0], "opening": 0.05}]), 422, "grasps[0].matrix")  # no orientation
    assert_problem(post(grasps=[POSE, {**POSE, "quaternion_xyzw": [0, 0, 0, 2]}]), 422, "grasps[1].quaternion_xyzw")
    assert_problem(post(grasps=[{**POSE, "matrix": [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}]), 422, "grasps[0].matrix")
    assert_problem(post(grasps=[{**POSE, "opening": 0.5}]), 422, "grasps[0].opening")
    assert_problem(post(mass=-0.1), 422, "mass")
    assert_problem(post(mass=True), 422, "mass")  # not read as 1 kg
    assert_problem(post(gripper={"type": "parallel_jaw", "palm_height": True}), 422, "gripper.palm_height")
    assert_problem(post(density=1000.0), 422, "density")  # both
    assert_problem(http.post("/v1/grasps/simulate", json={k: v for k, v in base.items() if k != "mass"}),
                   422, "mass")  # neither
    assert_problem(post(friction=0.0), 422, "friction")
    assert_problem(post(protocol={"lift_height": -0.1}), 422, "protocol.lift_height")
    assert_problem(post(protocol={"timestep": 0.05}), 422, "protocol.timestep")
    assert_problem(post(protocol={"shake_axes": ["q"]}), 422, "protocol.shake_axes[0]")
    assert_problem(post(protocol={"timestep": 0.004, "contact_timeconst": 0.005}), 422, "protocol.contact_timeconst")
    assert_problem(post(protocol={"hold_time": 10, "lift_time": 10, "shake_cycles": 20}), 422, "protocol")
    assert_problem(post(protocol={"grip": 70}), 422, "protocol.grip")
    assert_problem(post(gripper={"type": "parallel_jaw", "max_opening": -1}), 422, "gripper.max_opening")
    body = assert_problem(post(grasps=[POSE] * 201), 413, "grasps")
    assert "graspq rank --simulate" in body["detail"] and body["see"] == "graspq rank --simulate"


def test_simulate_documented_in_openapi(http):
    spec = http.get("/openapi.json").json()
    op = spec["paths"]["/v1/grasps/simulate"]["post"]
    assert {"200", "413", "422", "503"} <= set(op["responses"])
    schemas = spec["components"]["schemas"]
    protocol = schemas["ProtocolSpec"]["properties"]
    assert set(protocol) == set(Protocol().__dict__)
    for name, p in protocol.items():  # the dataclass's defaults, a description with every field
        default = getattr(Protocol(), name)
        assert p.get("default") == (list(default) if isinstance(default, tuple) else default), name
        assert p.get("description"), name
    for model in ("SimulateRequest", "SimulatedGrasp", "SimulateResponse"):
        for name, p in schemas[model]["properties"].items():
            assert p.get("description"), (model, name)


def test_first_decomposition_past_the_time_limit(tmp_path):
    """A 1 s time limit, and the mustard bottle's CoACD takes several seconds: the first
    request is a 503 time-limit, a request meanwhile a 503 computation-pending (no thread
    waits), the decomposition completes in the background, and the retry is answered
    from the cache. The mesh is uploaded first under the default limit (its parse alone can
    pass 1 s on a loaded 2-core machine), the server restarted on the same store, and the
    mesh's parse there warmed by a cheap request."""
    s = Server(tmp_path / "data")
    try:
        r = upload(s.client, "ycb_mustard_bottle.obj")
        assert r.status_code == 201, r.text
        mesh_id = r.json()["mesh_id"]
    finally:
        s.stop()
    s = Server(tmp_path / "data", {"GRASPQ_TIME_LIMIT_S": "1"})
    try:
        # the restarted server parses the stored mesh on first use: a cheap request warms it
        # (a parse past the 1 s limit finishes in its thread and is kept; the retry reads it)
        deadline = time.monotonic() + 120
        while s.client.post("/v1/grasp-map", json={"mesh_id": mesh_id, "contacts": CUBE}).status_code != 200:
            assert time.monotonic() < deadline, "the stored mesh never loaded"
            time.sleep(0.5)
        req = {"mesh_id": mesh_id, "mass": MASS["mustard_bottle"], "grasps": [{**POSE, "position": [0.5, 0, 0]}],
               "protocol": SHORT}
        first = s.client.post("/v1/grasps/simulate", json=req)
        body = assert_problem(first, 503)
        assert body["type"].endswith("/time-limit") and "Retry-After" in first.headers
        pending = s.client.post("/v1/grasps/simulate", json=req)
        cached = list((tmp_path / "data" / "sim-cache").glob("decomposition-*.npz"))
        if not cached:  # still decomposing: refused at once, not queued behind it
            body = assert_problem(pending, 503, "mesh_id")
            assert body["type"].endswith("/computation-pending") and "Retry-After" in pending.headers
        deadline = time.monotonic() + 300
        while not list((tmp_path / "data" / "sim-cache").glob("decomposition-*.npz")):
            assert time.monotonic() < deadline, "the abandoned decomposition never reached the cache"
            time.sleep(0.5)
        for _ in range(20):  # the abandoned request may still hold the CPU for its grasp
            retry = s.client.post("/v1/grasps/simulate", json=req)
            if retry.status_code == 200:
                break
            time.sleep(0.5)
        assert retry.status_code == 200, retry.text
        d = retry.json()["decomposition"]
        assert d["cached"] and d["seconds"] > 1
        assert s.unhandled() == 0
    finally:
        s.stop()


def test_concurrent_first_decompositions_run_coacd_once(tmp_path, monkeypatch):
    lm = load_mesh((MESHES / "ycb_tennis_ball.obj").read_bytes(), format="obj")
    calls = []
    real = decompose.compute_parts

    def slow(mesh, params):
        calls.append(threading.get_ident())
        time.sleep(1.0)
        return real(mesh, params)

    monkeypatch.setattr(decompose, "compute_parts", slow)
    results = []
    first = threading.Thread(target=lambda: results.append(decompose.convex_parts(lm.mesh, tmp_path)))
    first.start()
    while not calls:
        time.sleep(0.01)
    with pytest.raises(Pending) as e:  # a caller that must not wait is told so at once
        decompose.convex_parts(lm.mesh, tmp_path, DecompositionParams(), wait=False)
    assert (e.value.field, e.value.reason) == ("mesh_id", "decomposition_in_progress")
    others = [threading.Thread(target=lambda: results.append(decompose.convex_parts(lm.mesh, tmp_path)))
              for _ in range(3)]
    for t in others:
        t.start()
    for t in [first, *others]:
        t.join()
    assert len(calls) == 1  # the others waited for the first and read its file
    assert sorted(r.cached for r in results) == [False, True, True, True]
    assert len({tuple(len(p) for p in r.parts) for r in results}) == 1
