"""The domain function behind ``POST /v1/hand/analyze``: a hand and a grasp in, the hand
Jacobian, manipulability, structural forces, joint torques and stiffness out. Plain data
in, plain data out; the hand itself is built by :mod:`graspq.api.pipeline` (which
``POST /v1/forces`` shares for joint torque limits)."""

from __future__ import annotations

import time

import numpy as np

from graspq import solvers
from graspq.errors import InvalidInput
from graspq.meshes.surface import (
    closest_points,
    default_curvature_radius,
    principal_curvatures,
)
from graspq.solvers import hand as H
from graspq.solvers.contacts import tangent_basis
from graspq.solvers.rolling_stiffness import curvature_tensor, rolling_contact_stiffness, sphere_curvature
from graspq.solvers.stiffness import grasp_stiffness

from . import pipeline as P
from . import schemas_hand as SH
from .mesh_source import MeshSource
from .output import frame, plain


def _stacked(values: list, sizes: list[int], field: str, unit: str) -> np.ndarray:
    for i, (v, n) in enumerate(zip(values, sizes)):
        if len(v) != n:
            raise InvalidInput(f"{field}[{i}]", "wrong_length", f"must have {n} numbers (the contact's B_c coordinates, {unit})")
    return np.concatenate([np.asarray(v, float) for v in values])


def _diagonal(value, n: int, field: str, what: str) -> np.ndarray:
    v = np.asarray(value, float)
    if v.ndim == 0:
        return np.full(n, float(v))
    if v.shape != (n,):
        raise InvalidInput(field, "wrong_length", f"must be one number or one per {what} ({n}), got {v.size}")
    return v


SYMMETRY_RTOL = 1e-9  # |M - M^T| allowed, relative to the largest entry of a stiffness matrix


def _stiffness(value, n: int, field: str, what: str) -> np.ndarray:
    """K_c or K_q of the request: one number, a diagonal (n,), or a full (n, n) matrix that
    must be symmetric (to SYMMETRY_RTOL; then symmetrised) and positive definite (Cholesky)."""
    if not (isinstance(value, list) and value and isinstance(value[0], list)):
        return _diagonal(value, n, field, what)
    M = np.asarray(value, float)  # square and bounded: checked by the schema
    if M.shape != (n, n):
        raise InvalidInput(field, "wrong_shape", f"must be {n}x{n} (one row and column per {what}), "
                          f"got {M.shape[0]}x{M.shape[1]}")
    asym = float(np.abs(M - M.T).max())
    if asym > SYMMETRY_RTOL * float(np.abs(M).max()):
        raise InvalidInput(field, "not_symmetric", f"must be symmetric: |M - M^T| is {asym:.3g}, above "
                          f"{SYMMETRY_RTOL:g} of the largest entry")
    M = 0.5 * (M + M.T)
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise InvalidInput(field, "not_positive_definite", "must be positive definite (its Cholesky "
                          f"factorisation fails; smallest eigenvalue {np.linalg.eigvalsh(M)[0]:.3g})") from None
    return M


TANGENT_TOL = 0.1  # |d1 . n| allowed for a given principal direction (it is then projected)
NORMAL_AGREEMENT = 0.9  # cos of the largest angle between a contact normal and the mesh's (about 26 deg)


def _per_contact(values: list, k: int, field: str) -> list:
    """One entry for every contact, or one per contact, as k entries."""
    if len(values) not in (1, k):
        raise InvalidInput(field, "wrong_length", f"must have one entry, or one per contact ({k})")
    return list(values) * k if len(values) == 1 else list(values)


def _mesh_curvatures(req, grasp: solvers.Grasp, meshes: MeshSource, which: list[int], R: float | None) -> tuple:
    """Curvature tensors (len(which), 3, 3) of the request's mesh at the contacts ``which``
    (their closest surface points, in the contacts' tangent planes), and the ball radius."""
    at = "stiffness.rolling.object_curvature"
    if req.mesh_id is None:
        raise InvalidInput("mesh_id", "required", f"{at}: mesh: true needs the request's mesh_id")
    lm = meshes.get(req.mesh_id)
    if R is not None and R > lm.characteristic_length:
        raise InvalidInput("stiffness.rolling.curvature_radius", "out_of_range",
                          f"must be at most the mesh's characteristic length ({lm.characteristic_length:.6g} m)")
    R = default_curvature_radius(lm.mesh) if R is None else R
    p, n = grasp.positions[0][which], grasp.normals[0][which]
    s = closest_points(lm.mesh, p)
    for j, i in enumerate(which):
        if s.distances[j] > R:
            raise InvalidInput(f"contacts[{i}].position", "off_surface",
                              f"is {s.distances[j]:.3g} m from the mesh surface, farther than the curvature ball "
                              f"radius {R:.3g} m: move it onto the surface (snap: true) or give its curvature")
        if float(n[j] @ s.normals[j]) < NORMAL_AGREEMENT:
            raise InvalidInput(f"contacts[{i}].normal", "off_surface",
                              "differs from the mesh's inward normal at the contact by more than 25 degrees: "
                              "use snap: true or give its curvature")
    c = principal_curvatures(lm.mesh, np.array(s.points), normals=n, radius=R)
    return curvature_tensor(c.k1, c.k2, c.d1, c.d2), c.radius


def _object_curvatures(req, grasp: solvers.Grasp, meshes: MeshSource) -> tuple[np.ndarray, list[str], float | None]:
    """The object's curvature tensors (k, 3, 3) [1/m] at the contacts, their sources and
    the mesh ball radius (None when no curvature came from the mesh)."""
    spec = req.stiffness.rolling
    k = grasp.num_contacts
    n, frames = grasp.normals[0], grasp.frames[0]
    if spec.object_radius is not None:
        return sphere_curvature(spec.object_radius, n), ["object_radius"] * k, None
    at = "stiffness.rolling.object_curvature"
    entries = _per_contact(spec.object_curvature, k, at)
    one = len(spec.object_curvature) == 1
    Ko = np.zeros((k, 3, 3))
    sources = []
    for i, c in enumerate(entries):
        field = f"{at}[{0 if one else i}]"
        if c.radius is not None:
            Ko[i] = sphere_curvature(c.radius, n[i])
            sources.append("radius")
        elif c.principal is not None:
            d1 = np.asarray(c.principal.d1, float)
            if abs(d1 @ n[i]) > TANGENT_TOL:
                raise InvalidInput(f"{field}.principal.d1", "not_tangent",
                                  f"must lie in contact {i}'s tangent plane: |d1 . n| = {abs(d1 @ n[i]):.3g} "
                                  f"is above {TANGENT_TOL:g}")
            d = tangent_basis(n[i], d1)  # d1 projected onto the tangent plane, d2 = n x d1
            Ko[i] = curvature_tensor(c.principal.k1, c.principal.k2, d[:, 0], d[:, 1])
            sources.append("principal")
        elif c.form is not None:
            T = frames[i][:, :2]  # [t1, t2] of the contact frame, object axes
            Ko[i] = T @ np.asarray(c.form, float) @ T.T
            sources.append("form")
        else:
            sources.append("mesh")
    mesh = [i for i, s in enumerate(sources) if s == "mesh"]
    R = None
    if mesh:
        Ko[mesh], R = _mesh_curvatures(req, grasp, meshes, mesh, spec.curvature_radius)
    return Ko, sources, R


def _principal(Ko: np.ndarray, frames: np.ndarray, sources: list[str]) -> list[dict]:
    """Principal curvatures k1 >= k2 and directions (d1 x d2 = n) of tangent tensors (k, 3, 3)."""
    T = frames[:, :, :2]
    lam, vec = np.linalg.eigh(np.swapaxes(T, 1, 2) @ Ko @ T)
    d1 = np.einsum("kab,kb->ka", T, vec[:, :, 1])
    d2 = np.cross(frames[:, :, 2], d1)
    return [{"k1": a[1], "k2": a[0], "d1": u, "d2": v, "source": s} for a, u, v, s in zip(lam, d1, d2, sources)]


def _rolling(req: SH.HandAnalyzeRequest, grasp: solvers.Grasp, sizes: list[int], meshes: MeshSource) -> dict:
    """K_obj of spherical fingertips on cartesian springs, preloaded by the contact forces."""
    spec = req.stiffness.rolling
    if req.contact_forces is None:
        raise InvalidInput("contact_forces", "required", "the rolling stiffness needs the contact forces (the preload)")
    if any(m is not solvers.ContactModel.HARD for m in grasp.models):
        raise InvalidInput("contacts", "model", "the rolling stiffness needs hard contacts (point contacts with friction)")
    k = grasp.num_contacts
    at = "stiffness.rolling"
    kdp = _per_contact(spec.finger_stiffness, k, f"{at}.finger_stiffness")
    r_f = np.array(_per_contact(spec.fingertip_radius if isinstance(spec.fingertip_radius, list)
                                else [spec.fingertip_radius], k, f"{at}.fingertip_radius"), float)
    local = _stacked(req.contact_forces, sizes, "contact_forces", "N").reshape(k, 3)
    p, n = grasp.positions[0], grasp.normals[0]
    forces = np.einsum("kab,kb->ka", grasp.frames[0], local)
    K_dp = np.array([np.diag(d) for d in np.array(kdp, float)])
    Ko, sources, R = _object_curvatures(req, grasp, meshes)
    res = rolling_contact_stiffness(p, n, forces, K_dp, p - r_f[:, None] * n, Ko,
                                    sphere_curvature(r_f, n), center=grasp.center[0])
    out = {"K": res.K if res.status == "ok" else None, "status": res.status, "message": res.message,
           "object_curvatures": _principal(Ko, grasp.frames[0], sources)}
    if R is not None:
        out["curvature_radius"] = R
    return out


def hand_analysis(req: SH.HandAnalyzeRequest, meshes: MeshSource) -> dict:
    t: dict = {}
    t0 = time.perf_counter()
    grasp = P.grasp_input(req, meshes).grasp
    J, fingers, g_so = P.hand_jacobian(req.hand, grasp)
    try:
        a = H.analyze_hand(grasp, fingers, g_so, req.hand.contact_fingers)
    except np.linalg.LinAlgError as exc:
        raise InvalidInput("hand", "numerical", f"the hand Jacobian could not be decomposed: {exc}") from None
    sizes = [int(solvers.wrench_basis(m, 3).shape[1]) for m in grasp.models]
    m = a.measures
    out = {
        "hand_jacobian": a.hand_jacobian, "grasp_map": a.grasp_map, "rank": a.rank,
        "manipulable": a.manipulable, "unreachable_motions": a.unreachable.T,
        "internal_motions": a.internal_motions.T, "structural_forces": a.structural_forces.T,
        "measures": {"sigma_min": m.sigma_min, "ellipsoid_volume": m.ellipsoid_volume,
                     "uniformity": m.uniformity, "singular_values": m.singular_values},
        "joints_per_finger": [f.joints for f in fingers], "force_coordinates": sizes,
        "contacts_in_palm": H.contact_poses(grasp, g_so)[:, :3, 3],
        "fingertips": [None if f.tip is None else f.tip[:3, 3] for f in fingers],
        **frame(grasp),
    }
    if req.contact_forces is not None:
        if len(req.contact_forces) != grasp.num_contacts:
            raise InvalidInput("contact_forces", "count_mismatch",
                              f"must have one entry per contact ({grasp.num_contacts})")
        f = _stacked(req.contact_forces, sizes, "contact_forces", "N")
        out["joint_torques"] = H.joint_torques(J, f)
    st = req.stiffness
    if st is not None:
        out["stiffness"] = {}
        if st.contact is not None:
            Kc = _stiffness(st.contact, J.shape[0], "stiffness.contact", "contact force coordinate")
            kw = {} if st.joint is None else {
                "joint_stiffness": _stiffness(st.joint, J.shape[1], "stiffness.joint", "joint")}
            r = grasp_stiffness(a.grasp_map, J, contact_stiffness=Kc, **kw)
            out["stiffness"].update(K=r.K if r.status == "ok" else None, status=r.status, form=r.form)
        if st.rolling is not None:
            out["stiffness"]["rolling"] = _rolling(req, grasp, sizes, meshes)
    t["total"] = (time.perf_counter() - t0) * 1e3
    out["timings_ms"] = t
    return plain(out)
