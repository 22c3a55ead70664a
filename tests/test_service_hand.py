"""POST /v1/hand/analyze and the joint torque limits of POST /v1/forces, against a real
server on loopback, checked against the core."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from _service_server import assert_problem, http, server  # noqa: F401
from test_hand import THETA, URS, urs_grasp

from graspq import solvers as S
from graspq.solvers import hand as H
from graspq.solvers.rolling_stiffness import rolling_contact_stiffness, sphere_curvature
from graspq.solvers.stiffness import grasp_stiffness

RHO = 0.03


def urs_request(theta=THETA):
    """The 3-URS hand of tests/test_hand.py as a request: joints, angles, tips, object pose."""
    grasp, fingers, g_so = urs_grasp(theta, torque_scale=RHO)
    R, L1, L2 = URS["radius"], URS["proximal"], URS["distal"]
    hand = []
    for i in range(3):
        a = 2 * np.pi * i / 3
        u, t = [np.cos(a), np.sin(a), 0.0], [-np.sin(a), np.cos(a), 0.0]
        base = (R * np.array(u)).tolist()
        knee = (R * np.array(u) + [0, 0, L1]).tolist()
        tip = np.eye(4)
        tip[:3, 3] = np.array(knee) - L2 * np.array(u)
        hand.append({"joints": [{"type": "revolute", "axis": [0, 0, 1], "point": base},
                                {"type": "revolute", "axis": t, "point": base},
                                {"type": "revolute", "axis": t, "point": knee}],
                     "joint_angles": list(theta[i]), "tip": tip.tolist()})
    contacts = [{"position": p.tolist(), "normal": n.tolist()}
                for p, n in zip(grasp.positions[0], grasp.normals[0])]
    body = {"contacts": contacts, "torque_scale": RHO, "friction": 0.5,
            "hand": {"fingers": hand, "object_pose": g_so.tolist()}}
    return body, grasp, fingers, g_so


def test_analyze_matches_the_core(http):
    body, grasp, fingers, g_so = urs_request()
    f = np.random.default_rng(1).normal(size=(3, 3))
    body["contact_forces"] = f.tolist()
    body["stiffness"] = {"contact": 1000.0, "joint": [2.0] * 9}
    r = http.post("/v1/hand/analyze", json=body)
    assert r.status_code == 200, r.text
    b = r.json()
    a = H.analyze_hand(grasp, fingers, g_so)
    np.testing.assert_allclose(b["hand_jacobian"], a.hand_jacobian, atol=1e-12)
    np.testing.assert_allclose(b["grasp_map"], a.grasp_map, atol=1e-12)
    assert b["manipulable"] is True and b["rank"] == 9
    assert b["internal_motions"] == [] and b["structural_forces"] == [] and b["unreachable_motions"] == []
    assert b["measures"]["sigma_min"] == pytest.approx(a.measures.sigma_min, rel=1e-9)
    assert b["measures"]["ellipsoid_volume"] == pytest.approx(a.measures.ellipsoid_volume, rel=1e-9)
    np.testing.assert_allclose(b["joint_torques"], a.hand_jacobian.T @ f.reshape(-1), atol=1e-12)
    K = grasp_stiffness(a.grasp_map, a.hand_jacobian, contact_stiffness=np.full(9, 1000.0),
                        joint_stiffness=np.full(9, 2.0)).K
    assert b["stiffness"]["status"] == "ok"
    np.testing.assert_allclose(b["stiffness"]["K"], K, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b["fingertips"], b["contacts_in_palm"], atol=1e-12)
    assert b["joints_per_finger"] == [3, 3, 3] and b["force_coordinates"] == [3, 3, 3]
    assert b["torque_scale"] == RHO


def _stiffness_K(http, body, **stiffness):
    body["stiffness"] = stiffness
    r = http.post("/v1/hand/analyze", json=body)
    assert r.status_code == 200, r.text
    b = r.json()
    assert b["stiffness"]["status"] == "ok"
    return b


def test_full_diagonal_stiffness_matrices_equal_the_lists(http):
    """K_c and K_q given as full diagonal matrices give exactly the K of the diagonals."""
    body, *_ = urs_request()
    kc = [1000.0 + 37.0 * i for i in range(9)]
    kq = [2.0 + 0.25 * i for i in range(9)]
    lists = _stiffness_K(http, body, contact=kc, joint=kq)["stiffness"]["K"]
    full = _stiffness_K(http, body, contact=np.diag(kc).tolist(), joint=np.diag(kq).tolist())["stiffness"]["K"]
    assert full == lists
    rigid = _stiffness_K(http, body, contact=np.diag(kc).tolist())["stiffness"]
    assert rigid["form"] == "rigid_joints" and rigid["K"] == _stiffness_K(http, body, contact=kc)["stiffness"]["K"]


def test_coupled_joint_stiffness_matches_the_core(http):
    """A tendon-like coupling between each finger's joints (a symmetric positive definite K_q with
    off-diagonal terms) and a coupled contact stiffness: the endpoint's K is grasp_stiffness of the
    G and J_h it returns, and differs from the answer with the diagonals alone."""
    body, *_ = urs_request()
    block = np.array([[2.0, 0.9, 0.4], [0.9, 1.5, 0.6], [0.4, 0.6, 1.0]])  # N m/rad, positive definite
    Kq = np.kron(np.eye(3), block)
    Kq[0, 3] = Kq[3, 0] = 0.3  # and the first joints of fingers 0 and 1
    Kc = np.kron(np.eye(3), np.array([[1000.0, 150.0, 0.0], [150.0, 800.0, 0.0], [0.0, 0.0, 2000.0]]))
    assert np.linalg.eigvalsh(Kq)[0] > 0
    b = _stiffness_K(http, body, contact=Kc.tolist(), joint=Kq.tolist())
    G, J = np.array(b["grasp_map"]), np.array(b["hand_jacobian"])
    core = grasp_stiffness(G, J, contact_stiffness=Kc, joint_stiffness=Kq)
    assert core.status == "ok" and b["stiffness"]["form"] == core.form
    K = np.array(b["stiffness"]["K"])
    np.testing.assert_allclose(K, core.K, rtol=1e-9, atol=1e-9 * np.abs(core.K).max())
    diag = np.array(_stiffness_K(http, body, contact=np.diag(Kc).tolist(), joint=np.diag(Kq).tolist())["stiffness"]["K"])
    assert np.abs(K - diag).max() > 1e-2 * np.abs(diag).max()
    joint_only = np.array(_stiffness_K(http, body, contact=np.diag(Kc).tolist(), joint=Kq.tolist())["stiffness"]["K"])
    core_joint = grasp_stiffness(G, J, contact_stiffness=np.diag(Kc), joint_stiffness=Kq).K
    np.testing.assert_allclose(joint_only, core_joint, rtol=1e-9, atol=1e-9 * np.abs(core_joint).max())
    assert np.abs(joint_only - diag).max() > 1e-2 * np.abs(diag).max()


_NOT_SYMMETRIC = np.eye(9) * 2.0
_NOT_SYMMETRIC[0, 1] = 0.5
_NOT_PD = np.eye(9) * 2.0
_NOT_PD[0, 1] = _NOT_PD[1, 0] = 3.0  # eigenvalues 2 +- 3


@pytest.mark.parametrize("stiffness, field, reason", [
    ({"contact": 1000.0, "joint": np.eye(3).tolist()}, "stiffness.joint", "wrong_shape"),
    ({"contact": np.eye(8).tolist()}, "stiffness.contact", "wrong_shape"),
    ({"contact": 1000.0, "joint": _NOT_SYMMETRIC.tolist()}, "stiffness.joint", "not_symmetric"),
    ({"contact": (1000.0 * _NOT_SYMMETRIC).tolist()}, "stiffness.contact", "not_symmetric"),
    ({"contact": 1000.0, "joint": _NOT_PD.tolist()}, "stiffness.joint", "not_positive_definite"),
    ({"contact": 1000.0, "joint": np.zeros((9, 9)).tolist()}, "stiffness.joint", "not_positive_definite"),
    ({"contact": (-1000.0 * np.eye(9)).tolist()}, "stiffness.contact", "not_positive_definite"),
    ({"contact": 1000.0, "joint": [[1.0] * 9] * 8 + [[1.0] * 8]}, "stiffness.joint", None),  # ragged
    ({"contact": 1000.0, "joint": [[1.0] * 8] * 9}, "stiffness.joint", None),  # 9 rows of 8
    ({"contact": [[1000.0]] * 9}, "stiffness.contact", None),  # 9 rows of 1
    ({"contact": 1000.0, "joint": (1e13 * np.eye(9)).tolist()}, "stiffness.joint", None),
    ({"contact": 1000.0, "joint": [[1.0] * 9] * 8 + [1.0]}, "stiffness.joint", None),  # a row that is a number
    ({"contact": "stiff"}, "stiffness.contact", None),
])
def test_bad_stiffness_matrices_are_a_422_naming_the_field(http, stiffness, field, reason):
    body, *_ = urs_request()
    body["stiffness"] = stiffness
    p = assert_problem(http.post("/v1/hand/analyze", json=body), 422, field)
    if reason is not None:
        assert reason in [e["reason"] for e in p["errors"] if e["field"] == field], p


def test_rolling_stiffness_matches_the_core(http):
    """Spherical fingertips (5 mm) on springs, preloaded by the contact forces, on a 3 cm sphere."""
    body, grasp, _, _ = urs_request(np.zeros((3, 3)))
    local = np.array([[0.0, -0.5, 2.0], [0.3, 0.1, 2.0], [-0.2, 0.4, 2.0]])
    body["contact_forces"] = local.tolist()
    kdp = [1000.0, 1200.0, 800.0, 0.1, 0.2, 0.3]
    body["stiffness"] = {"rolling": {"finger_stiffness": [kdp], "fingertip_radius": 0.005, "object_radius": 0.03}}
    r = http.post("/v1/hand/analyze", json=body)
    assert r.status_code == 200, r.text
    st = r.json()["stiffness"]
    assert "K" not in st and st["rolling"]["status"] == "ok"
    p, n = grasp.positions[0], grasp.normals[0]
    f = np.einsum("kab,kb->ka", grasp.frames[0], local)
    core = rolling_contact_stiffness(p, n, f, np.array([np.diag(kdp)] * 3), p - 0.005 * n,
                                     sphere_curvature(0.03, n), sphere_curvature(0.005, n), center=np.zeros(3))
    np.testing.assert_allclose(st["rolling"]["K"], core.K, rtol=1e-9, atol=1e-9)
    body["stiffness"]["rolling"]["finger_stiffness"] = [[1000.0, 1000.0, 1000.0, 0.0, 0.0, 0.0]]
    sing = http.post("/v1/hand/analyze", json=body).json()["stiffness"]["rolling"]
    assert sing["status"] == "singular_xi_dp" and "K" not in sing and "contact" in sing["message"]


def test_rolling_stiffness_per_contact_fingertips_and_curvatures(http):
    """Per-contact fingertip radii and object curvatures (a radius, principal curvatures, a 2x2
    form) against the core; curvatures equal to a sphere's give the object_radius answer."""
    body, grasp, _, _ = urs_request(np.zeros((3, 3)))
    local = np.array([[0.0, -0.5, 2.0], [0.3, 0.1, 2.0], [-0.2, 0.4, 2.0]])
    body["contact_forces"] = local.tolist()
    kdp = [[1000.0, 1200.0, 800.0, 0.1, 0.2, 0.3], [900.0, 900.0, 900.0, 0.2, 0.2, 0.2], [1e3] * 3 + [0.1] * 3]
    r_f = np.array([0.004, 0.005, 0.007])
    p, n, frames = grasp.positions[0], grasp.normals[0], grasp.frames[0]
    t1, t2 = frames[:, :, 0], frames[:, :, 1]
    d1 = np.array([np.cos(a) * u + np.sin(a) * v for a, u, v in zip((0.3, 1.1, -0.7), t1, t2)])
    F = [[40.0, 7.0], [7.0, -10.0]]
    curv = [{"radius": -0.08}, {"principal": {"k1": 60.0, "k2": 15.0, "d1": d1[1].tolist()}}, {"form": F}]

    def post(**rolling):
        body["stiffness"] = {"rolling": {"finger_stiffness": kdp, "fingertip_radius": r_f.tolist(), **rolling}}
        r = http.post("/v1/hand/analyze", json=body)
        assert r.status_code == 200, r.text
        return r.json()["stiffness"]["rolling"]

    got = post(object_curvature=curv)
    assert got["status"] == "ok"
    Ko = np.array([sphere_curvature(-0.08, n[0]),
                   60.0 * np.outer(d1[1], d1[1]) + 15.0 * np.outer(np.cross(n[1], d1[1]), np.cross(n[1], d1[1])),
                   frames[2][:, :2] @ np.array(F) @ frames[2][:, :2].T])
    f = np.einsum("kab,kb->ka", frames, local)
    core = rolling_contact_stiffness(p, n, f, np.array([np.diag(k) for k in kdp]), p - r_f[:, None] * n, Ko,
                                     sphere_curvature(r_f, n), center=np.zeros(3))
    np.testing.assert_allclose(got["K"], core.K, rtol=1e-9, atol=1e-9)
    c = got["object_curvatures"]
    assert [x["source"] for x in c] == ["radius", "principal", "form"]
    assert c[0]["k1"] == pytest.approx(-12.5) and c[0]["k2"] == pytest.approx(-12.5)
    assert (c[1]["k1"], c[1]["k2"]) == (pytest.approx(60.0), pytest.approx(15.0))
    np.testing.assert_allclose(abs(np.dot(c[1]["d1"], d1[1])), 1.0, atol=1e-12)
    np.testing.assert_allclose([c[2]["k1"], c[2]["k2"]], np.linalg.eigvalsh(F)[::-1], atol=1e-9)
    for x, ni in zip(c, n):  # d1, d2, n right-handed
        np.testing.assert_allclose(np.cross(x["d1"], x["d2"]), ni, atol=1e-12)
    assert "curvature_radius" not in got

    # a sphere's curvature, written three ways, is the object_radius answer
    sphere = post(object_radius=0.02)
    for curv in ([{"radius": 0.02}],
                 [{"principal": {"k1": 50.0, "k2": 50.0, "d1": d.tolist()}} for d in d1],
                 [{"form": [[50.0, 0.0], [0.0, 50.0]]}]):
        np.testing.assert_allclose(post(object_curvature=curv)["K"], sphere["K"], rtol=1e-12, atol=1e-9)
    assert [x["source"] for x in sphere["object_curvatures"]] == ["object_radius"] * 3
    assert sphere["K"] != got["K"]


def _upload_trimesh(http, mesh: trimesh.Trimesh) -> dict:
    r = http.post("/v1/meshes", params={"format": "ply", "units": "m"}, content=mesh.export(file_type="ply"),
                  headers={"content-type": "application/octet-stream"})
    assert r.status_code in (200, 201), r.text
    return r.json()


def _rolling_on_mesh(mesh_id, **rolling):
    """The three-finger hand's contacts (3 cm from the axis) snapped onto the mesh, preloaded by
    about 2 N each, with 5 mm fingertips."""
    body, *_ = urs_request(np.zeros((3, 3)))
    body.update(mesh_id=mesh_id, snap=True, center=[0.0, 0.0, 0.0],
                contact_forces=[[0.0, -0.5, 2.0], [0.3, 0.1, 2.0], [-0.2, 0.4, 2.0]],
                stiffness={"rolling": {"finger_stiffness": [[1000.0, 1200.0, 800.0, 0.1, 0.2, 0.3]],
                                       "fingertip_radius": 0.005, **rolling}})
    return body


def test_rolling_curvature_from_a_sphere_mesh(http):
    """A 2 cm icosphere (4 subdivisions): the mesh's curvatures give K_obj within a few % of
    object_radius = 0.02 and reproduce the curvature-dependent part of K_obj (what doubling the
    radius changes) within 10 %."""
    mesh_id = _upload_trimesh(http, trimesh.creation.icosphere(subdivisions=4, radius=0.02))["mesh_id"]

    def K(**rolling):
        r = http.post("/v1/hand/analyze", json=_rolling_on_mesh(mesh_id, **rolling))
        assert r.status_code == 200, r.text
        return r.json()["stiffness"]["rolling"]

    mesh, R, R2 = K(object_curvature=[{"mesh": True}]), K(object_radius=0.02), K(object_radius=0.04)
    assert mesh["status"] == "ok"
    k = np.array([[c["k1"], c["k2"]] for c in mesh["object_curvatures"]])
    np.testing.assert_allclose(k, 50.0, rtol=0.05)
    assert {c["source"] for c in mesh["object_curvatures"]} == {"mesh"}
    assert 0 < mesh["curvature_radius"] < 0.02
    Km, KR, K2 = (np.array(x["K"]) for x in (mesh, R, R2))
    norm = np.linalg.norm
    assert norm(Km - KR) <= 0.03 * norm(KR)
    assert norm(Km - KR) <= 0.1 * norm(K2 - KR)
    # a coarser ball over the same mesh stays close; the ball radius is reported
    wide = K(object_curvature=[{"mesh": True}], curvature_radius=0.008)
    assert wide["curvature_radius"] == 0.008
    assert norm(np.array(wide["K"]) - KR) <= 0.1 * norm(K2 - KR)


def _snapped(http, body) -> list[dict]:
    """The request's contacts after snapping, from POST /v1/grasp-map."""
    r = http.post("/v1/grasp-map", json={k: body[k] for k in ("contacts", "mesh_id", "snap", "center")})
    assert r.status_code == 200, r.text
    return r.json()["contacts"]


def test_rolling_curvature_from_a_cylinder_mesh_has_direction(http):
    """On a cylinder (2 cm, 64 sections, axis z) the mesh's curvature matches k1 = 1/r round the
    axis and k2 = 0 along it, given as principal curvatures or as a 2x2 form in the contact frame
    (also with a user tangent, on contacts already on the surface); the same curvatures turned by
    90 degrees give a clearly different K_obj."""
    mesh_id = _upload_trimesh(http, trimesh.creation.cylinder(radius=0.02, height=0.1, sections=64))["mesh_id"]

    def post(body):
        r = http.post("/v1/hand/analyze", json=body)
        assert r.status_code == 200, r.text
        return r.json()["stiffness"]["rolling"]

    base = _rolling_on_mesh(mesh_id)
    contacts = _snapped(http, base)
    n = np.array([c["normal"] for c in contacts])
    round_axis = np.cross(n, [0.0, 0.0, 1.0])   # unit: the snapped normals are horizontal
    mesh = post(_rolling_on_mesh(mesh_id, object_curvature=[{"mesh": True}]))
    ks = [(c["k1"], c["k2"]) for c in mesh["object_curvatures"]]
    np.testing.assert_allclose(ks, [(50.0, 0.0)] * 3, rtol=0.05, atol=0.5)
    for c, u in zip(mesh["object_curvatures"], round_axis):
        assert abs(np.dot(c["d1"], u)) == pytest.approx(1.0, abs=1e-3)

    def K(**rolling):
        got = post(_rolling_on_mesh(mesh_id, **rolling))
        assert got["status"] == "ok"
        return np.array(got["K"])

    Km = np.array(mesh["K"])
    right = K(object_curvature=[{"principal": {"k1": 50.0, "k2": 0.0, "d1": u.tolist()}} for u in round_axis])
    turned = K(object_curvature=[{"principal": {"k1": 50.0, "k2": 0.0, "d1": [0.0, 0.0, 1.0]}}])
    # the default contact frame here: t1 = z (the axis least aligned with a horizontal normal)
    form = K(object_curvature=[{"form": [[0.0, 0.0], [0.0, 50.0]]}])
    norm = np.linalg.norm
    np.testing.assert_allclose(form, right, rtol=1e-12, atol=1e-9)
    assert norm(turned - right) > 1e-3 * norm(right)
    assert norm(Km - right) <= 0.03 * norm(turned - right)

    # contacts already on the surface (no snap), with t1 round the axis: the form's k1 is along
    # t1 now, and the same world preload is written in the new frames
    body = _rolling_on_mesh(mesh_id, object_curvature=[{"form": [[50.0, 0.0], [0.0, 0.0]]}])
    R_old = S.contact_frames(n)
    R_new = S.contact_frames(n, round_axis)
    f = np.einsum("kab,kb->ka", R_old, np.array(body["contact_forces"]))
    body.update(snap=False, contacts=[{**c, "tangent": u.tolist()} for c, u in zip(contacts, round_axis)],
                contact_forces=np.einsum("kba,kb->ka", R_new, f).tolist())
    np.testing.assert_allclose(post(body)["K"], right, rtol=1e-9, atol=1e-9)
    body["stiffness"]["rolling"]["object_curvature"] = [{"mesh": True}]
    np.testing.assert_allclose(post(body)["K"], Km, rtol=1e-9, atol=1e-9)


def test_rolling_mesh_curvature_bad_input(http):
    """Mesh curvatures need the contacts on the surface with the surface's normals, and a ball
    radius no larger than the object."""
    mesh_id = _upload_trimesh(http, trimesh.creation.icosphere(subdivisions=3, radius=0.02))["mesh_id"]
    body = _rolling_on_mesh(mesh_id, object_curvature=[{"mesh": True}])
    body["snap"] = False  # the contacts are 1 cm off the 2 cm sphere
    assert_problem(http.post("/v1/hand/analyze", json=body), 422, "contacts[0].position")
    body = _rolling_on_mesh(mesh_id, object_curvature=[{"radius": 0.02}, {"mesh": True}, {"radius": 0.02}])
    contacts = _snapped(http, body)
    contacts[1]["normal"] = [0.0, 0.0, 1.0]  # on the surface, but not the surface's normal
    body.update(snap=False, contacts=contacts)
    assert_problem(http.post("/v1/hand/analyze", json=body), 422, "contacts[1].normal")
    body = _rolling_on_mesh(mesh_id, object_curvature=[{"mesh": True}], curvature_radius=0.5)
    assert_problem(http.post("/v1/hand/analyze", json=body), 422, "stiffness.rolling.curvature_radius")


def _rolling(**kw):
    """A mutation adding a rolling stiffness (preloaded) with these fields."""
    def mutate(b):
        b["contact_forces"] = [[0, 0, 1.0]] * 3
        b["stiffness"] = {"rolling": {"finger_stiffness": [[1.0] * 6], "fingertip_radius": 0.005, **kw}}
    return mutate


_D = [0.0, 0.0, 1.0]  # tangent at every contact of urs_request (horizontal normals)


@pytest.mark.parametrize("mutate, field", [
    (lambda b: b["hand"]["fingers"][0]["joints"][0].update(axis=[0, 0, 2]), "hand.fingers[0].joints[0].axis"),
    (lambda b: b["hand"]["fingers"][0]["joints"][1].pop("point"), "hand.fingers[0].joints[1].point"),
    (lambda b: b["hand"]["fingers"][1].update(joint_angles=[0.1]), "hand.fingers[1].joint_angles"),
    (lambda b: b["hand"]["fingers"].pop(), "hand.fingers"),
    (lambda b: b["hand"].update(contact_fingers=[0, 1]), "hand.contact_fingers"),
    (lambda b: b["hand"].update(contact_fingers=[0, 1, 5]), "hand.contact_fingers"),
    (lambda b: b["hand"]["fingers"][0].update(jacobian=[[0.0]] * 6), "hand.fingers[0].joints"),
    (lambda b: b["hand"]["fingers"].__setitem__(0, {"jacobian": [[0.0, 1.0]] * 5}), "hand.fingers[0].jacobian"),
    (lambda b: b["hand"]["fingers"].__setitem__(0, {"jacobian": [[0.0, 1.0]] * 5 + [[1.0]]}),
     "hand.fingers[0].jacobian"),
    (lambda b: b["hand"].update(object_pose=[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
     "hand.object_pose"),
    (lambda b: b["hand"]["fingers"][0].update(tip=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]]),
     "hand.fingers[0].tip"),
    (lambda b: b["hand"].update(object_pose=[[1, 0, 0, 0], [0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
     "hand.object_pose"),  # ragged rows
    (lambda b: b["hand"]["fingers"].extend([{"jacobian": [[0.0] * 32] * 6}] * 8), "hand.fingers"),  # 265 joints
    (lambda b: b.update(contact_forces=[[1.0, 0, 0]] * 2), "contact_forces"),
    (lambda b: b.update(contact_forces=[[1.0, 0, 0]] * 2 + [[1.0]]), "contact_forces[2]"),
    (lambda b: b.update(stiffness={"contact": [1.0] * 4}), "stiffness.contact"),
    (lambda b: b.update(stiffness={"contact": 1.0, "joint": -1.0}), "stiffness.joint"),
    (lambda b: b.update(stiffness={}), "stiffness.contact"),
    (lambda b: b.update(stiffness={"rolling": {"finger_stiffness": [[1.0] * 6], "fingertip_radius": 0.005,
                                               "object_radius": 0.03}}), "contact_forces"),
    (lambda b: b.update(contact_forces=[[0, 0, 1.0]] * 3,
                        stiffness={"rolling": {"finger_stiffness": [[1.0] * 5], "fingertip_radius": 0.005,
                                               "object_radius": 0.03}}), "stiffness.rolling.finger_stiffness"),
    (lambda b: b.update(contact_forces=[[0, 0, 1.0]] * 3,
                        stiffness={"rolling": {"finger_stiffness": [[1.0] * 6] * 2, "fingertip_radius": 0.005,
                                               "object_radius": 0.03}}), "stiffness.rolling.finger_stiffness"),
    (lambda b: b.update(dimension=2, contacts=[{"position": [0.05, y], "normal": [-1, 0]} for y in (0, 0.01, 0.02)]),
     "dimension"),
    (_rolling(object_curvature=[{"mesh": True}]), "mesh_id"),
    (_rolling(object_curvature=[{"radius": 0.02}] * 2), "stiffness.rolling.object_curvature"),
    (_rolling(fingertip_radius=[0.005] * 2, object_radius=0.02), "stiffness.rolling.fingertip_radius"),
    (_rolling(fingertip_radius=0.0, object_radius=0.02), "stiffness.rolling.fingertip_radius"),
    (_rolling(fingertip_radius=[0.005, -1.0, 0.005], object_radius=0.02), "stiffness.rolling.fingertip_radius"),
    (_rolling(), "stiffness.rolling.object_radius"),
    (_rolling(object_radius=0.02, object_curvature=[{"radius": 0.02}]), "stiffness.rolling.object_radius"),
    (_rolling(object_radius=0.0), "stiffness.rolling.object_radius"),
    (_rolling(object_curvature=[]), "stiffness.rolling.object_curvature"),
    (_rolling(object_curvature=[{}]), "stiffness.rolling.object_curvature[0].radius"),
    (_rolling(object_curvature=[{"radius": 0.02, "form": [[1.0, 0], [0, 1.0]]}]),
     "stiffness.rolling.object_curvature[0].radius"),
    (_rolling(object_curvature=[{"mesh": False}]), "stiffness.rolling.object_curvature[0].radius"),
    (_rolling(object_curvature=[{"radius": 1e-9}]), "stiffness.rolling.object_curvature[0].radius"),
    (_rolling(object_curvature=[{"form": [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 0]]}]),
     "stiffness.rolling.object_curvature[0].form"),
    (_rolling(object_curvature=[{"form": [[1.0, 0], [0]]}]), "stiffness.rolling.object_curvature[0].form"),
    (_rolling(object_curvature=[{"form": [[1.0, 2.0], [0, 1.0]]}]), "stiffness.rolling.object_curvature[0].form"),
    (_rolling(object_curvature=[{"form": [[1e7, 0], [0, 1.0]]}]), "stiffness.rolling.object_curvature[0].form"),
    (_rolling(object_curvature=[{"principal": {"k1": 50.0, "k2": 0.0, "d1": [0.0, 1.0]}}]),
     "stiffness.rolling.object_curvature[0].principal.d1"),
    (_rolling(object_curvature=[{"principal": {"k1": 50.0, "k2": 0.0, "d1": [0.0, 0.0, 2.0]}}]),
     "stiffness.rolling.object_curvature[0].principal.d1"),
    (_rolling(object_curvature=[{"principal": {"k1": 50.0, "d1": _D}}]),
     "stiffness.rolling.object_curvature[0].principal.k2"),
    (_rolling(object_curvature=[{"principal": {"k1": 1e7, "k2": 0.0, "d1": _D}}]),
     "stiffness.rolling.object_curvature[0].principal.k1"),
    (_rolling(object_curvature=[{"principal": {"k1": 50.0, "k2": 0.0, "d1": d}} for d in (_D, [1.0, 0, 0], _D)]),
     "stiffness.rolling.object_curvature[1].principal.d1"),  # not tangent at contact 1
    (_rolling(object_radius=0.02, curvature_radius=0.01), "stiffness.rolling.curvature_radius"),
    (lambda b: b.pop("hand"), "hand"),
    (lambda b: b["hand"]["fingers"][0].update(joint_angles=[1e300, 0, 0]), "hand.fingers[0].joint_angles"),
    (lambda b: b["hand"]["fingers"][0]["joints"][0].update(point=[1e308, 0, 0]), "hand.fingers[0].joints[0].point"),
    (lambda b: b["hand"]["fingers"].__setitem__(0, {"jacobian": [[1e308] * 3] * 6}), "hand.fingers[0].jacobian"),
    (lambda b: b.update(contact_forces=[[1e308] * 3] * 3), "contact_forces"),
    (lambda b: b.update(contacts=[{**c, "position": [1e8 * x for x in c["position"]]} for c in b["contacts"]]),
     "hand"),
])
def test_bad_input_is_a_422_naming_the_field(http, mutate, field):
    body, *_ = urs_request()
    mutate(body)
    r = http.post("/v1/hand/analyze", json=body)
    assert_problem(r, 422, field)


def test_forces_with_joint_torque_limits(http):
    body, grasp, fingers, g_so = urs_request()
    w = [0.0, 0.3, -2.0, 0.01, 0.0, 0.02]
    J = H.hand_jacobian(grasp, fingers, g_so)
    req = {k: body[k] for k in ("contacts", "torque_scale", "friction", "hand")}
    req["external_wrenches"] = [w]
    req["joint_torque_limits"] = [0.02] * 9
    r = http.post("/v1/forces", json=req)
    assert r.status_code == 200, r.text
    res = r.json()["results"][0]
    core = S.optimal_forces(grasp, w, hand_jacobian=J, torque_limits=np.full(9, 0.02))
    assert res["status"] == "infeasible" == core.status
    lim = res["torque_limit"]
    assert lim["cause"] == "torque_limits"
    assert lim["required_scaling"] == pytest.approx(core.torque_limit.required_scaling, rel=1e-6)
    assert any(lim["binding"])
    req["joint_torque_limits"] = [0.02 * lim["required_scaling"] * 1.01] * 9
    ok = http.post("/v1/forces", json=req).json()["results"][0]
    assert ok["status"] == "optimal"
    assert max(abs(x) for x in ok["joint_torques"]) <= 0.02 * lim["required_scaling"] * 1.01 * (1 + 1e-6)
    f = np.concatenate([c["contact_frame"] for c in ok["forces"]])
    np.testing.assert_allclose(ok["joint_torques"], J.T @ f, atol=1e-9)


def test_max_acceleration_keeps_the_joint_torque_limits(http):
    """motion + max_acceleration + joint_torque_limits: the largest acceleration is the core's
    max_load under the same torque limits, below the one without them."""
    from graspq.solvers.dynamics import (
        MotionState,
        RigidBody,
        acceleration_wrench_rate,
        dynamic_external_wrench,
    )
    from graspq.solvers.load_limit import max_load

    body, grasp, fingers, g_so = urs_request()
    J = H.hand_jacobian(grasp, fingers, g_so)
    inertia = np.diag([1e-4, 1e-4, 1e-4])
    req = {k: body[k] for k in ("contacts", "torque_scale", "friction", "hand")}
    req.update(body={"mass": 0.1, "inertia": inertia.tolist()}, motion={},
               max_acceleration={"direction": [0, 0, 1], "max_normal_force": 5.0},
               joint_torque_limits=[0.05] * 9)
    r = http.post("/v1/forces", json=req)
    assert r.status_code == 200, r.text
    got = r.json()["results"][0]["max_acceleration"]
    rb = RigidBody(0.1, inertia, np.zeros(3))
    c = grasp.center[0]
    w0 = dynamic_external_wrench(rb, MotionState(), c)
    w1 = acceleration_wrench_rate(rb, np.eye(3), [0, 0, 1.0], c)
    limited = max_load(grasp, w0, w1, 5.0, hand_jacobian=J, torque_limits=np.full(9, 0.05))
    free = max_load(grasp, w0, w1, 5.0)
    assert got["status"] == limited.status == free.status == "optimal"
    assert limited.value < free.value - 1e-3  # the limits bind
    assert got["value"] == pytest.approx(limited.value, rel=1e-6)


@pytest.mark.parametrize("mutate, field", [
    (lambda b: b.pop("joint_torque_limits"), "joint_torque_limits"),
    (lambda b: b.update(joint_torque_limits=[1.0] * 8), "joint_torque_limits"),
    (lambda b: b.update(joint_torque_limits=[1.0] * 8 + [0.0]), "joint_torque_limits"),
    (lambda b: b.update(joint_torque_limits=[1.0] * 8 + [1e300]), "joint_torque_limits"),
    (lambda b: b["hand"]["fingers"][2]["joints"][0].update(axis=[1, 1, 0]), "hand.fingers[2].joints[0].axis"),
])
def test_forces_torque_limit_bad_input(http, mutate, field):
    body, *_ = urs_request()
    req = {k: body[k] for k in ("contacts", "torque_scale", "hand")}
    req.update(external_wrenches=[[0, 0, -1.0, 0, 0, 0]], joint_torque_limits=[1.0] * 9)
    mutate(req)
    assert_problem(http.post("/v1/forces", json=req), 422, field)
