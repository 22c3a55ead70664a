"""POST /v1/forces with motion, trajectory, environment and max_acceleration,
against the real server, checked against the core."""

from __future__ import annotations

import numpy as np
import pytest

from graspq import solvers
from _service_server import CUBE, MESHES, assert_problem, http, server  # noqa: F401
from graspq.solvers.dynamics import MotionState, RigidBody, acceleration_wrench_rate, dynamic_external_wrench
from graspq.solvers.load_limit import max_load

RHO = 0.0866
G0 = 9.81
INERTIA = [[2e-3, 0, 0], [0, 3e-3, 0], [0, 0, 4e-3]]
BODY = {"mass": 1.2, "inertia": INERTIA}
TABLE = [{"position": [x, y, -0.05], "normal": [0, 0, 1]} for x in (-0.05, 0.05) for y in (-0.05, 0.05)]
PUSHERS = [{"position": [-0.05, 0.03, 0.02], "normal": [1, 0, 0], "model": "frictionless"},
           {"position": [-0.05, -0.03, 0.02], "normal": [1, 0, 0], "model": "frictionless"}]


def core_grasp():
    p = np.array([c["position"] for c in CUBE], float)
    n = np.array([c["normal"] for c in CUBE], float)
    return solvers.make_grasp(p, n, friction=0.5, model="hard", center=[0, 0, 0], torque_scale=RHO)


def post(http, **req):
    r = http.post("/v1/forces", json={"contacts": CUBE, "torque_scale": RHO, **req})
    assert r.status_code == 200, r.text
    return r.json()


def test_holding_still_reproduces_the_static_request(http):
    moving = post(http, body=BODY, motion={})
    static = post(http, external_wrenches=[[0, 0, -1.2 * G0, 0, 0, 0]])
    a, b = moving["results"][0], static["results"][0]
    assert a["status"] == b["status"] == "optimal"
    assert a["external_wrench"] == pytest.approx([0, 0, -1.2 * G0, 0, 0, 0], abs=1e-15)
    for key in ("forces", "objective_value", "internal_part", "manipulating_part", "internal_coordinates"):
        assert a[key] == b[key], key
    assert moving["body"] == {"mass": 1.2, "center_of_mass": [0, 0, 0], "inertia": INERTIA, "approximate": False}
    assert "body" not in static


def test_trajectory_gives_one_result_per_state_and_vertical_acceleration_scales_the_load(http):
    states = [{}, {"linear_acceleration": [0, 0, 3.0]}, {"angular_velocity": [0, 0, 10.0]},
              {"angular_velocity": [5.0, 0, 5.0]}]
    res = post(http, body=BODY, trajectory=states)["results"]
    assert len(res) == 4 and all(r["status"] == "optimal" for r in res)
    w = np.array([r["external_wrench"] for r in res])
    np.testing.assert_allclose(w[1], [0, 0, -1.2 * (G0 + 3.0), 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(w[2], w[0], atol=1e-15)  # about a principal axis: no torque
    # omega x I omega = (5, 0, 5) x (0.01, 0, 0.02) = (0, -0.05, 0); the contacts must supply it
    np.testing.assert_allclose(w[3], [0, 0, -1.2 * G0, 0, 0.05, 0], atol=1e-12)
    assert res[1]["objective_value"] == pytest.approx(res[0]["objective_value"] * (G0 + 3) / G0, rel=1e-6)
    core = solvers.optimal_forces(core_grasp(), w[3])
    assert res[3]["objective_value"] == pytest.approx(core.objective_value, rel=1e-12)


def test_the_decomposition_is_reported_and_sums_back(http):
    b = post(http, body=BODY, motion={"linear_acceleration": [3.0, 0, 0], "angular_velocity": [1, 2, 3]})
    r = b["results"][0]
    S = np.array(b["internal_basis"])
    f = np.concatenate([c["contact_frame"] for c in r["forces"]])
    assert S.shape == (12, 6)
    np.testing.assert_allclose(np.array(r["manipulating_part"]) + r["internal_part"], f, atol=1e-9)
    np.testing.assert_allclose(S @ r["internal_coordinates"], r["internal_part"], atol=1e-9)
    G = solvers.grasp_map(core_grasp())
    np.testing.assert_allclose(G @ np.array(r["internal_part"]), 0.0, atol=1e-7)
    np.testing.assert_allclose(S.T @ S, np.eye(6), atol=1e-12)
    np.testing.assert_allclose(r["hand_wrench"], -np.array(r["external_wrench"]), atol=1e-7)


def test_box_on_a_table_pushed_sideways(http):
    req = {"contacts": PUSHERS, "torque_scale": 0.1, "environment": TABLE,
           "body": {"mass": 2.0, "inertia": INERTIA}, "motion": {"linear_acceleration": [1.0, 0, 0]}}
    r = http.post("/v1/forces", json=req)
    assert r.status_code == 200, r.text
    b = r.json()
    res = b["results"][0]
    assert res["status"] == "optimal"
    sigma = np.array(res["constraint_forces"])
    assert sigma.min() >= -1e-9 and sigma.sum() == pytest.approx(2.0 * G0, rel=1e-8)
    assert sum(c["contact_frame"][0] for c in res["forces"]) == pytest.approx(2.0, rel=1e-8)
    J_f = np.array(b["constraint_jacobian"])
    np.testing.assert_allclose(J_f[:, :3], [t["normal"] for t in TABLE])
    np.testing.assert_allclose(J_f[:, 3:] * 0.1, np.cross([t["position"] for t in TABLE], [0, 0, 1]), atol=1e-15)
    J_p = np.array(b["allowed_motions"])
    assert J_p.shape == (3, 6)
    np.testing.assert_allclose(J_p @ J_f.T, 0.0, atol=1e-14)
    np.testing.assert_allclose(np.array(res["force_controlled_wrench"]) + res["position_controlled_wrench"],
                               res["hand_wrench"], atol=1e-12)
    np.testing.assert_allclose(np.array(res["environment_wrench"])[:3], [0, 0, 2.0 * G0], atol=1e-7)


def test_max_acceleration_matches_the_core(http):
    b = post(http, body=BODY, trajectory=[{}, {"linear_acceleration": [0, 0, 2.0]}],
             max_acceleration={"direction": [1.0, 1.0, 0], "max_normal_force": 30.0})
    body = RigidBody(1.2, INERTIA, np.zeros(3))
    for state, r in zip([MotionState(), MotionState(linear_acceleration=[0, 0, 2.0])], b["results"]):
        lim = r["max_acceleration"]
        core = max_load(core_grasp(), dynamic_external_wrench(body, state, np.zeros(3)),
                        acceleration_wrench_rate(body, np.eye(3), [1.0, 1.0, 0], np.zeros(3)), 30.0)
        assert lim["status"] == core.status == "optimal"
        assert lim["value"] == pytest.approx(core.value, rel=1e-12) and lim["value"] > 1.0
        assert lim["max_normal_force"] == 30.0 and max(lim["normal_forces"]) <= 30.0 + 1e-7
        assert lim["total_acceleration"] == pytest.approx(lim["value"], rel=1e-12)  # a0 is orthogonal to d
    sideways = post(http, body=BODY, motion={"linear_acceleration": [3.0, 0, 0]},
                    max_acceleration={"direction": [2.0, 0, 0], "max_normal_force": 30.0})["results"][0]
    still = post(http, body=BODY, motion={}, max_acceleration={"direction": [1.0, 0, 0], "max_normal_force": 30.0})
    lim, lim0 = sideways["max_acceleration"], still["results"][0]["max_acceleration"]
    assert lim["total_acceleration"] == pytest.approx(lim["value"] + 3.0, rel=1e-12)
    assert lim["total_acceleration"] == pytest.approx(lim0["value"], rel=1e-6)  # the same limit, counted from 0
    assert b["results"][1]["max_acceleration"]["value"] < b["results"][0]["max_acceleration"]["value"]
    # the request's max_normal_force is the default bound
    c = post(http, body=BODY, motion={}, max_normal_force=30.0, max_acceleration={"direction": [1.0, 1.0, 0]})
    assert c["results"][0]["max_acceleration"]["value"] == pytest.approx(b["results"][0]["max_acceleration"]["value"],
                                                                         rel=1e-12)


def test_mass_properties_from_an_uploaded_mesh(http):
    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    up = http.post("/v1/meshes", params={"format": "stl", "units": "m", "scale": 0.1}, content=data,
                   headers={"content-type": "application/octet-stream"})
    assert up.status_code in (200, 201), up.text
    mesh_id = up.json()["mesh_id"]
    com = np.array(http.get(f"/v1/meshes/{mesh_id}").json()["center_of_mass"])
    contacts = [{"position": (com + 0.05 * np.array(c["position"]) / 0.05).tolist(), "normal": c["normal"]}
                for c in CUBE[:2]] + [{"position": (com + [0, 0.05, 0.01]).tolist(), "normal": [0, -1, 0]},
                                      {"position": (com + [0, -0.05, -0.01]).tolist(), "normal": [0, 1, 0]}]
    r = http.post("/v1/forces", json={"contacts": contacts, "mesh_id": mesh_id, "body": {"density": 1000.0},
                                      "motion": {"angular_velocity": [3.0, 4.0, 0]}})
    assert r.status_code == 200, r.text
    b = r.json()
    assert b["body"]["mass"] == pytest.approx(1.0, rel=1e-6)  # 10 cm cube of water
    np.testing.assert_allclose(np.diag(b["body"]["inertia"]), np.full(3, 1.0 * 0.02 / 12), rtol=1e-6)
    np.testing.assert_allclose(b["center"], com)
    # a cube's inertia is isotropic: no gyroscopic torque about any axis
    np.testing.assert_allclose(b["results"][0]["external_wrench"], [0, 0, -G0, 0, 0, 0], atol=1e-6)
    assert b["results"][0]["status"] == "optimal"
    r = http.post("/v1/forces", json={"contacts": contacts, "mesh_id": mesh_id, "body": {"mass": 0.5},
                                      "motion": {}})
    assert r.status_code == 200 and r.json()["body"]["mass"] == 0.5


@pytest.mark.parametrize("req, field", [
    ({}, "external_wrenches"),
    ({"external_wrenches": [[0, 0, -9.81, 0, 0, 0]], "motion": {}, "body": BODY}, "motion"),
    ({"motion": {}, "trajectory": [{}], "body": BODY}, "trajectory"),
    ({"motion": {}}, "body"),
    ({"motion": {}, "body": {"mass": 1.0, "density": 2.0}}, "body.mass"),
    ({"motion": {}, "body": {"density": 2.0}}, "body.density"),
    ({"motion": {}, "body": {"mass": 1.0}}, "body.inertia"),
    ({"motion": {}, "body": {"mass": 1.0, "inertia": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}}, "body.inertia"),
    ({"motion": {"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, "body": BODY}, "motion.rotation"),
    ({"trajectory": [{}, {"rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}], "body": BODY}, "trajectory[1].rotation"),
    ({"motion": {"linear_acceleration": [1, 2]}, "body": BODY}, "motion.linear_acceleration"),
    ({"motion": {"rotation": [[1, 0, 0], [0, 1], [0, 0, 1]]}, "body": BODY}, "motion.rotation"),  # ragged
    ({"trajectory": [{"rotation": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0]]}], "body": BODY},
     "trajectory[0].rotation"),
    ({"motion": {"angular_velocity": [1e200, 0, 1e200]}, "body": BODY}, "motion"),  # omega x I omega overflows
    ({"trajectory": [{}, {"gravity": [0, 0, -1e308]}], "body": {"mass": 1e6, "inertia": INERTIA}}, "trajectory"),
    ({"motion": {}, "body": BODY, "max_acceleration": {"direction": [1, 0, 0]}}, "max_acceleration.max_normal_force"),
    ({"motion": {}, "body": BODY, "max_acceleration": {"direction": [0, 0, 0], "max_normal_force": 5}},
     "max_acceleration.direction"),
    ({"external_wrenches": [[0, 0, -9.81, 0, 0, 0]], "max_acceleration": {"direction": [1, 0, 0],
                                                                          "max_normal_force": 5}}, "max_acceleration"),
    ({"external_wrenches": [[0, 0, -9.81, 0, 0, 0]], "environment": [{"position": [0, 0], "normal": [0, 1]}]},
     "environment[0].position"),
    ({"external_wrenches": [[0, 0, -9.81, 0, 0, 0]], "environment": [{"position": [0, 0, 0], "normal": [0, 0, 2]}]},
     "environment[0].normal"),
])
def test_bad_requests_are_problems_naming_the_field(http, req, field):
    body = assert_problem(http.post("/v1/forces", json={"contacts": CUBE, **req}), 422, field)
    assert body["errors"]


def test_motion_needs_3d_contacts(http):
    planar = [{"position": [1, 0], "normal": [-1, 0]}, {"position": [-1, 0], "normal": [1, 0]}]
    assert_problem(http.post("/v1/forces", json={"contacts": planar, "motion": {}, "body": BODY}), 422, "motion")


def test_new_fields_are_documented_in_openapi(http):
    schemas = http.get("/openapi.json").json()["components"]["schemas"]
    for name in ("BodySpec", "MotionStateSpec", "EnvironmentContact", "MaxAccelerationSpec",
                 "MaxAccelerationResult", "BodyUsed"):
        for field, prop in schemas[name]["properties"].items():
            assert prop.get("description"), (name, field)
    request = schemas["ForcesRequest"]["properties"]
    for field in ("body", "motion", "trajectory", "environment", "max_acceleration"):
        assert request[field].get("description") and request[field].get("examples"), field
    for field in ("mass", "density", "inertia", "center_of_mass"):
        assert schemas["BodySpec"]["properties"][field].get("examples"), field
    result = schemas["ForceResultModel"]["properties"]
    for field in ("manipulating_part", "internal_coordinates", "constraint_forces", "force_controlled_wrench",
                  "position_controlled_wrench", "hand_wrench", "max_acceleration", "external_wrench"):
        assert result[field].get("description"), field
    for field in ("internal_basis", "constraint_jacobian", "allowed_motions", "body"):
        assert schemas["ForcesResponse"]["properties"][field].get("description"), field
