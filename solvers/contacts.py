"""Contacts, contact frames, contact models and their wrench bases B_c.

Conventions (docs/conventions.md):

* A contact has a position ``p`` in the object frame and a unit normal ``n``
  pointing INTO the object; ``n`` is the z-axis of the contact frame (the y-axis
  in the plane).
* 3-D contact frame ``R = [t1, t2, n]``. When no tangent is given, ``t1`` is the
  projection onto the tangent plane of the coordinate axis least aligned with
  ``n`` (the first such axis on ties), normalised; ``t2 = n x t1``.
  A given tangent is projected onto the tangent plane and normalised.
* Planar contact frame ``R = [t, n]`` with ``t = (n_y, -n_x)`` (n turned by -90
  degrees, so that ``t x n = +z``); a given tangent only fixes the sign of ``t``.
* Contact force coordinates (the columns of ``B_c``):
  frictionless ``[f_n]``; hard finger ``[f_t1, f_t2, f_n]``; soft finger
  ``[f_t1, f_t2, f_n, tau_n]``; planar hard ``[f_t, f_n]``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from graspq.errors import InvalidInput
from graspq.limits import DEFAULTS


class ContactModel(str, enum.Enum):
    """Contact models of Murray, Li and Sastry, section 5.2."""

    FRICTIONLESS = "frictionless"
    HARD = "hard"
    SOFT = "soft"


def parse_model(model: str | ContactModel) -> ContactModel:
    try:
        return ContactModel(model)
    except ValueError:
        names = ", ".join(m.value for m in ContactModel)
        raise InvalidInput("model", "unknown_model", f"unknown contact model {model!r}; expected one of {names}",
                           model=str(model)) from None


def wrench_basis(model: ContactModel | str, dim: int = 3) -> np.ndarray:
    return _wrench_basis(parse_model(model), dim)


@lru_cache(maxsize=None)
def _wrench_basis(model: ContactModel, dim: int) -> np.ndarray:
    """The wrench basis ``B_c`` of a contact model, in contact-frame wrench coordinates.

    Shapes: ``(6, n_c)`` in 3-D, ``(3, n_c)`` in the plane, with n_c = 1, 3, 4
    (frictionless, hard, soft) in 3-D and 1, 2 (frictionless, hard) in the plane.

    >>> wrench_basis("hard")[:, 2]      # f_n pushes along the contact z-axis
    array([0., 0., 1., 0., 0., 0.])
    """
    if dim == 3:
        columns = {
            ContactModel.FRICTIONLESS: [2],
            ContactModel.HARD: [0, 1, 2],
            ContactModel.SOFT: [0, 1, 2, 5],
        }[model]
        return _frozen(np.eye(6)[:, columns])
    if dim == 2:
        if model is ContactModel.SOFT:
            raise InvalidInput(
                "model", "no_planar_form", "the soft-finger model has no planar form: torsion about the "
                "normal is out of the plane; use 'hard' or 'frictionless' in 2-D"
            )
        columns = {ContactModel.FRICTIONLESS: [1], ContactModel.HARD: [0, 1]}[model]
        return _frozen(np.eye(3)[:, columns])
    raise InvalidInput("dim", "out_of_range", f"dimension must be 2 or 3, got {dim}", dim=dim)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@lru_cache(maxsize=256)
def all_hard(models: tuple) -> bool:
    """Every contact of ``models`` (a Grasp's tuple) is a hard contact (a point contact with
    friction); cached by the tuple, as the single-grasp paths ask it once per call.

    >>> all_hard((ContactModel.HARD, ContactModel.HARD)), all_hard((ContactModel.HARD, ContactModel.SOFT))
    (True, False)
    """
    return all(model is ContactModel.HARD for model in models)


def normal_index(model: ContactModel, dim: int) -> int:
    """Index of ``f_n`` among the contact force coordinates of ``model``."""
    if model is ContactModel.FRICTIONLESS:
        return 0
    return 2 if dim == 3 else 1


def contact_frames(normals: np.ndarray, tangents: np.ndarray | None = None) -> np.ndarray:
    """Rotation matrices ``R_oc`` of the contact frames (columns t1, t2, n or t, n).

    ``normals`` (..., d) are unit inward normals, ``tangents`` (..., d) optional;
    rows of NaN in ``tangents`` mean "no tangent given" for that contact.
    Shapes: ``(..., 3) -> (..., 3, 3)`` and ``(..., 2) -> (..., 2, 2)``.

    >>> contact_frames(np.array([0.0, 0.0, 1.0])).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    n = np.asarray(normals, dtype=float)
    d = n.shape[-1]
    if d == 2:
        t = np.stack([n[..., 1], -n[..., 0]], axis=-1)
        if tangents is not None:
            given = np.asarray(tangents, dtype=float)
            has = ~np.isnan(given).any(axis=-1)
            flip = has & (np.einsum("...i,...i->...", np.nan_to_num(given), t) < 0)
            t = np.where(flip[..., None], -t, t)
        return np.stack([t, n], axis=-1)
    if d != 3:
        raise InvalidInput("normals", "shape", f"normals must have 2 or 3 coordinates, got {d}")
    return np.concatenate([tangent_basis(n, tangents), n[..., None]], axis=-1)


def tangent_basis(normals, tangents=None) -> np.ndarray:
    """Orthonormal tangent bases ``[t1, t2]`` of unit 3-D normals, so that (t1, t2, n) is
    right-handed: the first two columns of the contact frame.

    ``t1`` is the projection onto the tangent plane of the coordinate axis least aligned
    with n (the first on ties), or of the given tangent (rows of NaN in ``tangents``: none
    given), normalised; ``t2 = n x t1``. Shapes: ``(..., 3) -> (..., 3, 2)``.

    >>> tangent_basis(np.array([0.0, 0.0, 1.0])).T.tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    """
    n = np.asarray(normals, dtype=float)
    axis = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
    if tangents is not None:
        given = np.asarray(tangents, dtype=float)
        has = ~np.isnan(given).any(axis=-1)
        axis = np.where(has[..., None], np.nan_to_num(given), axis)
    t1 = axis - np.einsum("...i,...i->...", axis, n)[..., None] * n
    norm = np.linalg.norm(t1, axis=-1, keepdims=True)
    if np.any(norm < 1e-9):
        where = np.argwhere(norm[..., 0] < 1e-9)[0]
        raise InvalidInput("tangents", "parallel_to_normal", "a contact tangent is parallel to its normal",
                           **({"contact": int(where[-1])} if len(where) else {}))
    t1 = t1 / norm
    return np.stack([t1, np.cross(n, t1)], axis=-1)


@dataclass(frozen=True)
class Grasp:
    """A batch of N grasps of k contacts each, all sharing one list of contact models.

    Attributes (N grasps, k contacts, d = 2 or 3 coordinates):
        positions   (N, k, d)  contact points p_i in the object frame [m]
        normals     (N, k, d)  unit inward normals n_i
        frames      (N, k, d, d)  contact frame rotations R_oc_i (columns t.., n)
        friction    (N, k)     Coulomb coefficients mu_i
        torsion     (N, k)     torsional coefficients gamma_i [m]: |tau_n| <= gamma f_n
        models      tuple of k ContactModel
        center      (N, d)     reference point c of the torques [m]
        torque_scale (N,)      rho [m]: torques are divided by rho
        single      True when built from one grasp: results are then unbatched
    """

    positions: np.ndarray
    normals: np.ndarray
    frames: np.ndarray
    friction: np.ndarray
    torsion: np.ndarray
    models: tuple[ContactModel, ...]
    center: np.ndarray
    torque_scale: np.ndarray
    single: bool = False

    @property
    def dim(self) -> int:
        return self.positions.shape[-1]

    @property
    def wrench_dim(self) -> int:
        return 6 if self.dim == 3 else 3

    @property
    def batch_size(self) -> int:
        return self.positions.shape[0]

    @property
    def num_contacts(self) -> int:
        return self.positions.shape[1]

    def unbatch(self, value):
        """Drop the batch axis of a result when the grasp was given unbatched."""
        return value[0] if self.single else value

    def select(self, index) -> "Grasp":
        """The sub-batch ``index`` (an int, slice or array of indices)."""
        idx = np.atleast_1d(np.arange(self.batch_size)[index])
        return Grasp(
            self.positions[idx], self.normals[idx], self.frames[idx], self.friction[idx],
            self.torsion[idx], self.models, self.center[idx], self.torque_scale[idx], False,
        )

    def as_frictionless(self) -> "Grasp":
        models = (ContactModel.FRICTIONLESS,) * self.num_contacts
        return Grasp(self.positions, self.normals, self.frames, self.friction, self.torsion,
                     models, self.center, self.torque_scale, self.single)


def _broadcast(value, shape: tuple, name: str) -> np.ndarray:
    """``value`` as a float array of ``shape`` (broadcast), or an InvalidInput naming it."""
    try:
        a = np.asarray(value, dtype=float)
        return np.broadcast_to(a, shape).copy()
    except (TypeError, ValueError):
        got = np.shape(value) if not isinstance(value, str) else "a string"
        raise InvalidInput(name, "shape", f"{name} must be numbers broadcastable to shape {shape}, got {got}",
                           shape=list(shape)) from None


def make_grasp(
    positions,
    normals,
    friction=DEFAULTS.friction,
    torsional_friction=DEFAULTS.torsional_friction,
    model: str | ContactModel | list = DEFAULTS.contact_model,
    tangents=None,
    center=None,
    torque_scale=1.0,
    normal_tol: float = DEFAULTS.unit_tolerance,
) -> Grasp:
    """Build a :class:`Grasp` from arrays; one grasp ``(k, d)`` or a batch ``(N, k, d)``.

    ``friction`` and ``torsional_friction`` broadcast to (N, k); ``model`` is one
    model or a list of k (mixed models); ``center`` (d,) or (N, d), default origin;
    ``torque_scale`` scalar or (N,). Normals must have unit length within
    ``normal_tol`` (they are then renormalised).

    >>> g = make_grasp([[1.0, 0, 0], [-1.0, 0, 0]], [[-1.0, 0, 0], [1.0, 0, 0]])
    >>> g.batch_size, g.num_contacts, g.wrench_dim
    (1, 2, 6)
    """
    p = np.asarray(positions, dtype=float)
    n = np.asarray(normals, dtype=float)
    single = p.ndim == 2
    if single:
        p, n = p[None], n[None]
    if p.ndim != 3 or p.shape != n.shape:
        raise InvalidInput(
            "positions", "shape", f"positions and normals must both be (k, d) or (N, k, d); got {p.shape} and {n.shape}"
        )
    N, k, d = p.shape
    if d not in (2, 3):
        raise InvalidInput("positions", "shape", f"contacts must have 2 or 3 coordinates, got {d}")
    if k < 1:
        raise InvalidInput("positions", "empty", "a grasp needs at least one contact")
    if not (np.isfinite(p).all() and np.isfinite(n).all()):
        raise InvalidInput("positions" if not np.isfinite(p).all() else "normals", "not_finite",
                           "positions and normals must be finite")
    norms = np.linalg.norm(n, axis=-1)
    if np.any(np.abs(norms - 1.0) > normal_tol):
        bad = np.argwhere(np.abs(norms - 1.0) > normal_tol)[0]
        raise InvalidInput("normals", "not_unit", f"normal of contact {int(bad[-1])} is not a unit vector "
                           f"(length {norms[tuple(bad)]:.6g})", contact=int(bad[-1]), length=float(norms[tuple(bad)]))
    n = n / norms[..., None]

    if isinstance(model, (list, tuple)):
        if len(model) != k:
            raise InvalidInput("model", "shape", f"got {len(model)} contact models for {k} contacts")
        models = tuple(parse_model(m) for m in model)
    else:
        models = (parse_model(model),) * k
    if d == 2 and ContactModel.SOFT in models:
        wrench_basis(ContactModel.SOFT, 2)  # raises the explanatory error

    mu = _broadcast(friction, (N, k), "friction")
    gamma = _broadcast(torsional_friction, (N, k), "torsional_friction")
    if not (np.isfinite(mu).all() and np.isfinite(gamma).all()):
        raise InvalidInput("friction" if not np.isfinite(mu).all() else "torsional_friction", "not_finite",
                           "friction coefficients must be finite")
    if np.any(mu < 0):
        raise InvalidInput("friction", "out_of_range", "friction must be non-negative",
                           contact=int(np.argwhere(mu < 0)[0][-1]))
    if np.any(gamma < 0):
        raise InvalidInput("torsional_friction", "out_of_range", "torsional_friction must be non-negative",
                           contact=int(np.argwhere(gamma < 0)[0][-1]))
    for i, m in enumerate(models):
        if m is ContactModel.SOFT and np.any(gamma[:, i] <= 0):
            raise InvalidInput("torsional_friction", "out_of_range",
                               f"soft-finger contact {i} needs torsional_friction > 0", contact=i)

    tang = None
    if tangents is not None:
        tang = np.asarray(tangents, dtype=float)
        if single:
            tang = tang[None]
        tang = _broadcast(tang, (N, k, d), "tangents")
    frames = contact_frames(n, tang)

    c = _broadcast(np.zeros(d) if center is None else center, (N, d), "center")
    rho = _broadcast(torque_scale, (N,), "torque_scale")
    if not (np.isfinite(c).all() and np.isfinite(rho).all()) or np.any(rho <= 0):
        field = "center" if not np.isfinite(c).all() else "torque_scale"
        reason = "out_of_range" if np.isfinite(c).all() and np.isfinite(rho).all() else "not_finite"
        raise InvalidInput(field, reason, "center must be finite and torque_scale positive")
    return Grasp(p, n, frames, mu, gamma, models, c, rho, single)
