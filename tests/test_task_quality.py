"""Task-oriented quality: gravity resistance, the worst-direction disturbance and
perturbation closure (solvers/task_quality.py, solvers/perturbation_closure.py), checked
against closed forms, against each other (pyramids vs exact cones, LP vs facets), against
the cvxpy reference, and for what physics demands (no dependence on c or rho)."""

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.solvers import Task, gravity_resistance, make_grasp, max_disturbance, perturbation_closure
from graspq.solvers.task_quality import RESISTANCE_CAP

G0 = 9.81
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"


def squeeze(model="hard", mu=0.5, gamma=0.01, half=0.05, **kw):
    """Two fingers squeezing a box along x."""
    return make_grasp([[half, 0, 0], [-half, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]], friction=mu, model=model,
                      torsional_friction=gamma, **kw)


def random_grasps(n, k, seed, model="hard", mu=(0.3, 1.0)):
    """Contacts on a sphere of radius 5 cm with inward normals, a little off centre."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, k, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return make_grasp(0.05 * d + 0.005, -d, friction=rng.uniform(*mu, size=(n, k)), model=model,
                      torsional_friction=0.004, torque_scale=0.05)


# ------------------------------------------------------------------ closed forms

@pytest.mark.parametrize("mu", [0.2, 0.5, 1.3])
@pytest.mark.parametrize("cone", ["exact", "inscribed"])
@pytest.mark.parametrize("groups", [None, (0, 1)])
def test_two_opposed_fingers_hold_2_mu_F_against_tangential_gravity(mu, cone, groups):
    """Gravity along the jaws' faces: friction at both fingers, mu F each. (The -z axis is
    an edge of both pyramids, so the inscribed pyramid is exact here.)"""
    m, F = 0.7, 15.0
    r = gravity_resistance(squeeze(mu=mu), Task(m, (0.0, 0.0, 0.0), force_limit=F, groups=groups), cone=cone)
    assert r.status[0] == "optimal"
    assert r.value[0] == pytest.approx(2 * mu * F / (m * G0), rel=1e-7)
    assert r.normal_forces[0] == pytest.approx([F, F], rel=1e-7)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_gravity_along_the_closing_axis_is_carried_by_one_finger_alone(sign):
    m, F = 0.4, 12.0
    task = Task(m, (0.0, 0.0, 0.0), force_limit=F, groups=(0, 1), gravity=(sign * G0, 0.0, 0.0))
    for cone in ("exact", "inscribed", "circumscribed"):
        assert gravity_resistance(squeeze(mu=0.8), task, cone=cone).value[0] == pytest.approx(F / (m * G0), rel=1e-7)


@pytest.mark.parametrize("d", [0.0, 0.004, 0.02, 0.05])
def test_an_offset_centre_of_mass_makes_torsion_the_limit_of_soft_fingers(d):
    """The weight at a centre of mass d off the closing axis twists the grasp about it; only
    the soft fingers' torsion (gamma f_n each) resists: s = min(2 mu F, 2 gamma F / d) / (m g)."""
    m, F, mu, gamma = 0.5, 20.0, 0.5, 0.005
    expected = min(2 * mu * F, 2 * gamma * F / d if d else np.inf) / (m * G0)
    task = Task(m, (0.0, d, 0.0), force_limit=F, groups=(0, 1))
    for cone in ("exact", "inscribed"):
        r = gravity_resistance(squeeze("soft", mu, gamma, center=[0.01, -0.02, 0.0], torque_scale=0.05), task,
                               cone=cone)
        assert r.value[0] == pytest.approx(expected, rel=1e-7)


def patch_grasp(a, P=4, mu=0.5):
    """P hard points per jaw on a square of half side a around each jaw's centre."""
    corners = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])[:P] * a
    left = np.c_[np.full(P, 0.05), corners]
    right = np.c_[np.full(P, -0.05), corners]
    normals = np.r_[np.tile([-1.0, 0, 0], (P, 1)), np.tile([1.0, 0, 0], (P, 1))]
    return make_grasp(np.r_[left, right], normals, friction=mu), (0,) * P + (1,) * P


def test_patch_contacts_resist_torsion_more_the_wider_they_spread():
    m, F, d, mu = 0.5, 20.0, 0.03, 0.5
    values = []
    for a in (0.0, 0.002, 0.005, 0.01, 0.02, 0.05):
        g, groups = patch_grasp(a, mu=mu)
        values.append(gravity_resistance(g, Task(m, (0.0, d, 0.0), force_limit=F, groups=groups),
                                         cone="exact").value[0])
    assert values[0] == pytest.approx(0.0, abs=1e-9)  # point contacts: no torsion at all
    assert np.all(np.diff(values) > 0)
    # the jaw limit F is shared by the points of a jaw: never beyond the friction of 2 F
    assert values[-1] <= 2 * mu * F / (m * G0) * (1 + 1e-9)
    # limits per point instead of per jaw let each point press F: a stronger grasp
    g, _ = patch_grasp(0.01, mu=mu)
    per_point = gravity_resistance(g, Task(m, (0.0, d, 0.0), force_limit=F), cone="exact").value[0]
    assert per_point > values[3]


def test_an_unlimited_grip_is_capped_and_a_hopeless_grasp_is_zero():
    task = Task(1.0, (0.0, 0.0, 0.0))  # force_limit inf
    assert gravity_resistance(squeeze(), task).value[0] == RESISTANCE_CAP
    assert max_disturbance(squeeze("soft"), task).value[0] == pytest.approx(RESISTANCE_CAP)
    # frictionless fingers cannot carry a weight across the closing axis
    frictionless = squeeze(mu=0.0)
    assert gravity_resistance(frictionless, Task(1.0, (0.0, 0.0, 0.0), force_limit=10.0)).value[0] == 0.0
    assert max_disturbance(frictionless, Task(1.0, (0.0, 0.0, 0.0), force_limit=10.0)).value[0] == 0.0


# ------------------------------------------------------------------ cones and backends

def test_pyramids_bracket_the_exact_cone_and_converge_with_edges():
    g = random_grasps(6, 4, seed=1)
    task = Task(0.3, (0.004, -0.003, 0.002), force_limit=8.0)
    exact = gravity_resistance(g, task, cone="exact").value
    assert (exact > 0).sum() >= 3
    inner = [gravity_resistance(g, task, cone="inscribed", m=m).value for m in (4, 8, 16, 32, 64)]
    outer = [gravity_resistance(g, task, cone="circumscribed", m=m).value for m in (4, 8, 16, 32, 64)]
    for lo, hi in zip(inner, outer):
        assert np.all(lo <= exact * (1 + 1e-7) + 1e-9) and np.all(exact <= hi * (1 + 1e-7) + 1e-9)
    # inscribed pyramids are nested (the m edges are among the 2m): monotone; both converge
    assert np.all(np.diff(inner, axis=0) >= -1e-9)
    assert np.all(np.abs(outer[-1] - inner[-1]) <= np.abs(outer[0] - inner[0]) + 1e-12)
    assert np.allclose(inner[-1], exact, rtol=2e-3) and np.allclose(outer[-1], exact, rtol=2e-3)


@pytest.mark.parametrize("model", ["hard", "soft"])
def test_the_fast_paths_agree_with_the_cvxpy_reference(model):
    g = random_grasps(4, 3, seed=2, model=model)
    for groups, F in ((None, 6.0), ((0, 0, 1), (9.0, 5.0))):
        task = Task(0.25, (0.003, 0.0, -0.004), force_limit=F, groups=groups)
        for cone, fast in (("inscribed", "highs"), ("exact", "clarabel")):
            a = gravity_resistance(g, task, cone=cone, backend=fast).value
            b = gravity_resistance(g, task, cone=cone, backend="cvxpy").value
            assert np.allclose(a, b, rtol=1e-6, atol=1e-9), (cone, groups)
    task = Task(0.25, (0.003, 0.0, -0.004), force_limit=6.0)
    a = max_disturbance(g, task, backend="highs").value
    b = max_disturbance(g, task, backend="cvxpy", rtol=1e-9).value
    assert np.allclose(a, b, rtol=1e-6, atol=1e-9)


def test_a_batch_gives_what_each_grasp_gives_alone():
    g = random_grasps(5, 4, seed=3)
    task = Task(0.3, (0.0, 0.002, 0.001), force_limit=10.0, groups=(0, 0, 1, 1))
    batch = gravity_resistance(g, task).value
    single = [gravity_resistance(g.select(i), task).value[0] for i in range(5)]
    assert np.allclose(batch, single, rtol=1e-9, atol=1e-12)
    md = max_disturbance(g, task).value
    assert np.allclose(md, [max_disturbance(g.select(i), task).value[0] for i in range(5)], rtol=1e-9, atol=1e-12)


def test_physical_measures_do_not_depend_on_the_reference_point_or_torque_scale():
    base = random_grasps(4, 4, seed=4, model="soft")
    task = Task(0.3, (0.004, 0.0, -0.002), force_limit=7.0)
    contour = np.random.default_rng(0).normal(size=(40, 3)) * 0.06
    ref = (gravity_resistance(base, task).value, gravity_resistance(base, task, cone="exact").value,
           max_disturbance(base, task).value, perturbation_closure(base, contour))
    for center, rho in (([0.02, -0.01, 0.03], 0.05), ([0.0, 0.0, 0.0], 1.0), ([-0.1, 0.2, 0.0], 0.003)):
        g = make_grasp(base.positions, base.normals, friction=base.friction, torsional_friction=base.torsion,
                       model="soft", center=center, torque_scale=rho)
        got = (gravity_resistance(g, task).value, gravity_resistance(g, task, cone="exact").value,
               max_disturbance(g, task).value, perturbation_closure(g, contour))
        for a, b in zip(got, ref):
            assert np.allclose(a, b, rtol=1e-6, atol=1e-10)


# ------------------------------------------------------------------ the worst direction

def fibonacci_sphere(n):
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def test_max_disturbance_is_the_least_gravity_resistance_over_directions_in_the_plane():
    g = make_grasp([[0.05, 0.01], [-0.05, 0.0], [0.0, 0.04]], [[-1.0, 0], [1.0, 0], [0.0, -1.0]], friction=0.4)
    task = Task(0.2, (0.003, -0.002), force_limit=5.0)
    md = max_disturbance(g, task)
    assert md.converged[0] and md.value[0] > 0
    angles = np.linspace(0, 2 * np.pi, 1440, endpoint=False)
    along = np.array([gravity_resistance(g, Task(0.2, (0.003, -0.002), force_limit=5.0,
                                                 gravity=G0 * np.array([np.cos(a), np.sin(a)]))).value[0]
                      for a in angles])
    assert np.all(md.value[0] <= along * (1 + 1e-9))
    assert along.min() == pytest.approx(md.value[0], rel=1e-5)
    # along its own worst direction the resistance is the disturbance bound itself
    worst = Task(0.2, (0.003, -0.002), force_limit=5.0, gravity=G0 * md.direction[0])
    assert gravity_resistance(g, worst).value[0] == pytest.approx(md.value[0], rel=1e-7)


def test_max_disturbance_bounds_gravity_resistance_in_every_direction_in_space():
    g = random_grasps(1, 4, seed=6)
    task = Task(0.3, (0.002, 0.0, 0.0), force_limit=8.0, groups=(0, 0, 1, 1))
    md = max_disturbance(g, task)
    assert md.converged[0] and md.value[0] > 0
    along = np.array([gravity_resistance(g, Task(0.3, (0.002, 0.0, 0.0), force_limit=8.0, groups=(0, 0, 1, 1),
                                                 gravity=G0 * d)).value[0] for d in fibonacci_sphere(600)])
    assert np.all(md.value[0] <= along * (1 + 1e-9))
    assert along.min() == pytest.approx(md.value[0], rel=0.03)
    worst = Task(0.3, (0.002, 0.0, 0.0), force_limit=8.0, groups=(0, 0, 1, 1), gravity=G0 * md.direction[0])
    assert gravity_resistance(g, worst).value[0] == pytest.approx(md.value[0], rel=1e-7)


def test_exact_cone_disturbance_is_bracketed():
    g = squeeze("soft")
    task = Task(1.0, (0.0, 0.0, 0.0), force_limit=10.0, groups=(0, 1))
    r = max_disturbance(g, task, cone="exact", rtol=1e-3, max_iterations=400)
    inner = max_disturbance(g, task, cone="inscribed").value[0]
    assert inner <= r.value[0] <= r.upper[0]
    assert r.value[0] * G0 == pytest.approx(10 / np.sqrt(2), rel=2e-3)  # |f_t| <= 2 mu (F - |f_n|), mu = 0.5


# ------------------------------------------------------------------ perturbation closure

def rod(mu):
    """Fingers on the ends of a thin rod: the contour is the segment between them."""
    return make_grasp([[1.0, 0], [-1.0, 0]], [[-1.0, 0], [1.0, 0]], friction=mu), np.array([[1.0, 0], [-1.0, 0]])


def triangle(mu):
    """An equilateral triangle (circumradius 2) held at the middles of its sides."""
    a = np.deg2rad([90, 210, 330])
    V = 2 * np.stack([np.cos(a), np.sin(a)], 1)
    mid = (V + np.roll(V, -1, 0)) / 2
    return make_grasp(mid, -mid / np.linalg.norm(mid, axis=1, keepdims=True), friction=mu), V


def hexagon(mu):
    """A regular hexagon held off the middle of each side, alternately: form closed."""
    a = np.deg2rad(np.arange(6) * 60)
    V = np.stack([np.cos(a), np.sin(a)], 1)
    mid = (V + np.roll(V, -1, 0)) / 2
    P = mid + 0.3 * (np.roll(V, -1, 0) - V) * np.array([1, -1, 1, -1, 1, -1])[:, None]
    return make_grasp(P, -mid / np.linalg.norm(mid, axis=1, keepdims=True), friction=mu), V


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0, 3.0])
def test_perturbation_closure_of_known_planar_grasps(mu):
    g, V = rod(mu)
    assert perturbation_closure(g, V)[0] == pytest.approx(mu / ((1 + mu) * np.sqrt(mu ** 2 + 4)), rel=1e-9)
    g, V = triangle(mu)
    assert perturbation_closure(g, V)[0] == pytest.approx(mu / (2 * (1 + mu)), rel=1e-9)
    # a contour inside the contacts' hull adds no vertex: only the hull's vertices count
    inner = np.r_[V, 0.3 * V]
    assert perturbation_closure(g, inner)[0] == perturbation_closure(g, V)[0]


@pytest.mark.parametrize("mu", [0.05, 0.2, 0.5, 1.0, 2.0, 4.9])
def test_the_notes_bound_holds_on_the_planar_examples_within_its_range(mu):
    """0 < m < n mu / (1 + mu)^2 for the rod (n = 2, every mu: its closed form is below the
    bound as 3 mu^2 - 2 mu + 15 > 0) and for the triangle (n = 3, mu < 5)."""
    for case, n in ((rod, 2), (triangle, 3)):
        g, V = case(mu)
        m = perturbation_closure(g, V)[0]
        assert 0 < m < n * mu / (1 + mu) ** 2


def test_the_notes_bound_fails_for_much_friction_and_for_little():
    """n mu / (1 + mu)^2 tends to 0 for mu -> 0 and for mu -> oo; a grasp that holds with
    some friction holds with more, and a form-closed grasp needs none: m stays positive."""
    g, V = triangle(10.0)  # m = 10/22 = 0.4545 > 3 * 10 / 121 = 0.248
    assert perturbation_closure(g, V)[0] > 3 * 10.0 / 11 ** 2
    g, V = triangle(5.0)  # where the triangle meets the bound
    assert perturbation_closure(g, V)[0] == pytest.approx(3 * 5.0 / 36, rel=1e-9)
    g, V = hexagon(0.0)  # frictionless form closure: m = 0.3 > 0 = the bound
    assert perturbation_closure(g, V)[0] == pytest.approx(0.3, rel=1e-9)
    g, V = hexagon(0.01)
    assert perturbation_closure(g, V)[0] > 6 * 0.01 / 1.01 ** 2


@st.composite
def planar_grasps(draw):
    """2 to 6 contacts on the sides of a random convex polygon, inward side normals."""
    from scipy.spatial import ConvexHull

    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(draw(st.integers(3, 9)), 2))
    V = pts[ConvexHull(pts).vertices]
    n = draw(st.integers(2, 6))
    side = rng.integers(len(V), size=n)
    a, b = V[side], V[(side + 1) % len(V)]
    p = a + rng.uniform(0.02, 0.98, size=(n, 1)) * (b - a)
    normal = np.stack([-(b - a)[:, 1], (b - a)[:, 0]], 1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal *= np.sign(np.einsum("ij,ij->i", normal, V.mean(0) - p))[:, None]
    mu = draw(st.floats(0.0, 5.0))
    return make_grasp(p, normal, friction=mu), V, mu


@settings(max_examples=60, deadline=None)
@given(planar_grasps())
def test_perturbation_closure_lies_between_0_and_its_force_balance_bound(case):
    """|F| = |sum f_i| <= sum sqrt(1 + mu^2) f_n,i, so m <= sqrt(1 + mu^2) / (1 + mu) <= 1;
    m > 0 exactly for force-closed grasps."""
    g, V, mu = case
    m = perturbation_closure(g, V)[0]
    assert 0.0 <= m <= np.sqrt(1 + mu ** 2) / (1 + mu) + 1e-12
    closed = bool(solvers.force_closure_linear(g).closed)
    assert (m > 1e-9) == closed or abs(m) < 1e-6


def test_the_facet_formula_agrees_with_slice_radii_and_the_reference():
    g, V = hexagon(0.2)
    qhull = perturbation_closure(g, V)
    assert perturbation_closure(g, V, backend="highs") == pytest.approx(qhull, rel=1e-7)
    assert perturbation_closure(g, V, backend="cvxpy") == pytest.approx(qhull, rel=1e-6)
    g3 = random_grasps(2, 4, seed=8, model="soft")
    contour = fibonacci_sphere(30) * 0.06
    assert np.allclose(perturbation_closure(g3, contour, backend="highs"), perturbation_closure(g3, contour),
                       rtol=1e-6, atol=1e-12)


# ------------------------------------------------------------------ the registry and a real mesh

@lru_cache(maxsize=None)
def cracker_box():
    from graspq.meshes.loading import load_mesh

    return load_mesh(SHARED / "ycb_cracker_box.obj")


def test_the_task_metrics_on_a_real_mesh_through_the_registry():
    from graspq.meshes.gripper import ParallelJawGripper
    from graspq.meshes.jaw_check import check_jaw_grasps
    from graspq.meshes.metrics import Evaluation
    from graspq.meshes.parallel_jaw import antipodal_lines, with_approaches
    from graspq.meshes.ranking import candidate_task, evaluate
    from graspq.meshes.task_measures import TASK_METRICS, task_measures

    lm = cracker_box()
    gripper = ParallelJawGripper()
    lines = antipodal_lines(lm.mesh, gripper, samples=40, seed=3)
    poses = with_approaches(lines.take(np.arange(min(len(lines), 6))), 4)
    check = check_jaw_grasps(lm.mesh, poses, gripper)
    ok = check.valid
    assert ok.sum() >= 3
    c = check.contacts
    d = lm.grasp_defaults()
    task = candidate_task(Task(0.411, tuple(lm.center_of_mass)), gripper, c.jaw, check.patches.settle[ok])
    values = task_measures(c.positions[ok], c.normals[ok], task, lm.mesh.vertices, model="hard", **d)
    assert set(values) == set(TASK_METRICS) == {"gravity_resistance", "max_disturbance", "perturbation_closure"}
    for name, v in values.items():
        assert v.shape == (ok.sum(),) and np.all(np.isfinite(v)) and np.all(v >= 0), name
    assert np.all(values["max_disturbance"] <= values["gravity_resistance"] * (1 + 1e-9))
    g = make_grasp(c.positions[ok], c.normals[ok], friction=0.5, model="hard", **d)
    assert np.array_equal(values["gravity_resistance"], gravity_resistance(g, task, m=8).value)
    # ranking computes the same through the registry, for the valid poses (invalid: None)
    ev = evaluate(lm.mesh, poses, ["gravity_resistance"], d["center"], d["torque_scale"], gripper=gripper,
                  robust=None, task=Task(0.411, tuple(lm.center_of_mass)))
    assert np.allclose(np.array(ev.values["gravity_resistance"][ok], float), values["gravity_resistance"])
    assert all(v is None for v in ev.values["gravity_resistance"][~ok])
    # a metric that needs the task, or the contour, names what is missing
    with pytest.raises(InvalidInput, match="need a task"):
        Evaluation(["gravity_resistance"], g).value("gravity_resistance")
    with pytest.raises(InvalidInput, match="contour"):
        Evaluation(["perturbation_closure"], g, task=task).value("perturbation_closure")


def test_a_task_is_checked():
    with pytest.raises(InvalidInput, match="positive"):
        Task(0.0, (0.0, 0.0, 0.0))
    with pytest.raises(InvalidInput, match="gravity"):
        Task(1.0, (0.0, 0.0, 0.0), gravity=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidInput, match="center_of_mass"):
        gravity_resistance(squeeze(), Task(1.0, (0.0, 0.0)))
    with pytest.raises(InvalidInput, match="groups"):
        gravity_resistance(squeeze(), Task(1.0, (0.0, 0.0, 0.0), force_limit=1.0, groups=(0, 1, 2)))
    with pytest.raises(InvalidInput, match="force_limit"):
        gravity_resistance(squeeze(), Task(1.0, (0.0, 0.0, 0.0), force_limit=(1.0, 2.0, 3.0)))
    with pytest.raises(InvalidInput, match="force_limit"):
        gravity_resistance(squeeze(), Task(1.0, (0.0, 0.0, 0.0), force_limit=-1.0))
