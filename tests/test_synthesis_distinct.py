"""Synthesis returns distinct grasps (non-maximum suppression in contact and pose space),
over HTTP as a planner calls it, on the banana, the mug and the teapot; and a synthesis
answer carries what reproduces its numbers."""

from __future__ import annotations

import numpy as np
import pytest

from graspq.limits import DEFAULTS
from graspq.meshes.distinct import hausdorff

from _service_server import http, server, upload  # noqa: F401

MESHES = ["ycb_banana.obj", "ycb_mug.obj", "trimesh_teapot.stl"]
UNITS = {"trimesh_teapot.stl": "mm"}  # the Utah teapot, 63 mm long: in metres no gripper holds it


@pytest.fixture(scope="module")
def mesh_ids(http):
    return {name: upload(http, name, units=UNITS.get(name, "m")).json()["mesh_id"] for name in MESHES}


def patch_centroids(grasps):
    return np.array([[p["centroid"] for p in g["patches"]] for g in grasps])


def synthesize(http, mesh_id, **body):
    r = http.post("/v1/grasps/synthesize", json={"mesh_id": mesh_id, "gripper": {"type": "parallel_jaw"},
                                                 "quality_metrics": ["epsilon_l1"], **body})
    assert r.status_code == 200, r.text
    return r.json()


@pytest.mark.parametrize("name", MESHES)
@pytest.mark.parametrize("count", [5, 10])
def test_synthesised_grasps_are_distinct_contact_pairs(http, mesh_ids, name, count):
    b = synthesize(http, mesh_ids[name], count=count)
    grasps = b["grasps"]
    assert len(grasps) == count
    C = patch_centroids(grasps)
    d = hausdorff(C[:, None], C[None, :])[~np.eye(count, dtype=bool)]
    assert d.min() >= DEFAULTS.separation_distance  # no two share their contacts
    assert b["separation"] == {"distance": DEFAULTS.separation_distance, "approach_angle": np.pi}
    # still best first by the ranking metric
    values = [g["value"] for g in grasps]
    assert values == sorted(values, reverse=True)


def test_separation_is_tunable_and_approaches_can_separate(http, mesh_ids):
    mug = mesh_ids["ycb_mug.obj"]
    wide = synthesize(http, mug, count=5, separation={"distance": 0.03})
    C = patch_centroids(wide["grasps"])
    assert hausdorff(C[:, None], C[None, :])[~np.eye(len(C), dtype=bool)].min() >= 0.03
    # with the approach able to separate, one contact pair may come back from other sides,
    # never two approaches closer than the angle
    sides = synthesize(http, mug, count=10, separation={"approach_angle": np.pi / 4})["grasps"]
    C = patch_centroids(sides)
    Z = np.array([np.array(g["pose"]["matrix"])[:3, 2] for g in sides])
    same = hausdorff(C[:, None], C[None, :]) < DEFAULTS.separation_distance
    close = Z @ Z.T > np.cos(np.pi / 4) + 1e-12
    assert not (same & close)[~np.eye(len(C), dtype=bool)].any()
    off = synthesize(http, mug, count=5, separation={"distance": 0})  # suppression off: duplicates allowed
    assert len(off["grasps"]) == 5
    for bad, why in (({"distance": -0.01}, "distance"), ({"approach_angle": 4.0}, "approach_angle")):
        r = http.post("/v1/grasps/synthesize", json={"mesh_id": mug, "gripper": {"type": "parallel_jaw"},
                                                     "separation": bad})
        assert r.status_code == 422 and why in r.text


def test_point_contact_sets_are_distinct(http, mesh_ids):
    b = synthesize(http, mesh_ids["ycb_banana.obj"], count=4, gripper={"type": "point_contacts", "count": 3})
    P = np.array([[c["position"] for c in g["contacts"]] for g in b["grasps"]])
    assert len(P) == 4
    assert hausdorff(P[:, None], P[None, :])[~np.eye(4, dtype=bool)].min() >= DEFAULTS.separation_distance


def test_a_synthesis_answer_carries_what_reproduces_its_epsilon(http, mesh_ids):
    """The contacts with the answer's center, torque_scale and cone_edges give the same
    epsilon from POST /v1/quality without the mesh; without them (c at the origin, rho 1)
    it differs, which is why the answer carries them."""
    b = synthesize(http, mesh_ids["ycb_banana.obj"], count=2, cone_edges=6)
    assert b["cone_edges"] == 6
    for g in b["grasps"]:
        body = {"contacts": g["contacts"], "metrics": ["epsilon_l1"]}
        same = http.post("/v1/quality", json={**body, "center": b["center"], "torque_scale": b["torque_scale"],
                                              "cone_edges": b["cone_edges"]})
        assert same.status_code == 200, same.text
        assert same.json()["epsilon_l1"] == pytest.approx(g["quality"]["epsilon_l1"], rel=1e-9)
        bare = http.post("/v1/quality", json=body).json()
        assert bare["epsilon_l1"] != pytest.approx(g["quality"]["epsilon_l1"], rel=1e-3)
