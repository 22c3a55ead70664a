"""A grasp request (:class:`~graspq.api.schemas.GraspRequest` and its extensions) as a
:class:`solvers.Grasp`: the contacts with their per-contact or request-wide friction,
torsion and model, the torque frame (c, rho) from the request or its mesh, and the
contacts snapped onto the mesh when asked."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspq import solvers
from graspq.errors import GraspQError, InvalidInput
from graspq.meshes.loading import LoadedMesh
from graspq.meshes.surface import snap_contacts

from .. import schemas as S
from ..mesh_source import MeshSource
from .core_fields import request_fields

COINCIDENT_TOL = 1e-12  # m: contacts closer than this are at the same point
PARALLEL_TOL = 1e-9  # |n_i . n_j| >= 1 - this: the same or the opposite normal
_BLOCK = 256  # rows of the pairwise comparison at a time (memory (_BLOCK, k, d))


@dataclass(frozen=True)
class GraspInput:
    """What a grasp request builds: the grasp, its pyramid edges m, the contacts after
    snapping (``snap: true``; else None) and the request's mesh (or None)."""

    grasp: solvers.Grasp
    cone_edges: int
    snapped: list[S.Contact] | None
    mesh: LoadedMesh | None


def coincident_pair(positions, normals, tol: float = COINCIDENT_TOL) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of contacts (k, d) at the same point (within ``tol``
    m in every coordinate) whose normals are parallel or opposite, or None. Such a pair
    is a duplicated contact or a point pushed from both sides; contacts that share a
    point with different normals (an edge or a vertex) are allowed.

    >>> coincident_pair([[0, 0, 0], [1, 0, 0], [0, 0, 0]], [[1, 0, 0], [-1, 0, 0], [-1, 0, 0]])
    (0, 2)
    >>> coincident_pair([[0, 0, 0], [0, 0, 0]], [[1, 0, 0], [0, 1, 0]]) is None
    True
    """
    P, N = np.asarray(positions, float), np.asarray(normals, float)
    for a in range(0, len(P), _BLOCK):
        same = np.abs(P[a:a + _BLOCK, None] - P[None]).max(axis=-1) <= tol
        same &= np.abs(N[a:a + _BLOCK] @ N.T) >= 1 - PARALLEL_TOL
        same &= np.arange(a, a + len(same))[:, None] < np.arange(len(P))[None]  # i < j
        i, j = np.nonzero(same)
        if len(i):
            return int(a + i[0]), int(j[0])
    return None


def _check_dimensions(req: S.GraspRequest, dim: int) -> None:
    for i, c in enumerate(req.contacts):
        for name in ("position", "normal", "tangent"):
            v = getattr(c, name)
            if v is not None and len(v) != dim:
                raise InvalidInput(f"contacts[{i}].{name}", "wrong_length", f"must have {dim} numbers")
    if req.center is not None and len(req.center) != dim:
        raise InvalidInput("center", "wrong_length", f"must have {dim} numbers")


def _check_coincident(P: np.ndarray, N: np.ndarray) -> None:
    pair = coincident_pair(P, N)
    if pair is not None:
        i, j = pair
        raise InvalidInput(f"contacts[{j}]", "coincident",
                           f"coincides with contacts[{i}] (same position, parallel normal)", other=i)


_PER_CONTACT = {"positions": "position", "normals": "normal", "tangents": "tangent",
                "friction": "friction", "torsional_friction": "torsional_friction", "model": "model"}
_REQUEST_WIDE = {"friction": "friction", "torsional_friction": "torsional_friction", "model": "contact_model",
                 "center": "center", "torque_scale": "torque_scale"}


def grasp_field(req: S.GraspRequest):
    """The request field behind a :func:`solvers.make_grasp` argument: a contact's own
    value (``contacts[j].friction``) when it has one, else the request-wide default.

    >>> req = S.GraspRequest(contacts=[{"position": [0, 0], "normal": [1, 0], "friction": 0.2},
    ...                                {"position": [1, 0], "normal": [-1, 0]}])
    >>> name = grasp_field(req)
    >>> [name(InvalidInput("friction", "x", "m", contact=j)) for j in (0, 1)]
    ['contacts[0].friction', 'friction']
    >>> name(InvalidInput("normals", "x", "m", contact=1)), name(InvalidInput("torque_scale", "x", "m"))
    ('contacts[1].normal', 'torque_scale')
    """
    def name(e: GraspQError) -> str | None:
        j = e.details.get("contact")
        own = _PER_CONTACT.get(e.field)
        if own is not None and isinstance(j, int) and 0 <= j < len(req.contacts):
            if e.field in _REQUEST_WIDE and getattr(req.contacts[j], own) is None:
                return _REQUEST_WIDE[e.field]
            return f"contacts[{j}].{own}"
        return _REQUEST_WIDE.get(e.field, "contacts" if own is not None else None)

    return name


def grasp_input(req: S.GraspRequest, meshes: MeshSource | None) -> GraspInput:
    """The :class:`solvers.Grasp` of a validated grasp request (one grasp, unbatched
    results via ``grasp.unbatch``). ``meshes`` resolves ``mesh_id``; None where there is
    no mesh source (the command line)."""
    contacts = req.contacts
    dim = req.dimension or len(contacts[0].position)
    if req.mesh_id is not None and (dim == 2 or any(len(c.position) != 3 for c in contacts)):
        raise InvalidInput("dimension", "mesh_needs_3d", "a mesh_id needs 3-D contacts")
    if req.snap and req.mesh_id is None:
        raise InvalidInput("snap", "needs_mesh", "snap: true needs a mesh_id")
    _check_dimensions(req, dim)
    P = np.array([c.position for c in contacts], float)
    N = np.array([c.normal for c in contacts], float)
    _check_coincident(P, N)
    center, rho = req.center, req.torque_scale
    lm, snapped = None, None
    if req.mesh_id is not None:
        if meshes is None:
            raise InvalidInput("mesh_id", "no_mesh_source", "no meshes here: give center and torque_scale instead")
        lm = meshes.get(req.mesh_id)
        defaults = lm.grasp_defaults()
        center = defaults["center"] if center is None else center
        rho = defaults["torque_scale"] if rho is None else rho
        if req.snap:
            with request_fields("contacts"):
                P, N = snap_contacts(lm.mesh, P)
            N = N / np.linalg.norm(N, axis=-1, keepdims=True)
            snapped = [c.model_copy(update={"position": p.tolist(), "normal": n.tolist()})
                       for c, p, n in zip(contacts, P, N)]
    tangents = [c.tangent for c in contacts]
    T = None if all(t is None for t in tangents) else \
        np.array([np.full(dim, np.nan) if t is None else t for t in tangents], float)
    with request_fields("contacts", grasp_field(req)):
        grasp = solvers.make_grasp(
            P, N, friction=np.array([req.friction if c.friction is None else c.friction for c in contacts]),
            torsional_friction=np.array([req.torsional_friction if c.torsional_friction is None
                                         else c.torsional_friction for c in contacts]),
            model=[c.model or req.contact_model for c in contacts], tangents=T,
            center=None if center is None else np.asarray(center, float),
            torque_scale=1.0 if rho is None else float(rho))
    return GraspInput(grasp, req.cone_edges, snapped, lm)
