"""Grasp synthesis on real meshes: closed, on the surface, inward, collision-free, repeatable."""

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from graspq.meshes.metrics import DEFAULT_METRIC, Task
import trimesh

from graspq import solvers
from graspq.meshes.gripper import CollisionChecker, ParallelJawGripper, grasp_frame, quaternion_xyzw
from graspq.meshes.loading import load_mesh
from graspq.meshes.parallel_jaw import JawGrasps, sample_antipodal
from graspq.meshes.distinct import Separation, hausdorff
from graspq.meshes.patches import jaw_patches
from graspq.meshes.robust import Perturbation, robust_jaw_quality
from graspq.meshes.surface import cast_rays
from graspq.meshes.synthesis import synthesize_parallel_jaw, synthesize_point_contacts

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"
OBJECTS = ["ycb_cracker_box.obj", "ycb_tomato_soup_can.obj", "ycb_mug.obj", "ycb_power_drill.obj"]
QUICK = Perturbation(samples=5)


@lru_cache(maxsize=None)
def loaded(name):
    return load_mesh(SHARED / name)


@lru_cache(maxsize=None)
def synthesis(name, seed=0):
    lm = loaded(name)
    d = lm.grasp_defaults()
    return synthesize_parallel_jaw(lm.mesh, d["center"], d["torque_scale"], count=10, robust=QUICK,
                                   seed=seed)


def boxes_collide(mesh, gripper, pose, opening):
    """Independent check: trimesh's collision manager on box meshes."""
    manager = trimesh.collision.CollisionManager()
    manager.add_object("object", mesh)
    return any(manager.in_collision_single(part, transform=pose) for part in gripper.meshes(opening))


@pytest.mark.parametrize("name", OBJECTS)
def test_parallel_jaw_synthesis_on_real_meshes(name):
    lm = loaded(name)
    mesh = lm.mesh
    r = synthesis(name)
    assert len(r.grasps) >= 5
    N = r.contacts.normals.reshape(-1, 3)
    # each patch's contacts carry its pressure at its lever arms (meshes/patches.py): they
    # are centred on the patch's centroid and stay within the pad (a patch in two pieces,
    # as on a rim, puts them between the pieces, off the surface)
    gripper = ParallelJawGripper()
    for j in (0, 1):
        on_jaw = r.contacts.positions[:, r.contacts.jaw == j]
        assert np.allclose(on_jaw.mean(axis=1), r.patches.centroid[:, j], atol=1e-9)
        spread = np.linalg.norm(on_jaw - r.patches.centroid[:, j, None], axis=2)
        assert spread.max() <= np.hypot(gripper.pad_width, gripper.pad_height) / 2 + 1e-9
    # unit normals pointing into the object: the way each jaw pushes
    assert np.allclose(np.linalg.norm(N, axis=1), 1.0)
    push = np.where(r.contacts.jaw == 0, 1.0, -1.0)[None, :, None] * r.grasps.axis[:, None]
    assert (np.einsum("nkj,nkj->nk", r.contacts.normals, push) > 0).all()
    # force closed as the patches' hard contacts, and epsilon as reported
    d = lm.grasp_defaults()
    g = solvers.make_grasp(r.contacts.positions, r.contacts.normals, friction=r.friction, model=r.model, **d)
    assert r.model == "hard" and solvers.force_closure_exact(g).closed.all()
    assert np.allclose(solvers.epsilon_l1(g), r.epsilon_l1)
    assert all(reason is None for reason in r.reason) and (r.patches.area > 0).all()
    # the jaws close along the axis onto these contacts
    left, right = r.contacts.jaw == 0, r.contacts.jaw == 1
    gap = r.contacts.positions[:, right].mean(axis=1) - r.contacts.positions[:, left].mean(axis=1)
    assert (np.einsum("ij,ij->i", gap, r.grasps.axis) > 0).all()
    # no collision, checked independently of the FCL box primitives used in synthesis
    gripper = ParallelJawGripper()
    for pose, w in zip(r.grasps.poses(), r.grasps.opening):
        assert not boxes_collide(mesh, gripper, pose, w)
    # ranked best first by the default metric, with the robust statistics of those grasps
    assert r.metric == DEFAULT_METRIC and np.all(np.diff(r.task_values[DEFAULT_METRIC]) <= 1e-15)
    assert r.robust is not None and len(r.robust.mean_epsilon) == len(r.grasps)


@pytest.mark.parametrize("name", OBJECTS[:2])
def test_synthesis_is_identical_for_the_same_seed(name):
    a = synthesis(name, 0)
    lm = loaded(name)
    d = lm.grasp_defaults()
    b = synthesize_parallel_jaw(lm.mesh, d["center"], d["torque_scale"], count=10, robust=QUICK, seed=0)
    assert np.array_equal(a.grasps.center, b.grasps.center)
    assert np.array_equal(a.grasps.approach, b.grasps.approach)
    assert np.array_equal(a.robust.mean_epsilon, b.robust.mean_epsilon)
    c = synthesize_parallel_jaw(lm.mesh, d["center"], d["torque_scale"], count=10, robust=QUICK, seed=1)
    assert not np.array_equal(a.grasps.center, c.grasps.center)


def test_jaw_patches_on_a_box():
    box = trimesh.creation.box(extents=[0.04, 0.06, 0.1])
    g = JawGrasps(np.array([[0.0, 0.01, 0.02]]), np.array([[1.0, 0, 0]]), np.array([0.08]),
                  np.array([[0.0, 0, 1.0]]))
    p = jaw_patches(box, g, ParallelJawGripper())
    assert p.found.all() and not p.starts_inside.any()
    assert np.allclose(p.centroid[0], [[-0.02, 0.01, 0.02], [0.02, 0.01, 0.02]])
    assert np.allclose(p.touch[0], [0.02, 0.02])
    assert np.allclose(np.nanmean(p.normals[0], axis=1), [[1.0, 0, 0], [-1.0, 0, 0]])
    # jaws opened less than the box is wide start inside it and touch nothing
    narrow = JawGrasps(g.center, g.axis, np.array([0.03]), g.approach)
    q = jaw_patches(box, narrow, ParallelJawGripper())
    assert not q.found.any() and q.starts_inside.all()


def test_gripper_geometry_pose_and_quaternion():
    gripper = ParallelJawGripper()
    assert gripper.max_opening == 0.08
    box = trimesh.creation.box(extents=[0.04, 0.04, 0.04])
    checker = CollisionChecker(box, gripper)
    R = grasp_frame(np.array([1.0, 0, 0]), np.array([0, 0, -1.0]))
    pose = np.eye(4)
    pose[:3, :3] = R
    # jaws open 80 mm around a 40 mm cube: free; 30 mm: the fingers cut into it
    assert not checker.collides(pose[None], [0.08])[0]
    assert checker.collides(pose[None], [0.03])[0]
    # pushed 5 cm further along the approach, the fingers pass beside the cube but the
    # palm (44 to 104 mm behind the grasp centre) reaches it
    deep = pose.copy()
    deep[:3, 3] = [0, 0, -0.05]
    assert checker.collides(deep[None], [0.08])[0]
    assert not boxes_collide(box, gripper, pose, 0.08) and boxes_collide(box, gripper, deep, 0.08)
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = rng.normal(size=3), rng.normal(size=3)
        R = grasp_frame(a, b)
        assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1)
        q = quaternion_xyzw(R)
        x, y, z, w = q
        back = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.allclose(back, R) and w >= 0


def test_antipodal_sampling_is_deterministic_and_antipodal():
    lm = loaded("ycb_cracker_box.obj")
    gripper = ParallelJawGripper()
    a = sample_antipodal(lm.mesh, gripper, 0.5, samples=150, seed=3)
    b = sample_antipodal(lm.mesh, gripper, 0.5, samples=150, seed=3)
    assert len(a) > 0 and np.array_equal(a.center, b.center) and np.array_equal(a.approach, b.approach)
    # where the closing line meets the surface, from the left jaw's start along the axis
    hits = cast_rays(lm.mesh, a.center - a.opening[:, None] / 2 * a.axis, a.axis, max_distance=gripper.max_opening)
    ok = hits.hit
    cos_lim = np.cos(np.arctan(0.5))
    # the closing line lies inside the friction cone there (up to the jaw's ray direction)
    assert (np.einsum("ij,ij->i", a.axis[ok], hits.normals[ok]) >= cos_lim - 0.05).mean() > 0.9
    assert (a.opening <= gripper.max_opening + 1e-12).all()


def test_robust_quality_without_noise_is_the_nominal_quality():
    lm = loaded("ycb_cracker_box.obj")
    d = lm.grasp_defaults()
    r = synthesis("ycb_cracker_box.obj")
    gripper = ParallelJawGripper()
    still = Perturbation(samples=3, friction_sigma=0.0, pose_translation_sigma=0.0, pose_rotation_sigma=0.0)
    rq = robust_jaw_quality(lm.mesh, r.grasps, gripper, r.friction, d["center"], d["torque_scale"], still)
    assert np.allclose(rq.mean_epsilon, r.epsilon_l1, rtol=1e-9, atol=1e-12)
    assert (rq.force_closure_probability == 1).all() and np.allclose(rq.std_epsilon, 0, atol=1e-12)


def test_point_contact_synthesis():
    lm = loaded("ycb_cracker_box.obj")
    d = lm.grasp_defaults()
    r = synthesize_point_contacts(lm.mesh, d["center"], d["torque_scale"], k=3, count=4,
                                  candidates=64, iterations=8, seed=2)
    assert len(r.positions) == 4
    assert (r.epsilon_l1 > 0).all() and np.all(np.diff(r.epsilon_l1) <= 0)
    g = solvers.make_grasp(r.positions, r.normals, friction=0.5, **d)
    assert np.allclose(solvers.epsilon_l1(g), r.epsilon_l1)
    _, dist, _ = trimesh.proximity.closest_point(lm.mesh, r.positions.reshape(-1, 3))
    assert dist.max() <= 1e-6 * float(np.linalg.norm(lm.extents))
    keys = {tuple(np.round(p, 9).ravel()) for p in r.positions}
    assert len(keys) == 4
    with pytest.raises(ValueError, match="k from 3 to 6"):
        synthesize_point_contacts(lm.mesh, d["center"], d["torque_scale"], k=2)


def test_ranking_contact_sets_and_jaw_poses():
    from graspq.meshes.ranking import rank_grasps

    lm = loaded("ycb_cracker_box.obj")
    d = lm.grasp_defaults()
    r = synthesis("ycb_cracker_box.obj")
    # reversed input: the ranking must restore the order and report original indices
    rev = r.grasps.take(np.arange(len(r.grasps))[::-1])
    ranked = rank_grasps(lm.mesh, rev, "epsilon_l1", d["center"], d["torque_scale"])
    assert ranked.valid.all()
    assert np.all(np.diff(ranked.value) <= 0)
    assert np.allclose(np.sort(ranked.value)[::-1], np.sort(r.epsilon_l1)[::-1])
    best = ranked.order[0]
    assert ranked.value[0] == pytest.approx(r.epsilon_l1[::-1][best])
    # a pose whose jaws close on nothing ranks last and is flagged
    far = JawGrasps(np.array([[1.0, 1.0, 1.0]]), np.array([[1.0, 0, 0]]), np.array([0.08]),
                    np.array([[0, 0, 1.0]]))
    mixed = JawGrasps(*(np.concatenate([getattr(far, f), getattr(rev, f)[:3]])
                        for f in ("center", "axis", "opening", "approach")))
    ranked = rank_grasps(lm.mesh, mixed, "force_closure_margin", d["center"], d["torque_scale"])
    assert ranked.order[-1] == 0 and not ranked.valid[-1] and ranked.value[-1] == -np.inf
    # contact sets with a robust metric
    sets = (r.contacts.positions[:4], r.contacts.normals[:4])
    robust = rank_grasps(lm.mesh, sets, "force_closure_probability", d["center"], d["torque_scale"],
                         model="hard", robust=QUICK)
    assert set(robust.order.tolist()) == {0, 1, 2, 3}
    assert ((robust.value >= 0) & (robust.value <= 1)).all()
    with pytest.raises(ValueError, match="unknown metric"):
        rank_grasps(lm.mesh, sets, "beauty", d["center"], d["torque_scale"])


def test_synthesis_without_any_collision_free_pose_returns_nothing():
    # jaws opening 2 cm cannot reach around any part of the mustard bottle
    lm = loaded("ycb_mustard_bottle.obj")
    d = lm.grasp_defaults()
    r = synthesize_parallel_jaw(lm.mesh, d["center"], d["torque_scale"], count=5, robust=QUICK,
                                gripper=ParallelJawGripper(max_opening=0.02))
    assert len(r.grasps) == 0 and r.epsilon_l1.size == 0


def test_task_synthesis_tries_the_lines_nearest_the_centre_of_mass_first():
    """A 0.4 m bar: every closing line across it is perfectly antipodal, and only the
    weight's lever arm about the grasp tells them apart. Ranked by a task metric, the
    grasps sit at the bar's middle; ranked by epsilon_l1 (lines in sampling order,
    which spreads them along the bar) they need not."""
    from graspq.meshes.parallel_jaw import antipodal_lines, lever_arms

    bar = trimesh.creation.box(extents=[0.4, 0.04, 0.04])
    gripper = ParallelJawGripper()
    r = synthesize_parallel_jaw(bar, [0.0, 0.0, 0.0], 0.2, count=10, robust=None, separation=Separation(0.0))
    assert r.metric == DEFAULT_METRIC and len(r.grasps) == 10
    assert np.abs(r.grasps.center[:, 0]).max() < 0.01
    lines = antipodal_lines(bar, gripper, samples=800, best_first=True)
    arms = lever_arms(lines, [0.0, 0.0, 0.0])
    assert arms.max() > 0.15  # the lines spread over the bar; only the order is the task's
    # a centre of mass elsewhere on the bar moves the grasps with it
    far = synthesize_parallel_jaw(bar, [0.0, 0.0, 0.0], 0.2, count=10, robust=None,
                                  task=Task(1.0, (0.15, 0.0, 0.0)), separation=Separation(0.0))
    assert np.abs(far.grasps.center[:, 0] - 0.15).max() < 0.01
    assert far.task_values[DEFAULT_METRIC].min() > 0


def pairwise_hausdorff(points):
    return hausdorff(points[:, None], points[None, :])


@pytest.mark.parametrize("metric", [DEFAULT_METRIC, "epsilon_l1", "robust_epsilon"])
def test_synthesis_returns_distinct_grasps_on_a_bar(metric):
    """Non-maximum suppression: no two returned grasps have both patch centroids within
    the separation distance (either jaw first), and there are still ``count`` of them."""
    bar = trimesh.creation.box(extents=[0.4, 0.04, 0.04])
    for sep in (Separation(), Separation(0.03)):
        r = synthesize_parallel_jaw(bar, [0.0, 0.0, 0.0], 0.2, count=10, metric=metric, separation=sep,
                                    robust=QUICK if metric == "robust_epsilon" else None)
        assert len(r.grasps) == 10
        d = pairwise_hausdorff(r.patches.centroid)
        assert d[~np.eye(10, dtype=bool)].min() >= sep.distance
    # without suppression the same contacts come back from several approaches
    r = synthesize_parallel_jaw(bar, [0.0, 0.0, 0.0], 0.2, count=10, metric=metric, separation=Separation(0.0),
                                robust=QUICK if metric == "robust_epsilon" else None)
    d = pairwise_hausdorff(r.patches.centroid)
    assert d[~np.eye(10, dtype=bool)].min() < 0.002
