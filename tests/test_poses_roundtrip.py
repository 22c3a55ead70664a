"""One jaw pose everywhere, and tolerant unit vectors and rotations.

A synthesised grasp's ``pose`` goes back to /v1/grasps/rank and /v1/grasps/simulate as it
is (a real server on loopback, the YCB banana); a pose is ``matrix`` (4x4) or ``position``
+ ``quaternion_xyzw``, both agreeing when both are given; errors name the public fields.
Directions, quaternions and rotations within ``DEFAULTS.unit_tolerance`` of unit are
normalised (a rotation projected onto SO(3)); beyond, a 422 carrying the length found.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from _service_server import CUBE, assert_problem, http, server, upload  # noqa: F401
from graspq.api import pipeline as P
from graspq.api import schemas as S
from graspq.api import schemas_hand as SH
from graspq.batch.manifest import LineFailure, parse_line
from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS
from graspq.solvers.rotations import is_rotation, matrix_from_quaternion, rotation_angle

TOL = DEFAULTS.unit_tolerance
INTERNAL = ("RankContacts", "RankPose", "ParallelJawSpec", "PointContactsSpec", "parallel_jaw.", "point_contacts.")


@pytest.fixture(scope="module")
def banana(http):
    return upload(http, "ycb_banana.obj").json()["mesh_id"]


def _synthesize(http, mesh, pose_frame):
    r = http.post("/v1/grasps/synthesize", json={"mesh_id": mesh, "gripper": {"type": "parallel_jaw"},
                                                 "count": 3, "seed": 2, "pose_frame": pose_frame})
    assert r.status_code == 200, r.text
    grasps = r.json()["grasps"]
    assert grasps
    return grasps


@pytest.fixture(scope="module")
def synthesized(http, banana):
    return {frame: _synthesize(http, banana, frame) for frame in ("grasp_center", "hand")}


def _fields(r) -> list[str]:
    return [e["field"] for e in r.json()["errors"]]


# ------------------------------------------------------------------ the round trip

@pytest.mark.parametrize("frame", ["grasp_center", "hand"])
def test_synthesized_pose_ranks_unchanged(http, banana, synthesized, frame):
    """`.grasps[i].pose` posted as is to rank gives back every grasp, valid, with the value
    synthesis ranked it by, in either pose frame."""
    grasps = synthesized[frame]
    r = http.post("/v1/grasps/rank", json={"mesh_id": banana, "pose_frame": frame,
                                           "grasps": [g["pose"] for g in grasps]})
    assert r.status_code == 200, r.text
    res = sorted(r.json()["results"], key=lambda x: x["index"])
    assert [x["index"] for x in res] == list(range(len(grasps))) and all(x["valid"] for x in res)
    for g, x in zip(grasps, res):
        assert x["value"] == pytest.approx(g["value"], rel=1e-6, abs=1e-9)


def test_the_two_pose_forms_rank_alike(http, banana, synthesized):
    """matrix alone, position + quaternion_xyzw, and both: the same answers."""
    poses = [g["pose"] for g in synthesized["grasp_center"]]
    forms = {"all": poses,
             "matrix": [{"matrix": p["matrix"], "opening": p["opening"]} for p in poses],
             "quaternion": [{"position": p["position"], "quaternion_xyzw": p["quaternion_xyzw"],
                             "opening": p["opening"]} for p in poses]}
    values = {}
    for name, grasps in forms.items():
        r = http.post("/v1/grasps/rank", json={"mesh_id": banana, "grasps": grasps})
        assert r.status_code == 200, (name, r.text)
        values[name] = [x["value"] for x in sorted(r.json()["results"], key=lambda x: x["index"])]
    assert values["matrix"] == pytest.approx(values["all"]) and values["quaternion"] == pytest.approx(values["all"])


def test_synthesized_pose_simulates_unchanged(http, banana, synthesized):
    poses = [g["pose"] for g in synthesized["hand"][:1]]
    body = {"mesh_id": banana, "mass": 0.066, "pose_frame": "hand", "decomposition": {"method": "convex_hull"},
            "protocol": {"shake_axes": []}}
    r = http.post("/v1/grasps/simulate", json={**body, "grasps": poses})
    assert r.status_code == 200, r.text
    alone = http.post("/v1/grasps/simulate", json={**body, "grasps": [{"matrix": poses[0]["matrix"],
                                                                        "opening": poses[0]["opening"]}]})
    assert alone.status_code == 200, alone.text
    assert alone.json()["results"][0]["success"] == r.json()["results"][0]["success"]
    moved = {**poses[0], "position": (np.array(poses[0]["position"]) + [0, 0, 0.01]).tolist()}
    body = assert_problem(http.post("/v1/grasps/simulate", json={**body, "grasps": [moved]}), 422, "grasps[0].position")
    assert body["errors"][0]["reason"] == "conflict"


def test_a_batch_manifest_takes_the_same_pose(tmp_path, synthesized):
    pose = synthesized["grasp_center"][0]["pose"]
    line = {"mesh": "banana.obj", "grasps": [pose, {"matrix": pose["matrix"]}]}
    spec = parse_line(line, 1, tmp_path)
    assert not isinstance(spec, LineFailure), spec
    bad = parse_line({"mesh": "banana.obj", "grasps": [pose, {"opening": 0.05}]}, 2, tmp_path)
    assert isinstance(bad, LineFailure) and bad.field == "grasps[1].matrix" and "RankContacts" not in bad.message


# ------------------------------------------------------------------ pose rules and error names

def test_a_pose_given_twice_must_agree(http, banana, synthesized):
    pose = synthesized["grasp_center"][0]["pose"]
    moved = {**pose, "position": (np.array(pose["position"]) + [0.002, 0, 0]).tolist()}
    body = assert_problem(http.post("/v1/grasps/rank", json={"mesh_id": banana, "grasps": [moved]}), 422,
                          "grasps[0].position")
    e = body["errors"][0]
    assert e["reason"] == "conflict" and e["details"]["distance"] == pytest.approx(0.002)
    turned = {**pose, "quaternion_xyzw": [0, 0, 0, 1]}
    body = assert_problem(http.post("/v1/grasps/rank", json={"mesh_id": banana, "grasps": [turned]}), 422,
                          "grasps[0].matrix")
    assert body["errors"][0]["reason"] == "conflict" and body["errors"][0]["details"]["angle"] > 0.1
    # within the documented tolerances (rounded to 5 digits): accepted
    rounded = {**pose, "position": np.round(pose["position"], 5).tolist(),
               "quaternion_xyzw": np.round(pose["quaternion_xyzw"], 3).tolist()}
    r = http.post("/v1/grasps/rank", json={"mesh_id": banana, "grasps": [rounded]})
    assert r.status_code == 200, r.text


@pytest.mark.parametrize("grasp, field", [
    ({"opening": 0.05}, "grasps[0].matrix"),                                    # neither form
    ({"quaternion_xyzw": [0, 0, 0, 1]}, "grasps[0].position"),                 # a rotation without an origin
    ({"matrix": np.eye(3).tolist()}, "grasps[0].position"),                    # a 3x3 has no translation
    ({"matrix": np.eye(4).tolist(), "opening": -1}, "grasps[0].opening"),
    ({"matrix": np.eye(4).tolist(), "contact": []}, "grasps[0].contact"),
    ({"matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]}, "grasps[0].matrix"),  # not rigid
    ({"contacts": [{"position": [0, 0, 0], "normal": [0, 0, 2]}]}, "grasps[0].contacts[0].normal"),
    ({"contacts": [], "matrix": np.eye(4).tolist()}, "grasps[0].contacts"),
    (3, "grasps[0]"),
])
def test_pose_errors_name_public_fields(http, banana, grasp, field):
    r = http.post("/v1/grasps/rank", json={"mesh_id": banana, "grasps": [grasp]})
    assert_problem(r, 422, field)
    assert not any(name in f for f in _fields(r) for name in INTERNAL), r.text


def test_gripper_errors_name_public_fields(http, banana):
    r = http.post("/v1/grasps/synthesize", json={"mesh_id": banana, "gripper": {"type": "parallel_jaw", "grip_force": -1}})
    assert_problem(r, 422, "gripper.grip_force")
    r = http.post("/v1/grasps/synthesize", json={"mesh_id": banana, "gripper": {"type": "point_contacts", "count": 9}})
    assert_problem(r, 422, "gripper.count")
    assert_problem(http.post("/v1/grasps/synthesize", json={"mesh_id": banana, "gripper": {"type": "suction"}}),
                   422, "gripper")


# ------------------------------------------------------------------ normals, axes, quaternions, rotations

def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


directions = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1).map(_unit)
digits = st.sampled_from([3, 4])


@given(directions, digits)
def test_rounded_unit_vectors_are_normalised(n, k):
    """A unit vector rounded to 3 or 4 decimals is accepted and held normalised, as a
    contact normal, an environment normal, a joint axis and a principal direction."""
    v = np.round(n, k).tolist()
    c = S.Contact(position=[0, 0, 0], normal=v)
    assert abs(np.linalg.norm(c.normal) - 1) < 1e-12 and np.allclose(c.normal, _unit(v), atol=1e-15)
    assert np.allclose(S.EnvironmentContact(position=[0, 0, 0], normal=v).normal, c.normal, atol=0)
    assert abs(np.linalg.norm(SH.JointSpec(type="prismatic", axis=v).axis) - 1) < 1e-12
    assert abs(np.linalg.norm(SH.PrincipalCurvatureSpec(k1=1, k2=0, d1=v).d1) - 1) < 1e-12


@given(directions, st.floats(1.05, 50.0), st.sampled_from([-1.0, 1.0]))
def test_lengths_beyond_the_tolerance_are_refused_with_the_length(http, n, excess, sign):
    """A normal whose length is off by more than the tolerance: 422 on contacts[0].normal,
    its length in the error's details."""
    length = 1 + sign * excess * TOL
    r = http.post("/v1/quality", json={"contacts": [{"position": [0, 0, 0], "normal": (n * length).tolist()}]})
    body = assert_problem(r, 422, "contacts[0].normal")
    e = body["errors"][0]
    assert e["details"]["length"] == pytest.approx(length, rel=1e-12) and e["details"]["tolerance"] == TOL
    assert f"{length:.6g}" in e["message"]


def test_a_rounded_normal_is_answered_as_the_normalised_one(http):
    """The issue's normal [0.5, -0.866, 0] (length 0.99998): accepted, and the answer is the
    one for the normalised contact; the snapped echo is unit."""
    rounded = [{**c, "normal": [0.5, -0.866, 0]} if i == 2 else c for i, c in enumerate(CUBE)]
    exact = [{**c, "normal": (_unit([0.5, -0.866, 0])).tolist()} if i == 2 else c for i, c in enumerate(CUBE)]
    a, b = (http.post("/v1/quality", json={"contacts": cs, "metrics": ["epsilon_l1", "sigma_min"]}) for cs in (rounded, exact))
    assert a.status_code == b.status_code == 200, a.text
    assert a.json()["epsilon_l1"] == pytest.approx(b.json()["epsilon_l1"], rel=1e-12)
    assert a.json()["sigma_min"] == pytest.approx(b.json()["sigma_min"], rel=1e-12)


def test_rounded_rotations_are_projected_in_requests(http):
    """A motion state's rotation typed with 3 decimals is a rotation to /v1/forces; a scaled one is refused."""
    R = matrix_from_quaternion(_unit([0.1, 0.2, 0.3, 0.9]))
    body = {"contacts": CUBE, "body": {"mass": 1.0, "inertia": np.eye(3).tolist()}}
    r = http.post("/v1/forces", json={**body, "motion": {"rotation": np.round(R, 3).tolist()}})
    assert r.status_code == 200, r.text
    ok = http.post("/v1/forces", json={**body, "motion": {"rotation": R.tolist()}}).json()
    assert r.json()["results"][0]["external_wrench"] == pytest.approx(ok["results"][0]["external_wrench"], abs=1e-2)
    far = assert_problem(http.post("/v1/forces", json={**body, "motion": {"rotation": (1.01 * R).tolist()}}), 422,
                         "motion.rotation")
    assert far["errors"][0]["details"]["deviation"] == pytest.approx(0.01, rel=1e-6)


quaternions = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1).map(_unit)


@given(quaternions, digits)
def test_rounded_quaternions_and_matrices_are_normalised(q, k):
    """A pose's quaternion or rotation matrix rounded to 3 or 4 decimals: a proper rotation
    within the rounding of the exact one; a 4x4 hand pose (tip, object pose) likewise."""
    R = matrix_from_quaternion(q)
    pose = S.RankPose(position=[0, 0, 0], quaternion_xyzw=np.round(q, k).tolist())
    Rq = P.pose_rotation(pose, "grasps[0]")
    assert is_rotation(Rq) and rotation_angle(R.T @ Rq) < 4 * 10.0 ** -k
    Rm = P.rotation(np.round(R, 4).tolist(), "matrix")
    assert is_rotation(Rm) and rotation_angle(R.T @ Rm) < 1e-3
    T = np.eye(4)
    T[:3, :3] = np.round(R, 4)
    assert is_rotation(P.rigid_motion(T.tolist(), "hand.object_pose")[:3, :3])


@given(quaternions, st.floats(1.05, 50.0), st.sampled_from([-1.0, 1.0]))
def test_quaternions_beyond_the_tolerance_are_refused_with_the_length(q, excess, sign):
    length = 1 + sign * excess * TOL
    pose = S.RankPose(position=[0, 0, 0], quaternion_xyzw=(q * length).tolist())
    with pytest.raises(InvalidInput) as err:
        P.pose_matrix(pose, "grasps[4]")
    e = err.value
    assert (e.field, e.reason) == ("grasps[4].quaternion_xyzw", "not_unit")
    assert e.details["length"] == pytest.approx(length, rel=1e-12)
    with pytest.raises(InvalidInput) as err:
        P.rotation((matrix_from_quaternion(q) * length).tolist(), "motion.rotation")
    assert err.value.details["deviation"] == pytest.approx(abs(length - 1), rel=1e-6)


def test_the_tolerance_is_documented_where_the_fields_are():
    """The one tolerance (graspq.limits) is what the schema descriptions state."""
    schema = S.RankRequest.model_json_schema()
    assert f"{TOL:g}" in S.Contact.model_json_schema()["properties"]["normal"]["description"]
    assert f"{DEFAULTS.pose_position_tolerance:g} m" in schema["$defs"]["RankPose"]["description"]
    assert math.isclose(TOL, 1e-3)
