"""Shared random-grasp generators for the property and cross-check tests.

Two families of generators, producing the same kind of object:

* hypothesis strategies (``grasp_specs``, ``rotations``, ...) for the property tests,
  so that failures shrink to small, readable counter-examples;
* plain numpy generators (``random_grasp_arrays``, ``random_batch``) driven by a
  seeded ``numpy.random.Generator`` for the cross-checks, which need hundreds of
  grasps built as one batch.

Geometries ("kinds"):
  sphere  contacts on the unit sphere (circle), normals towards the centre, tilted a
          little (force closure is common with k >= 3 and mu in [0.3, 1]);
  box     contacts on the faces of the cube [-1, 1]^d with the inward face normal;
  free    positions in [-1, 1]^d and arbitrary unit normals (mostly not closed).

Conventions are those of ``solvers`` (normals point INTO the object, wrench =
[force; torque], torques about ``center`` divided by ``torque_scale``).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from graspq import solvers

settings.register_profile(
    "ci",
    deadline=None,
    derandomize=True,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                           HealthCheck.data_too_large],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

BENCH = Path(__file__).resolve().parents[1] / "bench"


def bench_module(name: str):
    """A module of bench/ (scripts, not a package) loaded by its file path: the naive
    baselines that some cross-checks compare against live there, not in the core."""
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(BENCH))  # the scripts import each other as siblings
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCH))
    return module


KINDS = ("sphere", "box", "free")
MODELS_3D = ("hard", "soft", "frictionless")
MODELS_2D = ("hard", "frictionless")


# --------------------------------------------------------------------------- specs


@dataclass(frozen=True)
class GraspSpec:
    """One grasp as plain arrays; ``build`` turns it into a ``solvers.Grasp``."""

    positions: np.ndarray  # (k, d)
    normals: np.ndarray  # (k, d) unit, inward
    friction: np.ndarray  # (k,)
    torsion: np.ndarray  # (k,)  (> 0 exactly where the model is soft)
    models: tuple[str, ...]
    center: np.ndarray  # (d,)
    torque_scale: float
    kind: str = "free"

    @property
    def dim(self) -> int:
        return self.positions.shape[-1]

    @property
    def k(self) -> int:
        return self.positions.shape[0]

    def build(self, tangents=None, **overrides) -> solvers.Grasp:
        kw = dict(positions=self.positions, normals=self.normals, friction=self.friction,
                  torsional_friction=self.torsion, model=list(self.models),
                  center=self.center, torque_scale=self.torque_scale)
        kw.update(overrides)
        return solvers.make_grasp(tangents=tangents, **kw)

    def moved(self, R: np.ndarray, t: np.ndarray) -> "GraspSpec":
        """The same grasp after the rigid motion x -> R x + t (centre moved along)."""
        return replace(self, positions=self.positions @ R.T + t, normals=self.normals @ R.T,
                       center=R @ self.center + t)

    def scaled(self, s: float) -> "GraspSpec":
        """Geometry (positions, centre, torsional friction lengths) and rho scaled by s."""
        return replace(self, positions=self.positions * s, center=self.center * s,
                       torsion=self.torsion * s, torque_scale=self.torque_scale * s)

    def with_models(self, models, gamma: float = 0.02) -> "GraspSpec":
        models = tuple(models)
        torsion = np.array([gamma if m == "soft" else 0.0 for m in models])
        return replace(self, models=models, torsion=torsion)


def tangent_frames(grasp: solvers.Grasp) -> np.ndarray:
    """First tangent t1 of every contact frame: ``(k, d)`` (one grasp) or ``(N, k, d)``."""
    t1 = grasp.frames[..., :, 0]
    return t1[0] if grasp.single else t1


# ------------------------------------------------------------------ numpy geometry


def _normalise_rows(v: np.ndarray) -> np.ndarray:
    """Unit rows; near-zero rows become a coordinate axis (deterministically)."""
    v = np.array(v, dtype=float)
    norm = np.linalg.norm(v, axis=-1)
    bad = norm < 1e-3
    if np.any(bad):
        d = v.shape[-1]
        idx = np.nonzero(bad)
        v[idx] = np.eye(d)[np.asarray(idx[-1]) % d]
        norm = np.linalg.norm(v, axis=-1)
    return v / norm[..., None]


def geometry_from_raw(kind: str, a: np.ndarray, b: np.ndarray, faces: np.ndarray,
                      tilt: float = 0.3):
    """Positions and inward normals from raw numbers in [-1, 1].

    ``a`` and ``b`` are (..., k, d) arrays of numbers in [-1, 1] and ``faces`` (..., k)
    integers in [0, 2d). ``sphere``: p = dir(a), n = dir(-p + tilt b) (inward, tilted).
    ``box``: the point a on face ``faces`` of [-1, 1]^d with the inward face normal.
    ``free``: p = a, n = dir(b).
    """
    d = a.shape[-1]
    if kind == "sphere":
        p = _normalise_rows(a)
        n = _normalise_rows(-p + tilt * b)
        return p, n
    if kind == "box":
        axis = faces % d
        sign = np.where(faces < d, 1.0, -1.0)
        p = np.array(a, dtype=float)
        np.put_along_axis(p, axis[..., None], sign[..., None], axis=-1)
        n = np.zeros_like(p)
        np.put_along_axis(n, axis[..., None], -sign[..., None], axis=-1)
        return p, n
    if kind == "free":
        return np.array(a, dtype=float), _normalise_rows(b)
    raise ValueError(kind)


def random_rotation(rng: np.random.Generator, d: int) -> np.ndarray:
    if d == 2:
        a = rng.uniform(0, 2 * np.pi)
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def random_grasp_arrays(rng: np.random.Generator, N: int, k: int, d: int, kind: str,
                        tilt: float = 0.3):
    """Positions and inward unit normals, both ``(N, k, d)``."""
    a = rng.uniform(-1, 1, (N, k, d))
    b = rng.uniform(-1, 1, (N, k, d))
    if kind == "sphere":
        a = rng.normal(size=(N, k, d))
        b = rng.normal(size=(N, k, d)) / np.sqrt(d)
    faces = rng.integers(0, 2 * d, (N, k))
    return geometry_from_raw(kind, a, b, faces, tilt)


def random_models(rng: np.random.Generator, k: int, d: int, allowed=None) -> tuple[str, ...]:
    allowed = allowed or (MODELS_3D if d == 3 else MODELS_2D)
    return tuple(rng.choice(allowed, size=k).tolist())


def random_batch(rng: np.random.Generator, N: int, k: int, d: int, kind: str, models=None,
                 mu=(0.3, 1.0), gamma=(0.005, 0.02), center_radius: float = 0.2,
                 rho=(0.5, 2.0), tilt: float = 0.3) -> solvers.Grasp:
    """A batch of N random grasps sharing one list of contact models."""
    p, n = random_grasp_arrays(rng, N, k, d, kind, tilt)
    if models is None:
        models = ("hard",) * k
    elif isinstance(models, str):
        models = (models,) * k
    models = tuple(models)
    friction = rng.uniform(*mu, (N, k))
    soft = np.array([m == "soft" for m in models])
    torsion = np.where(soft, rng.uniform(*gamma, (N, k)), 0.0)
    center = rng.uniform(-center_radius, center_radius, (N, d))
    torque_scale = rng.uniform(*rho, N)
    return solvers.make_grasp(p, n, friction, torsion, list(models), center=center,
                              torque_scale=torque_scale)


def rel_close(a, b, rtol: float, atol: float) -> np.ndarray:
    """Elementwise |a - b| <= atol or <= rtol * max(|a|, |b|)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    diff = np.abs(a - b)
    return (diff <= atol) | (diff <= rtol * np.maximum(np.abs(a), np.abs(b)))


def wrench_scale(grasp: solvers.Grasp, g: int = 0) -> np.ndarray:
    """Per-row factors (1 for forces, 1 / rho for torques) of grasp g's scaled wrenches."""
    from graspq.solvers.screws import torque_scaling

    return torque_scaling(grasp.dim, grasp.torque_scale[g])


# -------------------------------------------------------------- hypothesis strategies

unit_floats = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def rotations(draw, d: int) -> np.ndarray:
    """A proper rotation matrix (d = 2: an angle; d = 3: a unit quaternion)."""
    if d == 2:
        a = draw(st.floats(0.0, 2 * np.pi))
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    q = draw(hnp.arrays(np.float64, 4, elements=unit_floats))
    norm = np.linalg.norm(q)
    if norm < 1e-3:
        q, norm = np.array([1.0, 0, 0, 0]), 1.0
    w, x, y, z = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def vectors(d: int, lo: float = -2.0, hi: float = 2.0):
    return hnp.arrays(np.float64, d, elements=st.floats(lo, hi, allow_subnormal=False))


@st.composite
def grasp_specs(draw, dims=(2, 3), k_min: int = 2, k_max: int = 5, kinds=KINDS,
                models=None, mu=(0.3, 1.0), gamma=(0.005, 0.05), rho=(0.5, 2.0),
                center_radius: float = 0.3) -> GraspSpec:
    """A random grasp. ``models``: None (any mix allowed in the dimension), a model
    name (all contacts), or a tuple of names to sample from."""
    d = draw(st.sampled_from(dims))
    k = draw(st.integers(k_min, k_max))
    kind = draw(st.sampled_from(kinds))
    a = draw(hnp.arrays(np.float64, (k, d), elements=unit_floats))
    b = draw(hnp.arrays(np.float64, (k, d), elements=unit_floats))
    faces = draw(hnp.arrays(np.int64, k, elements=st.integers(0, 2 * d - 1)))
    p, n = geometry_from_raw(kind, a, b, faces)
    if models is None:
        allowed = MODELS_3D if d == 3 else MODELS_2D
        chosen = tuple(draw(st.lists(st.sampled_from(allowed), min_size=k, max_size=k)))
    elif isinstance(models, str):
        chosen = (models,) * k
    else:
        allowed = tuple(m for m in models if d == 3 or m != "soft")
        chosen = tuple(draw(st.lists(st.sampled_from(allowed), min_size=k, max_size=k)))
    friction = draw(hnp.arrays(np.float64, k, elements=st.floats(*mu)))
    g = draw(hnp.arrays(np.float64, k, elements=st.floats(*gamma)))
    torsion = np.where([m == "soft" for m in chosen], g, 0.0)
    center = draw(hnp.arrays(np.float64, d, elements=st.floats(-center_radius, center_radius)))
    torque_scale = draw(st.floats(*rho))
    return GraspSpec(p, n, friction, torsion, chosen, center, float(torque_scale), kind)
