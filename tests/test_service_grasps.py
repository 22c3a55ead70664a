"""/v1/grasps/synthesize and /v1/grasps/rank on real meshes (small counts, few samples)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from _service_server import assert_problem, http, server, upload  # noqa: F401


@pytest.fixture(scope="module")
def mustard(http):
    return upload(http, "ycb_mustard_bottle.obj").json()["mesh_id"]


JAW = {"gripper": {"type": "parallel_jaw"}, "count": 3, "metric": "robust_epsilon",
       "robust": {"samples": 4, "position_sigma": 0.002, "normal_sigma": 0.05, "friction_sigma": 0.05},
       "seed": 7}


def test_synthesize_parallel_jaw_deterministic(http, mustard):
    req = {**JAW, "mesh_id": mustard}
    r = http.post("/v1/grasps/synthesize", json=req)
    assert r.status_code == 200, r.text
    b = r.json()
    assert b["metric"] == "robust_epsilon" and 1 <= len(b["grasps"]) <= 3
    g = b["grasps"][0]
    # each jaw's patch as 4 hard contacts
    assert g["rank"] == 0 and len(g["contacts"]) == 8 and g["contacts"][0]["model"] == "hard"
    assert g["contacts"][0]["torsional_friction"] == 0
    M = np.array(g["pose"]["matrix"])
    assert M.shape == (4, 4) and np.allclose(M[:3, 3], g["pose"]["position"])
    assert np.isclose(np.linalg.norm(g["pose"]["quaternion_xyzw"]), 1)
    assert g["robust"]["samples"] == 4 and "epsilon_l1" in g["quality"]
    means = [x["robust"]["mean_epsilon"] for x in b["grasps"]]
    assert means == sorted(means, reverse=True)
    again = http.post("/v1/grasps/synthesize", json=req).json()
    b.pop("timings_ms"), again.pop("timings_ms")
    assert again == b
    narrow = http.post("/v1/grasps/synthesize", json={**req, "gripper": {"type": "parallel_jaw", "max_opening": 0.02}})
    assert narrow.status_code == 200, narrow.text  # geometry override accepted (possibly no grasps)


def test_synthesize_point_contacts(http, mustard):
    r = http.post("/v1/grasps/synthesize", json={"mesh_id": mustard, "count": 2, "seed": 1,
                                                 "gripper": {"type": "point_contacts", "count": 3}})
    assert r.status_code == 200, r.text
    grasps = r.json()["grasps"]
    assert grasps and all(len(g["contacts"]) == 3 and g["contacts"][0]["model"] == "hard" for g in grasps)
    assert all(g["quality"]["epsilon_l1"] > 0 for g in grasps)


def test_synthesized_quality_matches_quality_endpoint(http, mustard):
    """Each synthesised grasp's `quality` is what POST /v1/quality answers for its contacts."""
    wanted = ["epsilon_l1", "force_closure", "delta_l1", "sigma_min", "epsilon_torque"]
    r = http.post("/v1/grasps/synthesize", json={"mesh_id": mustard, "count": 2, "seed": 3,
                                                 "gripper": {"type": "parallel_jaw"}, "quality_metrics": wanted})
    assert r.status_code == 200, r.text
    grasps = r.json()["grasps"]
    assert grasps
    eps = [g["quality"]["epsilon_l1"] for g in grasps]
    assert eps == sorted(eps, reverse=True)
    for g in grasps:
        assert set(g["quality"]) == set(wanted) and g["quality"]["force_closure"]["closed"]
        q = http.post("/v1/quality", json={"contacts": g["contacts"], "mesh_id": mustard, "metrics": wanted})
        assert q.status_code == 200, q.text
        q = q.json()
        for name in ("epsilon_l1", "delta_l1", "sigma_min", "epsilon_torque"):
            assert q[name] == pytest.approx(g["quality"][name], rel=1e-9, abs=1e-12), name
        assert q["force_closure"]["closed"] == g["quality"]["force_closure"]["closed"]
    assert_problem(http.post("/v1/grasps/synthesize", json={"mesh_id": mustard, "gripper": {"type": "parallel_jaw"},
                                                            "quality_metrics": ["epsilon_l2"]}), 422, "quality_metrics[0]")


def test_synthesize_bad_inputs(http, mustard):
    assert_problem(http.post("/v1/grasps/synthesize", json={"mesh_id": mustard, "gripper": {"type": "suction"}}),
                   422, "gripper")
    assert_problem(http.post("/v1/grasps/synthesize", json={"mesh_id": mustard, "gripper": {"type": "parallel_jaw"},
                                                            "metric": "robust_epsilon"}), 422, "robust")
    assert_problem(http.post("/v1/grasps/synthesize", json={"mesh_id": "0" * 64, "gripper": {"type": "parallel_jaw"}}),
                   404, "mesh_id")


def test_rank_contact_sets_and_poses(http, mustard):
    synth = http.post("/v1/grasps/synthesize", json={**JAW, "mesh_id": mustard, "metric": "epsilon_l1",
                                                     "robust": None}).json()["grasps"]
    sets = [{"contacts": [{"position": c["position"], "normal": c["normal"]} for c in g["contacts"]]}
            for g in synth]
    sets.append({"contacts": [{"position": [0, 0, 0.5 + 0.01 * i], "normal": [0, 0, -1]}
                              for i in range(len(sets[0]["contacts"]))]})  # never closed
    sets = sets[::-1]
    r = http.post("/v1/grasps/rank", json={"mesh_id": mustard, "grasps": sets, "contact_model": "soft",
                                           "torsional_friction": 0.002})
    assert r.status_code == 200, r.text
    res = r.json()["results"]
    assert sorted(x["index"] for x in res) == list(range(len(sets)))
    assert res[-1]["index"] == 0 and res[-1]["value"] == 0
    values = [x["value"] for x in res]
    assert values == sorted(values, reverse=True)

    poses = [{"position": g["pose"]["position"], "quaternion_xyzw": g["pose"]["quaternion_xyzw"],
              "opening": g["pose"]["opening"]} for g in synth]
    far = np.eye(4)
    far[:3, 3] = 5.0  # a 4x4 matrix and a position must agree
    poses.append({"position": [5, 5, 5], "matrix": far.tolist(), "opening": 0.08})  # touches nothing
    r = http.post("/v1/grasps/rank", json={"mesh_id": mustard, "grasps": poses},
                  headers={"accept": "application/x-ndjson"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-ndjson")
    lines = [json.loads(x) for x in r.text.splitlines()]
    assert len(lines) == len(poses)
    assert {k: lines[-1][k] for k in ("index", "value", "valid", "reason")} == \
        {"index": len(poses) - 1, "value": None, "valid": False, "reason": "no_contact"}
    assert [p["area"] for p in lines[-1]["patches"]] == [0.0, 0.0]
    assert all(x["reason"] is None and all(p["area"] > 0 for p in x["patches"]) for x in lines[:-1])


def test_rank_limits(http, mustard):
    pose = {"position": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 1]}
    body = assert_problem(http.post("/v1/grasps/rank", json={"mesh_id": mustard, "grasps": [pose] * 201}),
                          413, "grasps")
    assert "graspq rank" in body["detail"]
    assert_problem(http.post("/v1/grasps/rank", json={"mesh_id": mustard, "grasps": [
        {"position": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 2]}]}), 422, "grasps[0].quaternion_xyzw")


def test_rank_task_metrics_scale_with_the_mass_and_keep_the_order(http, mustard):
    synth = http.post("/v1/grasps/synthesize", json={"gripper": {"type": "parallel_jaw"}, "mesh_id": mustard,
                                                     "count": 4})
    assert synth.status_code == 200, synth.text
    body = synth.json()
    assert body["metric"] == "max_disturbance"
    assert all(g["value"] > 0 and len(g["patches"]) == 2 for g in body["grasps"])
    poses = [{k: g["pose"][k] for k in ("position", "quaternion_xyzw", "opening")} for g in body["grasps"]]
    ranked = {}
    for mass in (0.3, 0.6):
        r = http.post("/v1/grasps/rank", json={"mesh_id": mustard, "grasps": poses, "mass": mass,
                                               "metric": "gravity_resistance"})
        assert r.status_code == 200, r.text
        ranked[mass] = r.json()["results"]
    # the largest multiple of the weight held halves when the mass doubles; the order stays
    assert [x["index"] for x in ranked[0.3]] == [x["index"] for x in ranked[0.6]]
    for a, b in zip(ranked[0.3], ranked[0.6]):
        assert b["value"] == pytest.approx(a["value"] / 2, rel=1e-6)
    r = http.post("/v1/grasps/rank", json={"mesh_id": mustard, "grasps": poses, "mass": 0.3, "density": 800})
    assert r.status_code == 422 and "density" in r.text
