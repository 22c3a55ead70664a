"""graspq.meshes.surface: closest points, ray casts and principal curvatures.

On generated meshes with known answers (spheres, boxes, cylinders, a torus) and on one
real YCB scan from ../shared/meshes.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from graspq.errors import InvalidInput
from graspq.meshes import (
    available_ray_engines,
    cast_rays,
    closest_points,
    default_curvature_radius,
    load_mesh,
    principal_curvatures,
    snap_contacts,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"
ENGINES = available_ray_engines()

coords = st.floats(-2.0, 2.0, allow_nan=False, allow_subnormal=False)
points3 = hnp.arrays(np.float64, (8, 3), elements=coords)


@lru_cache(maxsize=None)
def sphere(radius: float = 0.05, subdivisions: int = 3) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)


@lru_cache(maxsize=None)
def box(extents=(0.1, 0.2, 0.3)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents)


@lru_cache(maxsize=None)
def cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=0.02, height=0.2, sections=64)


@lru_cache(maxsize=None)
def drill():
    return load_mesh(SHARED / "ycb_power_drill.obj")


def _brute_force_distance(mesh: trimesh.Trimesh, p: np.ndarray) -> np.ndarray:
    tri = mesh.triangles
    out = np.empty(len(p))
    for i, q in enumerate(p):
        cp = trimesh.triangles.closest_point(tri, np.repeat(q[None], len(tri), axis=0))
        out[i] = np.linalg.norm(cp - q, axis=1).min()
    return out


def _on_face(mesh: trimesh.Trimesh, points, faces, tol) -> np.ndarray:
    """Distance of each point to the plane of its face, and barycentric containment."""
    tri = mesh.triangles[faces]
    plane = np.abs(np.einsum("ij,ij->i", points - tri[:, 0], mesh.face_normals[faces]))
    bary = trimesh.triangles.points_to_barycentric(tri, points)
    return (plane <= tol) & (bary >= -1e-9).all(axis=1) & (bary <= 1 + 1e-9).all(axis=1)


# -------------------------------------------------------------------- closest points


@settings(max_examples=30)
@given(p=points3, scale=st.floats(0.1, 1.0))
def test_closest_points_on_a_sphere_lie_on_the_surface(p, scale):
    m = sphere()
    q = p * scale * 0.05
    s = closest_points(m, q)
    assert s.points.shape == (8, 3) and s.normals.shape == (8, 3)
    assert _on_face(m, s.points, s.face_index, 1e-15).all()
    # exact: the same distance as comparing with every triangle
    np.testing.assert_allclose(s.distances, _brute_force_distance(m, q), atol=1e-15)
    np.testing.assert_allclose(s.distances, np.linalg.norm(s.points - q, axis=1), atol=1e-15)
    # inward normals: minus the face normals, unit
    np.testing.assert_array_equal(s.normals, -m.face_normals[s.face_index])
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0, atol=1e-12)
    # the points are within the icosphere's faceting of the radius
    r = np.linalg.norm(s.points, axis=1)
    assert (r <= 0.05 + 1e-12).all() and (r >= 0.05 * 0.99).all()


@settings(max_examples=30)
@given(p=points3)
def test_closest_points_on_a_box(p):
    m = box()
    half = np.array([0.05, 0.1, 0.15])
    q = p * 0.2
    s = closest_points(m, q)
    expected = _brute_force_distance(m, q)
    np.testing.assert_allclose(s.distances, expected, atol=1e-15)
    # outside: the clamped point; inside: the nearest face
    outside = (np.abs(q) > half).any(axis=1)
    # points come from barycentric arithmetic on 0.3 m triangles: exact to ~1e-13 m
    np.testing.assert_allclose(s.points[outside], np.clip(q[outside], -half, half), atol=1e-12)
    inside_d = (half - np.abs(q[~outside])).min(axis=1)
    np.testing.assert_allclose(s.distances[~outside], inside_d, atol=1e-15)
    # on a face of the box: |coordinate| = half-size along the inward normal's axis
    axis = np.argmax(np.abs(s.normals), axis=1)
    np.testing.assert_allclose(np.abs(s.points[np.arange(8), axis]), half[axis], atol=1e-15)
    np.testing.assert_allclose(np.abs(s.normals).max(axis=1), 1.0, atol=1e-15)
    # inward: the normal points from the face towards the centre
    assert (s.normals[np.arange(8), axis] * s.points[np.arange(8), axis] < 0).all()


def test_closest_points_on_a_scan_far_and_near():
    lm = drill()
    m = lm.mesh
    rng = np.random.default_rng(3)
    near = m.sample(200, seed=4) + rng.normal(size=(200, 3)) * 0.005
    far = lm.center_of_mass + rng.normal(size=(20, 3)) * 0.5
    q = np.vstack([near, far])
    s = closest_points(lm, q)
    size = lm.characteristic_length
    assert _on_face(m, s.points, s.face_index, 1e-12 * size).all()
    sub = np.r_[0:10, 200:205]
    np.testing.assert_allclose(s.distances[sub], _brute_force_distance(m, q[sub]), atol=1e-15)
    # never farther than trimesh's own answer
    ref = trimesh.proximity.closest_point(m, q[:50])[1]
    assert (s.distances[:50] <= ref + 1e-15).all()
    p, n = snap_contacts(lm, q[:5])
    np.testing.assert_array_equal(p, s.points[:5])
    np.testing.assert_array_equal(n, s.normals[:5])


def test_smooth_normals_and_shapes():
    m = sphere()
    s = closest_points(m, [0.1, 0.0, 0.0], smooth_normals=True)
    assert s.points.shape == (1, 3)
    np.testing.assert_allclose(s.normals[0], [-1, 0, 0], atol=0.05)
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0)
    assert closest_points(m, np.zeros((0, 3))).points.shape == (0, 3)
    with pytest.raises(ValueError):
        closest_points(m, [[0.0, 0.0]])
    with pytest.raises(ValueError):
        closest_points(m, [[np.nan, 0.0, 0.0]])
    with pytest.raises(InvalidInput) as info:  # the core's one error type, naming the argument
        closest_points("not a mesh", [[0.0, 0.0, 0.0]])
    assert info.value.field == "mesh" and info.value.reason == "type"


# ------------------------------------------------------------------------------ rays


@pytest.mark.parametrize("engine", ENGINES)
def test_rays_hit_a_box_where_expected(engine):
    m = box()
    o = np.array([[1.0, 0.01, 0.02], [0.0, -1.0, 0.03], [0.01, 0.02, 1.0], [1.0, 1.0, 1.0]])
    d = np.array([[-1.0, 0, 0], [0, 1.0, 0], [0, 0, -2.0], [1.0, 0, 0]])
    h = cast_rays(m, o, d, engine=engine)
    assert h.engine == engine
    np.testing.assert_array_equal(h.hit, [True, True, True, False])
    np.testing.assert_allclose(h.points[:3], [[0.05, 0.01, 0.02], [0.0, -0.1, 0.03],
                                              [0.01, 0.02, 0.15]], atol=1e-15)
    np.testing.assert_allclose(h.distances[:3], [0.95, 0.9, 0.85], atol=1e-15)
    np.testing.assert_allclose(h.normals[:3], [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-15)
    np.testing.assert_array_equal(h.normals[:3], -m.face_normals[h.face_index[:3]])
    assert h.face_index[3] == -1 and np.isnan(h.points[3]).all() and np.isinf(h.distances[3])
    # from a point on the surface, min_distance skips the face the ray starts on
    start = h.points[0]
    through = cast_rays(m, start, [-1.0, 0, 0], min_distance=1e-9, engine=engine)
    np.testing.assert_allclose(through.points[0], [-0.05, 0.01, 0.02], atol=1e-15)
    assert through.distances[0] == pytest.approx(0.1, abs=1e-15)
    # max_distance stops short of the far face
    short = cast_rays(m, start, [-1.0, 0, 0], min_distance=1e-9, max_distance=0.09,
                      engine=engine)
    assert not short.hit[0]


@pytest.mark.parametrize("engine", ENGINES)
@settings(max_examples=25)
@given(d=hnp.arrays(np.float64, (16, 3), elements=st.floats(-1, 1, allow_subnormal=False)),
       c=hnp.arrays(np.float64, 3, elements=st.floats(-0.5, 0.5)))
def test_rays_from_inside_a_box_exit_on_its_faces(engine, d, c):
    d = d[np.linalg.norm(d, axis=1) > 1e-3]
    if len(d) == 0:
        return
    m = box()
    half = np.array([0.05, 0.1, 0.15])
    origin = c * half  # strictly inside
    h = cast_rays(m, origin, d, engine=engine)
    assert h.hit.all()
    u = d / np.linalg.norm(d, axis=1)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(np.abs(u) > 0, (np.sign(u) * half - origin) / u, np.inf).min(axis=1)
    np.testing.assert_allclose(h.distances, t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(h.points, origin + t[:, None] * u, atol=1e-14)
    # the inward normal at an exit points back against the ray
    assert (np.einsum("ij,ij->i", h.normals, u) < 0).all()


@pytest.mark.parametrize("engine", ENGINES)
def test_rays_on_a_sphere_and_agreement_between_engines(engine):
    m = sphere(radius=0.05, subdivisions=3)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(100, 3))
    h = cast_rays(m, np.zeros(3), d, engine=engine)
    assert h.hit.all()
    r = np.linalg.norm(h.points, axis=1)
    assert (r <= 0.05 + 1e-15).all() and (r >= 0.05 * 0.99).all()
    assert _on_face(m, h.points, h.face_index, 1e-15).all()
    # from outside, aimed at the centre: the near side
    o = 0.2 * d / np.linalg.norm(d, axis=1)[:, None]
    near = cast_rays(m, o, -o, engine=engine)
    np.testing.assert_allclose(near.distances, 0.2 - r, atol=1e-9)
    if engine != "triangle":
        ref = cast_rays(m, o, -o, engine="triangle")
        np.testing.assert_array_equal(ref.hit, near.hit)
        np.testing.assert_allclose(ref.points, near.points, atol=1e-12)


@pytest.mark.parametrize("engine", ENGINES)
def test_rays_on_a_scan_land_on_the_surface(engine):
    lm = drill()
    rng = np.random.default_rng(5)
    u = rng.normal(size=(300, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    o = lm.center_of_mass + 0.5 * u
    h = cast_rays(lm, o, -u, engine=engine)
    assert h.hit.mean() > 0.5
    size = lm.characteristic_length
    assert _on_face(lm.mesh, h.points[h.hit], h.face_index[h.hit], 1e-12 * size).all()
    assert closest_points(lm, h.points[h.hit]).distances.max() < 1e-12 * size
    # the first hit is the entry point, so the normal faces the ray's source
    assert (np.einsum("ij,ij->i", h.normals[h.hit], -u[h.hit]) < 0).sum() == 0


def test_ray_arguments():
    m = box()
    with pytest.raises(ValueError, match="engine"):
        cast_rays(m, [0.0, 0, 0], [1.0, 0, 0], engine="optix")
    with pytest.raises(ValueError, match="zero-length"):
        cast_rays(m, [0.0, 0, 0], [0.0, 0, 0])
    with pytest.raises(ValueError, match="broadcast"):
        cast_rays(m, np.zeros((2, 3)), np.ones((3, 3)))
    with pytest.raises(ValueError):
        cast_rays(m, [0.0, 0, 0], [1.0, 0, 0], min_distance=1.0, max_distance=0.5)
    if "embree" not in ENGINES:
        with pytest.raises(ValueError, match="embreex"):
            cast_rays(m, [0.0, 0, 0], [1.0, 0, 0], engine="embree")


# ------------------------------------------------------------------------ curvature


def test_curvature_of_a_sphere():
    r = 0.05
    m = trimesh.creation.icosphere(subdivisions=4, radius=r)
    rng = np.random.default_rng(1)
    p = closest_points(m, rng.normal(size=(40, 3))).points
    c = principal_curvatures(m, p)
    assert c.radius == pytest.approx(default_curvature_radius(m))
    np.testing.assert_allclose(c.k1 * r, 1.0, atol=0.05)
    np.testing.assert_allclose(c.k2 * r, 1.0, atol=0.05)
    assert (c.k1 >= c.k2).all()
    np.testing.assert_allclose(c.mean * r, 1.0, atol=0.05)
    np.testing.assert_allclose(c.gaussian * r * r, 1.0, atol=0.1)
    # a frame with the inward normal: d1 x d2 = n, all unit and tangent
    np.testing.assert_allclose(np.cross(c.d1, c.d2), c.normals, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", c.d1, c.normals), 0.0, atol=1e-12)
    # the same at another scale: curvature scales as 1 / size
    c10 = principal_curvatures(m.copy().apply_scale(10.0), 10.0 * p, normals=c.normals)
    np.testing.assert_allclose(c10.k1 * 10.0, c.k1, rtol=1e-9)


def test_curvature_of_a_cylinder_side():
    r = 0.02
    m = cylinder()
    rng = np.random.default_rng(2)
    a = rng.uniform(0, 2 * np.pi, 30)
    z = rng.uniform(-0.06, 0.06, 30)
    p = closest_points(m, np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)).points
    c = principal_curvatures(m, p)
    np.testing.assert_allclose(c.k1 * r, 1.0, atol=0.05)
    np.testing.assert_allclose(c.k2 * r, 0.0, atol=0.05)
    # k1 around the axis, k2 along it
    np.testing.assert_allclose(np.abs(c.d2[:, 2]), 1.0, atol=1e-6)
    np.testing.assert_allclose(c.d1[:, 2], 0.0, atol=1e-6)


def test_curvature_of_flat_faces_and_a_saddle():
    m = box((0.1, 0.2, 0.3))
    p = np.array([[0.05, 0.0, 0.0], [0.0, -0.1, 0.02], [0.01, 0.02, 0.15]])
    c = principal_curvatures(m, p, radius=0.02)
    np.testing.assert_allclose(c.k1, 0.0, atol=1e-12)
    np.testing.assert_allclose(c.k2, 0.0, atol=1e-12)
    np.testing.assert_allclose(c.normals, [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-15)
    # with the normals given, and over the default radius, on a flat face's centre
    c = principal_curvatures(m, [[0.0, 0.0, 0.15]], normals=[[0.0, 0.0, -1.0]])
    assert abs(c.k1[0]) < 1e-12 and abs(c.k2[0]) < 1e-12
    # a torus (tube radius 0.02 around a 0.04 circle): convex outside, saddle inside
    t = trimesh.creation.torus(major_radius=0.04, minor_radius=0.02, major_sections=128,
                               minor_sections=64)
    c = principal_curvatures(t, [[0.06, 0, 0], [0.02, 0, 0]], radius=0.006)
    np.testing.assert_allclose(c.k1, [50.0, 50.0], rtol=0.05)
    np.testing.assert_allclose(c.k2, [1 / 0.06, -50.0], rtol=0.1)


def test_curvature_on_a_scan_is_finite_and_cheap():
    lm = drill()
    p = lm.mesh.sample(300, seed=1)
    c = principal_curvatures(lm, p)
    assert np.isfinite(c.k1).all() and np.isfinite(c.k2).all()
    assert (c.k1 >= c.k2).all()
    # mostly convex, with curvature radii between a millimetre and a metre
    assert np.median(c.k1) > 0
    assert 1.0 < np.median(np.abs(c.k1)) < 1000.0
    with pytest.raises(ValueError, match="radius"):
        principal_curvatures(lm, p[:2], radius=-1.0)
