"""Closure, rank and margins do not depend on the torque reference c or the torque scale rho.

Moving c or changing rho maps every wrench by one invertible matrix, so force and form
closure, the rank of G (and of the wrench sets), the closure margins and the number of
internal forces are the same for every c in the allowed range (+-1e7 m per coordinate)
and every rho (1e-6 to 1e6 m). epsilon does depend on c and rho, by definition; about a
far c it is checked against the full hull of the wrenches about the contacts' centroid,
mapped through the exact frame change. The HTTP answers are checked end to end.
"""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial import ConvexHull

from graspq import solvers
from graspq.service.app import create_app
from graspq.service.settings import Settings

from conftest import grasp_specs

# the README's four contacts on a 10 cm cube
CUBE_P = [[0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0.01], [0, -0.05, -0.01]]
CUBE_N = [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]]
CUBE = [{"position": p, "normal": n} for p, n in zip(CUBE_P, CUBE_N)]
FAR = [[1e3, 0, 0], [1e4, 0, 0], [1e5, 0, 0], [1e7, 0, 0], [-1e7, 0, 0], [0, 1e7, 0], [0, 0, -1e7],
       [1e7, -1e7, 1e7], [-3.3e6, 7.1e6, -1e7]]
MAX_COORD = 1e7
RHO_RANGE = (1e-6, 1e6)


def closure_answers(grasp) -> dict:
    """Every frame-invariant answer of one grasp."""
    exact = solvers.force_closure_exact(grasp)
    linear = solvers.force_closure_linear(grasp)
    form = solvers.form_closure(grasp)
    return {"exact": (bool(exact.closed), int(exact.rank), float(exact.margin)),
            "linear": (bool(linear.closed), int(linear.rank), float(linear.margin)),
            "form": (bool(form.closed), int(form.rank), float(form.margin)),
            "rank_G": int(solvers.grasp_rank(grasp)),
            "internal": solvers.internal_force_basis(grasp).shape[1]}


def assert_same(a: dict, b: dict) -> None:
    for key in ("exact", "linear", "form"):
        assert a[key][:2] == b[key][:2], key
    assert a["exact"][2] == pytest.approx(b["exact"][2], rel=1e-6, abs=1e-7)
    assert a["linear"][2] == pytest.approx(b["linear"][2], rel=1e-7, abs=1e-9)
    assert a["form"][2] == pytest.approx(b["form"][2], rel=1e-7, abs=1e-9)
    assert a["rank_G"] == b["rank_G"] and a["internal"] == b["internal"]


# ------------------------------------------------------- the README's cube, c far away

@pytest.mark.parametrize("center", FAR)
def test_the_readme_cube_is_closed_about_any_center(center):
    near = closure_answers(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5))
    far = closure_answers(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=center))
    assert near["exact"][:2] == (True, 6) and near["linear"][:2] == (True, 6)
    assert_same(far, near)


@pytest.mark.parametrize("rho", [1e-6, 1e-3, 1e3, 1e6])
def test_the_readme_cube_is_closed_with_any_torque_scale(rho):
    near = closure_answers(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5))
    for center in ([0, 0, 0], [1e7, 0, 0]):
        assert_same(closure_answers(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=center,
                                                       torque_scale=rho)), near)


def test_the_cvxpy_references_agree_about_a_far_center():
    g = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=[1e7, -1e7, 1e7])
    ref = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5)
    for test in (solvers.force_closure_exact, solvers.force_closure_linear):
        r, r0 = test(g, backend="cvxpy"), test(ref, backend="cvxpy")
        assert bool(r.closed) and int(r.rank) == 6
        assert float(r.margin) == pytest.approx(float(r0.margin), rel=1e-5)


def test_a_certificate_about_a_far_center_is_one():
    """Two contacts pushing along one line are not closed; the certificate, mapped back to
    c, is still a wrench no contact force can produce a negative component along."""
    g = solvers.make_grasp([[0.05, 0, 0], [-0.05, 0, 0]], [[-1, 0, 0], [1, 0, 0]], friction=0.5,
                           center=[1e7, 2e6, -1e7])
    r = solvers.force_closure_linear(g)
    assert not r.closed and int(r.rank) == 5
    W = solvers.primitive_wrenches(g)
    d = r.certificate
    assert np.linalg.norm(d) == pytest.approx(1.0)
    assert (d @ W).min() >= -1e-9 * np.abs(W).max()


# ------------------------------------------------------- every c in range, every rho

far_centers = st.floats(-MAX_COORD, MAX_COORD, allow_nan=False)
log_rho = st.floats(np.log10(RHO_RANGE[0]), np.log10(RHO_RANGE[1]))


@settings(max_examples=40, deadline=None)
@given(spec=grasp_specs(k_min=2, k_max=5, kinds=("sphere", "box", "free")),
       center=hnp.arrays(np.float64, 3, elements=far_centers), exponent=log_rho)
def test_closure_rank_and_margins_do_not_move_with_the_frame(spec, center, exponent):
    near = closure_answers(spec.build())
    # a margin within solver accuracy of a closure tolerance can go either way in any frame
    assume(not (1e-10 < near["linear"][2] < 1e-6) and not (1e-8 < near["exact"][2] < 1e-5)
           and not (1e-10 < near["form"][2] < 1e-6))
    far = closure_answers(spec.build(center=center[:spec.dim], torque_scale=10.0 ** exponent))
    assert_same(far, near)


# ------------------------------------------------------- epsilon about a far c

def epsilon_by_frame_change(grasp, m: int = 8) -> float:
    """epsilon_l1 about the grasp's own c and rho from the full hull of its wrenches about
    the contacts' centroid c0 with rho0 their largest distance from it.

    W = M W0 with M = [[I, 0], [L, (rho0 / rho) I]] (L the torque-from-force block of
    moving c0 to c), so the facet u0 . x <= h0 of conv(W0) is (M^-T u0) . x <= h0 of
    conv(W); M^-T u0 is solved block by block (no cancellation) and the offset divided
    by its norm."""
    c, rho = grasp.center[0], float(grasp.torque_scale[0])
    p = grasp.positions[0]
    c0 = p.mean(axis=0)
    rho0 = float(np.linalg.norm(p - c0, axis=1).max())
    g0 = solvers.make_grasp(p, grasp.normals[0], friction=grasp.friction[0], center=c0, torque_scale=rho0)
    W0 = solvers.primitive_wrenches(g0, m)
    eq = ConvexHull(W0.T).equations
    u0, h0 = eq[:, :-1], -eq[:, -1]
    a = c0 - c
    nf = grasp.dim
    if nf == 3:
        L = solvers.skew(a) / rho
    else:
        L = np.array([[-a[1], a[0]]]) / rho
    v_tau = u0[:, nf:] * (rho / rho0)
    v_f = u0[:, :nf] - v_tau @ L
    return float((h0 / np.linalg.norm(np.hstack([v_f, v_tau]), axis=1)).min())


@pytest.mark.parametrize("center", FAR + [[0, 0, 0], [0.3, -0.2, 0.1]])
def test_epsilon_about_a_far_center_is_the_transformed_one(center):
    g = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=center)
    eps = float(solvers.epsilon_l1(g))
    assert eps > 0
    assert eps == pytest.approx(epsilon_by_frame_change(g), rel=1e-9)


def test_epsilon_about_a_far_center_falls_as_one_over_the_distance():
    """Far away, the weakest direction is a torque about c: epsilon |c| tends to a constant."""
    e = [float(solvers.epsilon_l1(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=[x, 0, 0]))) * x
         for x in (1e5, 1e6, 1e7)]
    assert e[1] == pytest.approx(e[0], rel=1e-5) and e[2] == pytest.approx(e[1], rel=1e-6)


@settings(max_examples=25, deadline=None)
@given(spec=grasp_specs(k_min=3, k_max=5, kinds=("sphere", "box"), models="hard"),
       center=hnp.arrays(np.float64, 3, elements=far_centers), exponent=log_rho)
def test_epsilon_matches_the_frame_change_everywhere(spec, center, exponent):
    near = solvers.make_grasp(spec.positions, spec.normals, friction=spec.friction)
    assume(float(solvers.epsilon_l1(near)) > 1e-6)
    g = solvers.make_grasp(spec.positions, spec.normals, friction=spec.friction, center=center[:spec.dim],
                           torque_scale=10.0 ** exponent)
    assert float(solvers.epsilon_l1(g)) == pytest.approx(epsilon_by_frame_change(g), rel=1e-7)


def test_volume_and_linf_epsilon_about_a_far_center():
    """The hull's volume is invariant under moving c (a shear); the L-infinity epsilon is
    positive wherever the L1 one is."""
    near = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5)
    far = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=[-1e7, 1e7, 0])
    v0 = float(solvers.wrench_space_quality(near, volume=True).volume_l1)
    v1 = float(solvers.wrench_space_quality(far, volume=True).volume_l1)
    assert v1 == pytest.approx(v0, rel=1e-9)
    assert float(solvers.epsilon_linf(far)) >= float(solvers.epsilon_l1(far)) > 0


# ------------------------------------------------------- over HTTP

@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(create_app(Settings(data_dir=str(tmp_path_factory.mktemp("frame") / "data")))) as c:
        yield c


@pytest.mark.parametrize("center", [[1e4, 0, 0], [1e7, 0, 0], [-1e7, 1e7, -1e7]])
def test_quality_over_http_about_a_far_center(client, center):
    metrics = ["force_closure", "force_closure_linearized", "epsilon_l1"]
    near = client.post("/v1/quality", json={"contacts": CUBE, "friction": 0.5, "metrics": metrics}).json()
    r = client.post("/v1/quality", json={"contacts": CUBE, "friction": 0.5, "metrics": metrics,
                                         "center": center})
    assert r.status_code == 200, r.text
    b = r.json()
    assert b["center"] == center
    for name in ("force_closure", "force_closure_linearized"):
        assert b[name]["closed"] is True and b[name]["rank"] == 6
        assert b[name]["margin"] == pytest.approx(near[name]["margin"], rel=1e-6)
    g = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=center)
    assert b["epsilon_l1"] == pytest.approx(epsilon_by_frame_change(g), rel=1e-9)
    G = client.post("/v1/grasp-map", json={"contacts": CUBE, "center": center}).json()
    assert G["rank"] == 6


def cube_obj(offset: float, half: float = 0.05) -> bytes:
    """A cube of side 2 half centred at x = offset: its centre of mass, the torque
    reference of rank and of quality with its mesh_id, is far from contacts near the origin
    (contact sets need not touch the mesh)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = [f"v {x + offset:.17g} {y:.17g} {z:.17g}" for x, y, z in corners]
    lines += [f"f {a + 1} {b + 1} {c + 1}\nf {a + 1} {c + 1} {d + 1}" for a, b, c, d in quads]
    return ("\n".join(lines) + "\n").encode()


@pytest.mark.parametrize("offset", [1e4, 1e6])
def test_rank_over_http_with_the_center_far_from_the_contacts(client, offset):
    up = client.post("/v1/meshes?format=obj&units=m", content=cube_obj(offset))
    assert up.status_code in (200, 201), up.text
    mesh = up.json()["mesh_id"]
    sets = [{"contacts": CUBE}, {"contacts": [{"position": [0.05, 0, 0], "normal": [-1, 0, 0]},
                                              {"position": [-0.05, 0, 0], "normal": [1, 0, 0]},
                                              {"position": [0, 0.05, 0], "normal": [0, -1, 0]},
                                              {"position": [0, -0.05, 0], "normal": [0, 1, 0]}]}]
    r = client.post("/v1/grasps/rank", json={"mesh_id": mesh, "grasps": sets, "metric": "epsilon_l1"})
    assert r.status_code == 200, r.text
    res = {x["index"]: x for x in r.json()["results"]}
    q = client.post("/v1/quality", json={"contacts": CUBE, "mesh_id": mesh,
                                         "metrics": ["force_closure", "epsilon_l1"]}).json()
    assert q["force_closure"]["closed"] is True and q["force_closure"]["rank"] == 6
    assert q["center"][0] == pytest.approx(offset)
    g = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=q["center"], torque_scale=q["torque_scale"])
    assert q["epsilon_l1"] == pytest.approx(epsilon_by_frame_change(g), rel=1e-9)
    assert res[0]["value"] == pytest.approx(q["epsilon_l1"], rel=1e-9)
    assert res[1]["value"] > 0  # the symmetric cube grasp is closed too


# ------------------------------------------------------- loads: the same load about any c

@pytest.mark.parametrize("center", FAR)
@pytest.mark.parametrize("objective", ["min_normal_sum", "min_max_normal", "min_norm"])
def test_the_same_load_about_a_far_center_takes_the_same_forces(center, objective):
    """1 kg held against gravity through the origin: written about c, the wrench gains the
    torque (0 - c) x f; the forces that hold it and the objective do not change."""
    f = np.array([0.0, 0.0, -9.81])
    near = solvers.optimal_forces(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5), np.r_[f, 0, 0, 0],
                                  objective=objective)
    w = np.r_[f, np.cross(-np.asarray(center, float), f)]
    far = solvers.optimal_forces(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=center), w,
                                 objective=objective)
    assert near.status == far.status == "optimal"
    assert far.objective_value == pytest.approx(near.objective_value, rel=1e-6)
    G0 = solvers.grasp_map(solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5))
    np.testing.assert_allclose(G0 @ far.contact_forces, -np.r_[f, 0, 0, 0], atol=1e-6)  # they hold it
    if objective == "min_norm":  # the one objective with a unique optimum
        np.testing.assert_allclose(far.contact_forces, near.contact_forces, atol=1e-6)
    np.testing.assert_allclose(far.particular + far.internal, far.contact_forces, atol=1e-9)


def test_an_impossible_load_about_a_far_center_is_still_impossible_with_a_certificate():
    """Two opposing contacts cannot resist a torque about the line through them."""
    P, N = [[0.05, 0, 0], [-0.05, 0, 0]], [[-1, 0, 0], [1, 0, 0]]
    center = np.array([1e7, 0, 0])
    tau = np.array([1.0, 0, 0])  # about the x axis through the contacts: no contact force gives it
    w = np.r_[0.0, 0.0, 0.0, tau]
    r = solvers.optimal_forces(solvers.make_grasp(P, N, friction=0.5, model="hard", center=center), w)
    assert r.status == "infeasible"
    assert r.certificate is not None and r.certificate @ w > 0


# ------------------------------------------------------- the physical task measures

@pytest.mark.parametrize("center", FAR)
def test_task_measures_and_perturbation_closure_about_a_far_center(center):
    """Gravity resistance, the worst disturbance and perturbation closure are physical:
    the same numbers about any c."""
    from graspq.solvers.task_quality import Task, gravity_resistance, max_disturbance

    task = Task(1.0, (0.0, 0.0, 0.0), force_limit=20.0)
    near = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5)
    far = solvers.make_grasp(CUBE_P, CUBE_N, friction=0.5, center=center, torque_scale=3e-3)
    assert float(gravity_resistance(far, task).value[0]) == pytest.approx(
        float(gravity_resistance(near, task).value[0]), rel=1e-9)
    assert float(max_disturbance(far, task).value[0]) == pytest.approx(
        float(max_disturbance(near, task).value[0]), rel=1e-7)
    p0 = float(solvers.perturbation_closure(near, CUBE_P)[0])
    assert p0 > 0 and float(solvers.perturbation_closure(far, CUBE_P)[0]) == pytest.approx(p0, rel=1e-9)
