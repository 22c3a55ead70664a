"""Mesh loading: parse, convert to metres, repair, check and measure an object mesh.

:func:`load_mesh` reads STL (ASCII and binary), OBJ, PLY, OFF, GLB and glTF through
trimesh, from a path or from bytes, and returns a :class:`LoadedMesh`: one
``trimesh.Trimesh`` in metres with its repairs, watertightness, mass properties,
extents and characteristic length.

Steps, in order (each repair is reported, with its counts, even when it changed nothing):

1. **Options and format.** ``units`` is one of m, cm, mm, in; ``scale`` multiplies on top.
   The format is declared (required for bytes) or taken from the path's extension.
2. **Budget, before parsing.** The size in bytes is checked against ``max_bytes`` (for a
   path, before the file is read). The face and vertex counts the data declares (binary
   STL header, ASCII STL facets, OBJ ``f`` and ``v`` lines, PLY and OFF headers, glTF
   accessors), found by scanning bytes without building arrays, are checked against
   ``max_faces`` and ``max_vertices``; data that declares no face at all is refused as
   empty at once. After parsing the exact counts are checked again, before any repair.
   The defaults are :data:`graspq.limits.MESH_LIMITS`.
3. **Parse.** Multi-body scenes (glTF nodes, OBJ groups) are flattened with their transforms
   into one mesh; materials and textures are not loaded, only geometry. Parsing never
   pickles or evaluates anything, and bytes are parsed without any file resolver, so data
   cannot make the loader read other files.
4. **Checks.** Empty data or no triangles, face indices out of range, non-finite
   coordinates of referenced vertices.
5. **Repairs** (``repair=True``), on the mesh in metres. Tolerances are relative to its
   size D (the diagonal of its bounding box), so that a file gives the same repairs in
   any unit.

   - ``merge_vertices``: duplicate vertices merged by position only (trimesh's
     ``merge_tex=True, merge_norm=True``), so texture seams and split normals no longer cut
     the surface; positions are compared after rounding to a grid of 10^-digits m, the
     largest power of ten not above ``MERGE_RELATIVE`` x D (1e-8 D).
   - ``remove_duplicate_faces``: faces with the same three vertices (in any order, so a
     face and its reverse count as duplicates).
   - ``remove_degenerate_faces``: faces whose smallest height is at most
     ``DEGENERATE_RELATIVE`` x D (1e-9 D: collinear or coincident corners), with the
     vertices no face uses any more. A degenerate face each of whose edges is also an
     edge of a proper face is kept (reported as ``kept_in_closed_surface``): it is a
     needle or cap inside a closed surface, removing it would open a slit, and having no
     area it changes no measure (surface queries ignore it).
   - ``remove_fragments``: bodies (face-connected components) with less than
     ``fragment_area_fraction`` (default 1 %) of the largest body's area, or with fewer
     than ``fragment_min_faces`` (default 4, a tetrahedron) faces. A body of fewer faces is
     kept when no body has that many (a pure triangle soup), since nothing better is left.
   - ``fix_winding``: faces flipped so that each body's winding is consistent: the
     orientation is carried across shared edges along a breadth-first spanning tree of
     the face adjacency (trimesh's method, without its per-face Python loop), flipping
     the smaller part.
   - ``fix_normals``: bodies flipped so that normals point out: a body is flipped when its
     area-weighted normal flux about its own centroid, sum(A_f n_f . (c_f - c)), is
     negative. For a closed body that flux is 3 x its signed volume, so this is exact; for
     an open body it is a heuristic (right for shells that are nearly closed).

6. **Checks after repair.** No faces left, or a flat mesh (thickness below
   ``FLAT_RELATIVE_THICKNESS`` x its size, or a zero volume): :class:`MeshError`.
7. **Measures.** Mass properties (volume, centre of mass, inertia about the centre of mass
   for unit density) from the mesh when it is a closed, consistently wound volume, else
   from its convex hull, with ``mass_properties_approximate=True``. Extents of the
   axis-aligned box. The characteristic length is the largest distance from the centre of
   mass to a vertex (GraspIt!'s torque scale, see docs/conventions.md). Bodies of a
   multi-body mesh add up, so overlapping bodies count their overlap twice.

Errors are :class:`MeshError` (graspq.errors; an InvalidInput, so also a ``ValueError``) with
``field`` (``data``, ``path``, ``format``, ``units``, ``scale``, ``max_faces``, ...), ``reason``
(``unreadable``, ``empty``, ``non_finite``, ``zero_volume``, ``too_many_faces``,
``too_many_vertices``, ``too_large``, ``unsupported_format``, ``missing_dependency``, ``not_found``, ``invalid``), a message and
the numbers behind it as ``details``; ``str(error)`` is ``"field: message"``.
"""

from __future__ import annotations

import io
import json
import os
import re
import struct
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from graspq.errors import MeshError
from graspq.limits import MESH_LIMITS

__all__ = [
    "DEFAULT_MAX_FACES", "DEGENERATE_RELATIVE", "FLAT_RELATIVE_THICKNESS", "FORMATS",
    "MERGE_RELATIVE", "UNITS", "LoadedMesh", "MeshError", "check_budget", "degenerate_faces",
    "load_mesh",
]

#: Metres per unit.
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: Supported formats (``stl`` covers ASCII and binary STL).
FORMATS: tuple[str, ...] = ("stl", "obj", "ply", "off", "glb", "gltf")
DEFAULT_MAX_FACES = MESH_LIMITS.faces
#: Vertex merging grid, relative to the bounding-box diagonal.
MERGE_RELATIVE = 1e-8
#: Faces with a smallest height at most this times the bounding-box diagonal are degenerate.
DEGENERATE_RELATIVE = 1e-9
#: A mesh thinner than this fraction of its largest extent, along its thinnest principal
#: axis, is flat (zero volume).
FLAT_RELATIVE_THICKNESS = 1e-6

_FORMAT_ALIASES = {"stla": "stl", "stlb": "stl"}
_PACKAGES = {"PIL": "Pillow"}  # import name -> package to install


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class LoadedMesh:
    """A loaded, repaired mesh in metres and what was measured on it.

    ``mesh`` is a ``trimesh.Trimesh`` (geometry only, outward normals); do not modify it in
    place, since the other fields describe it. ``inertia`` is about ``center_of_mass``, in
    the object frame, for unit density (m^5: multiply by a density in kg/m^3, or use
    :meth:`inertia_for_mass`). ``repairs`` lists every repair step in order, as
    ``{"repair": name, ...counts}``.
    """

    mesh: trimesh.Trimesh
    watertight: bool
    volume: float
    center_of_mass: np.ndarray
    inertia: np.ndarray
    mass_properties_approximate: bool
    extents: np.ndarray
    bounds: np.ndarray
    characteristic_length: float
    repairs: tuple[dict, ...]
    source_format: str
    units: str
    scale: float
    bodies: int
    open_edges: int
    notes: tuple[str, ...] = dc_field(default=())

    @property
    def metres_per_unit(self) -> float:
        """The factor applied to the file's coordinates: ``UNITS[units] * scale``."""
        return UNITS[self.units] * self.scale

    @property
    def num_faces(self) -> int:
        return int(len(self.mesh.faces))

    @property
    def num_vertices(self) -> int:
        return int(len(self.mesh.vertices))

    def grasp_defaults(self) -> dict:
        """The solvers' defaults for this object: ``center`` = centre of mass and
        ``torque_scale`` = characteristic length, ready for ``solvers.make_grasp(p, n,
        **lm.grasp_defaults())``."""
        return {"center": np.array(self.center_of_mass),
                "torque_scale": float(self.characteristic_length)}

    def inertia_for_mass(self, mass: float) -> np.ndarray:
        """Inertia tensor (kg m^2) about the centre of mass for a uniform body of ``mass`` kg."""
        return np.array(self.inertia) * (float(mass) / self.volume)

    def repair(self, name: str) -> dict | None:
        """The entry of repair step ``name``, or None."""
        for r in self.repairs:
            if r["repair"] == name:
                return r
        return None

    def summary(self) -> dict:
        """Everything but the mesh, as JSON-ready Python values."""
        return {
            "source_format": self.source_format, "units": self.units, "scale": self.scale,
            "faces": self.num_faces, "vertices": self.num_vertices, "bodies": self.bodies,
            "watertight": self.watertight, "open_edges": self.open_edges,
            "volume": self.volume, "center_of_mass": self.center_of_mass.tolist(),
            "inertia": self.inertia.tolist(),
            "mass_properties_approximate": self.mass_properties_approximate,
            "extents": self.extents.tolist(), "bounds": self.bounds.tolist(),
            "characteristic_length": self.characteristic_length,
            "repairs": [dict(r) for r in self.repairs], "notes": list(self.notes),
        }


# ----------------------------------------------------------------------------- options


def _short(path: Path) -> str:
    text = repr(str(path))
    return text if len(text) <= 200 else text[:197] + "..."


def _check_format(fmt: str | None, path: Path | None) -> str:
    if fmt is None:
        if path is None:
            raise MeshError("format", "invalid", "required when loading from bytes "
                            f"(one of {', '.join(FORMATS)})")
        fmt = path.suffix
        if not fmt:
            raise MeshError("format", "unsupported_format",
                            f"cannot infer the format of {path.name!r} (no extension); "
                            f"declare one of {', '.join(FORMATS)}")
    if not isinstance(fmt, str):
        raise MeshError("format", "invalid", f"must be a string, got {type(fmt).__name__}")
    f = fmt.strip().lower().lstrip(".")
    f = _FORMAT_ALIASES.get(f, f)
    if f not in FORMATS:
        raise MeshError("format", "unsupported_format",
                        f"{fmt!r} is not supported; use one of {', '.join(FORMATS)}")
    return f


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise MeshError(name, "invalid", f"must be a positive integer, got {value!r}")
    return int(value)


def _check_options(units, scale, max_faces) -> tuple[str, float, int]:
    if not isinstance(units, str) or units.strip().lower() not in UNITS:
        raise MeshError("units", "invalid", f"{units!r} is not a unit; use one of "
                        f"{', '.join(UNITS)}")
    try:
        s = float(scale)
    except (TypeError, ValueError):
        raise MeshError("scale", "invalid", "must be a number") from None
    if not np.isfinite(s) or s <= 0:
        raise MeshError("scale", "invalid", f"must be a finite positive number, got {scale!r}")
    return units.strip().lower(), s, _positive_int("max_faces", max_faces)


# ------------------------------------------------------------------ cheap counts

_OBJ_FACE_LINE = re.compile(rb"^[ \t]*f[ \t]", re.M)


def _lines_starting(data: bytes, keyword: bytes) -> int:
    """Lines that start with ``keyword`` and a blank (a lower bound: indented lines are not
    counted), by ``bytes.count``, which scans 60 MB in milliseconds."""
    return (data.count(b"\n" + keyword + b" ") + data.count(b"\n" + keyword + b"\t")
            + int(data[:len(keyword) + 1] in (keyword + b" ", keyword + b"\t")))


_TEXT = frozenset(range(32, 127)) | frozenset(b"\t\n\r\f\v")


def _is_text(head: bytes) -> bool:
    """Printable ASCII only: not a binary header (whose count field is binary)."""
    return _TEXT.issuperset(head)


def _header_tokens(data: bytes) -> list[str]:
    head = data[:4096].decode("latin-1")
    lines = [ln.split("#", 1)[0].strip() for ln in head.splitlines()]
    return " ".join(ln for ln in lines if ln).split()


def _gltf_counts(data: bytes, fmt: str) -> tuple[int | None, int | None]:
    if fmt == "glb":
        if data[:4] != b"glTF" or len(data) < 20:
            return None, None
        (chunk_len,) = struct.unpack("<I", data[12:16])
        doc = json.loads(data[20:20 + chunk_len].decode("utf-8"))
    else:
        doc = json.loads(data.decode("utf-8"))
    accessors = doc.get("accessors", [])
    faces = vertices = 0
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            position = prim.get("attributes", {}).get("POSITION")
            if position is not None:
                vertices += int(accessors[position].get("count", 0))
            if prim.get("mode", 4) != 4:
                continue
            idx = prim.get("indices", position)
            if idx is not None:
                faces += int(accessors[idx].get("count", 0)) // 3
    return faces, vertices


def _declared_counts(data: bytes, fmt: str) -> tuple[int | None, int | None, bool]:
    """``(faces, vertices, exact)`` read cheaply from the data without parsing it: lower
    bounds (polygons count once, indented OBJ lines not at all), None when a count cannot
    be told; ``exact`` when zero faces means the data has none."""
    try:
        if fmt == "stl":
            if len(data) >= 84:
                (count,) = struct.unpack("<I", data[80:84])
                if 84 + 50 * count == len(data):
                    return int(count), 3 * int(count), True
            facets = data.count(b"endfacet")
            if facets == 0 and len(data) >= 84 and not _is_text(data[:84]):
                # a binary header whose count disagrees with the length: the count is
                # what a reader would try to allocate
                (count,) = struct.unpack("<I", data[80:84])
                return int(count), 3 * int(count), False
            return facets, 3 * facets, False
        if fmt == "obj":
            faces = _lines_starting(data, b"f")
            exact = faces > 0 or _OBJ_FACE_LINE.search(data) is None
            return faces, _lines_starting(data, b"v"), exact
        if fmt == "ply":
            end = data.find(b"end_header")
            if end < 0:
                return None, None, False
            head = data[:end]
            f = re.search(rb"element\s+face\s+(\d+)", head)
            v = re.search(rb"element\s+vertex\s+(\d+)", head)
            return (int(f.group(1)) if f else None), (int(v.group(1)) if v else None), f is not None
        if fmt == "off":
            tokens = _header_tokens(data)
            if tokens and tokens[0].upper().endswith("OFF"):
                tokens = tokens[1:]
            if len(tokens) < 2:
                return None, None, False
            return int(tokens[1]), int(tokens[0]), True
        if fmt in ("glb", "gltf"):
            faces, vertices = _gltf_counts(data, fmt)
            return faces, vertices, False
    except (ValueError, IndexError, KeyError, TypeError, AttributeError, struct.error):
        return None, None, False
    return None, None, False


def check_budget(data: bytes, fmt: str, *, max_faces: int = MESH_LIMITS.faces,
                 max_vertices: int = MESH_LIMITS.vertices,
                 max_bytes: int = MESH_LIMITS.bytes) -> None:
    """Refuse, before parsing, data over the byte, face or vertex budget, or declaring no
    face (raises :class:`MeshError`); ``fmt`` is one of :data:`FORMATS`. A scan of the
    bytes, no arrays: tens of milliseconds for 60 MB.

    >>> check_budget(b"v 0 0 0\\nv 1 0 0\\nv 0 1 0\\n", "obj")
    Traceback (most recent call last):
    graspq.errors.MeshError: data: the OBJ data contains no triangles
    """
    if len(data) > max_bytes:
        raise _too_large(len(data), max_bytes)
    faces, vertices, exact = _declared_counts(data, fmt)
    if faces is not None and faces > max_faces:
        raise MeshError("data", "too_many_faces",
                        f"the {fmt.upper()} data declares {faces} faces, more than the limit "
                        f"of {max_faces}", faces=faces, max_faces=max_faces)
    if vertices is not None and vertices > max_vertices:
        raise MeshError("data", "too_many_vertices",
                        f"the {fmt.upper()} data declares {vertices} vertices, more than the "
                        f"limit of {max_vertices}", vertices=vertices, max_vertices=max_vertices)
    if exact and faces == 0:
        raise MeshError("data", "empty", f"the {fmt.upper()} data contains no triangles",
                        format=fmt)


def _too_large(size: int, max_bytes: int) -> MeshError:
    return MeshError("data", "too_large", f"the mesh data has {size} bytes, more than the "
                     f"limit of {max_bytes}", bytes=size, max_bytes=max_bytes)


# ------------------------------------------------------------------------------ parse


def _as_utf8_text(data: bytes) -> bytes:
    """Text formats re-encoded as UTF-8 (bytes that are not UTF-8 are read as Latin-1, so
    that a stray accented comment does not make the file unreadable)."""
    try:
        data.decode("utf-8")
        return data
    except UnicodeDecodeError:
        return data.decode("latin-1").encode("utf-8")


def _parse(data: bytes, fmt: str, resolver) -> tuple[np.ndarray, np.ndarray, list[str]]:
    notes: list[str] = []
    kwargs: dict[str, Any] = {"process": False}
    if fmt in ("obj", "glb", "gltf"):
        kwargs["skip_materials"] = True
    payload = data
    if fmt == "gltf":
        try:
            doc = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise MeshError("data", "unreadable", f"not readable as GLTF: not JSON ({exc})",
                            format=fmt) from None
        if not isinstance(doc, dict):
            raise MeshError("data", "unreadable", "not readable as GLTF: not a JSON object",
                            format=fmt)
        if resolver is None:
            external = [b.get("uri") for b in doc.get("buffers", []) if isinstance(b, dict)
                        and isinstance(b.get("uri"), str)
                        and not b["uri"].startswith("data:")]
            if external:
                raise MeshError("data", "unreadable",
                                f"the glTF refers to the external file {external[0]!r}; "
                                "load it from its path, or send GLB or a glTF with embedded "
                                "buffers", format=fmt)
    if fmt in ("obj", "off"):
        payload = _as_utf8_text(data)
    elif fmt == "stl":
        binary = len(data) >= 84 and 84 + 50 * struct.unpack("<I", data[80:84])[0] == len(data)
        if not binary:
            payload = _as_utf8_text(data)
    try:
        if hasattr(trimesh, "load_scene"):
            scene = trimesh.load_scene(io.BytesIO(payload), file_type=fmt, resolver=resolver,
                                       **kwargs)
        else:  # trimesh < 4.5
            scene = trimesh.load(io.BytesIO(payload), file_type=fmt, resolver=resolver,
                                 force="scene", **kwargs)
        geoms = scene.dump()
    except MeshError:
        raise
    except ImportError as exc:  # e.g. Pillow for OBJ texture coordinates
        name = getattr(exc, "name", None)
        package = _PACKAGES.get(name, name) or str(exc)
        raise MeshError("format", "missing_dependency",
                        f"reading {fmt.upper()} needs the Python package {package} "
                        "(not installed)", format=fmt, package=package) from None
    except Exception as exc:  # trimesh raises many kinds on bad data
        text = str(exc).strip() or type(exc).__name__
        raise MeshError("data", "unreadable", f"not readable as {fmt.upper()}: {text}",
                        format=fmt) from None
    verts, faces, offset, skipped = [], [], 0, 0
    for g in geoms:
        if isinstance(g, trimesh.Trimesh):
            v = np.asarray(g.vertices, dtype=float).reshape(-1, 3)
            f = np.asarray(g.faces, dtype=np.int64).reshape(-1, 3)
            if len(f) and (f.min() < 0 or f.max() >= len(v)):
                raise MeshError("data", "unreadable",
                                f"a face refers to vertex {int(f.max())} but there are only "
                                f"{len(v)} vertices", format=fmt)
            verts.append(v)
            faces.append(f + offset)
            offset += len(v)
        else:
            skipped += 1
    if skipped:
        notes.append(f"{skipped} non-mesh geometries (paths or point clouds) ignored")
    if len(geoms) > 1:
        notes.append(f"{sum(isinstance(g, trimesh.Trimesh) for g in geoms)} scene meshes "
                     "concatenated with their transforms")
    if not faces:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), notes
    return np.concatenate(verts), np.concatenate(faces), notes


# ---------------------------------------------------------------------------- repairs


def degenerate_faces(mesh: trimesh.Trimesh, min_height: float) -> np.ndarray:
    """Faces whose smallest height (twice the area over the longest edge) is at most
    ``min_height`` (all faces with coincident or collinear corners)."""
    tri = mesh.triangles
    longest = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        height = np.where(longest > 0, area2 / longest, 0.0)
    return height <= min_height


def _first_of_each_face(faces: np.ndarray) -> np.ndarray:
    """Mask keeping the first of the faces that have the same three vertices (any order)."""
    if len(faces) == 0:
        return np.zeros(0, dtype=bool)
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    keep = np.zeros(len(faces), dtype=bool)
    keep[first] = True
    return keep


def _edge_keys(mesh: trimesh.Trimesh) -> np.ndarray:
    """One integer per face edge (3 per face, in face order), equal for equal edges."""
    e = mesh.edges_sorted.astype(np.int64)
    return e[:, 0] * len(mesh.vertices) + e[:, 1]


def _bodies(mesh: trimesh.Trimesh) -> tuple[int, np.ndarray]:
    """Face-connected components (by shared edges): count and label per face."""
    n = len(mesh.faces)
    adj = mesh.face_adjacency
    if len(adj) == 0:
        return n, np.arange(n)
    g = coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(n, n))
    return connected_components(g, directed=False)


def _fix_winding(mesh: trimesh.Trimesh) -> int:
    """Flip faces so that faces sharing an edge traverse it in opposite directions.

    Orientation is propagated along a breadth-first spanning tree of each body's face
    adjacency graph (what trimesh's ``fix_winding`` does, without its per-face Python
    graph search). Edges shared by more than two faces, or non-orientable bodies, keep
    whatever conflicts remain. Returns the number of faces flipped."""
    if len(mesh.faces) == 0 or mesh.is_winding_consistent:
        return 0
    faces = mesh.faces
    n = len(faces)
    adj = mesh.face_adjacency
    shared = mesh.face_adjacency_edges
    u, v = shared[:, 0:1], shared[:, 1:2]

    def has_uv(f):
        fa = faces[f]
        return ((fa == u) & (np.roll(fa, -1, axis=1) == v)).any(axis=1)

    # a pair is inconsistent when both faces traverse the shared edge the same way
    flip_rel = has_uv(adj[:, 0]) == has_uv(adj[:, 1])
    keys = np.concatenate([adj[:, 0] * n + adj[:, 1], adj[:, 1] * n + adj[:, 0]])
    vals = np.concatenate([flip_rel, flip_rel])
    order_k = np.argsort(keys)
    keys, vals = keys[order_k], vals[order_k]
    g = coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(n, n)).tocsr()
    g = g + g.T
    flip = np.zeros(n, dtype=bool)
    nb, label = connected_components(g, directed=False)
    sizes = np.bincount(label, minlength=nb)
    roots = np.unique(label, return_index=True)[1]
    for body in np.nonzero(sizes > 1)[0]:
        order, pred = breadth_first_order(g, roots[body], directed=False,
                                          return_predecessors=True)
        child = order[1:]
        parent = pred[child]
        rel = vals[np.searchsorted(keys, parent * n + child)]
        for c, p, r in zip(child.tolist(), parent.tolist(), rel.tolist()):
            flip[c] = flip[p] ^ r
        if 2 * flip[order].sum() > len(order):  # flip the smaller part instead
            flip[order] = ~flip[order]
    count = int(flip.sum())
    if count:
        new = faces.copy()
        new[flip] = new[flip][:, ::-1]
        mesh.faces = new
    return count


def _repair(mesh: trimesh.Trimesh, fragment_area_fraction: float, fragment_min_faces: int):
    repairs: list[dict] = []

    size = float(np.linalg.norm(np.ptp(mesh.vertices[np.unique(mesh.faces)], axis=0)))
    size = size if size > 0 else 1.0
    digits = int(np.ceil(-np.log10(MERGE_RELATIVE * size)))
    nv = len(mesh.vertices)
    mesh.merge_vertices(merge_tex=True, merge_norm=True, digits_vertex=digits)
    repairs.append({"repair": "merge_vertices", "removed": nv - len(mesh.vertices),
                    "merge_tex": True, "merge_norm": True, "grid": 10.0 ** -digits})

    keep = _first_of_each_face(mesh.faces)
    removed = int((~keep).sum())
    if removed:
        mesh.update_faces(keep)
    repairs.append({"repair": "remove_duplicate_faces", "removed": removed})

    degenerate = degenerate_faces(mesh, DEGENERATE_RELATIVE * size)
    kept = 0
    if degenerate.any():
        # edges of proper faces; a degenerate face all of whose edges are among them
        # lies inside a closed surface
        edges = mesh.edges_sorted.reshape(-1, 3, 2)
        n_vert = len(mesh.vertices)
        keys = edges[..., 0] * n_vert + edges[..., 1]
        proper = np.unique(keys[~degenerate])
        inside = np.isin(keys[degenerate], proper).all(axis=1)
        remove = degenerate.copy()
        remove[np.nonzero(degenerate)[0][inside]] = False
        kept = int(inside.sum())
        if remove.any():
            mesh.update_faces(~remove)
        removed = int(remove.sum())
    else:
        removed = 0
    nv = len(mesh.vertices)
    mesh.remove_unreferenced_vertices()
    repairs.append({"repair": "remove_degenerate_faces", "removed": removed,
                    "kept_in_closed_surface": kept, "min_height": DEGENERATE_RELATIVE * size,
                    "unreferenced_vertices_removed": nv - len(mesh.vertices)})

    entry = {"repair": "remove_fragments", "removed_bodies": 0, "removed_faces": 0,
             "kept_bodies": 0, "min_area_fraction": fragment_area_fraction,
             "min_faces": fragment_min_faces}
    if len(mesh.faces):
        nb, label = _bodies(mesh)
        area = np.bincount(label, weights=mesh.area_faces, minlength=nb)
        count = np.bincount(label, minlength=nb)
        small = area < fragment_area_fraction * area.max()
        if (count >= fragment_min_faces).any():
            small |= count < fragment_min_faces
        if small.any():
            mesh.update_faces(~small[label])
            mesh.remove_unreferenced_vertices()
        entry.update(removed_bodies=int(small.sum()), removed_faces=int(count[small].sum()),
                     kept_bodies=int(nb - small.sum()))
    repairs.append(entry)

    repairs.append({"repair": "fix_winding", "flipped_faces": _fix_winding(mesh)})

    entry = {"repair": "fix_normals", "flipped_bodies": 0, "flipped_faces": 0,
             "open_bodies": 0}
    if len(mesh.faces):
        nb, label = _bodies(mesh)
        area = mesh.area_faces
        centres = mesh.triangles_center
        asum = np.bincount(label, weights=area, minlength=nb)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.stack([np.bincount(label, weights=area * centres[:, i], minlength=nb)
                          for i in range(3)], axis=1) / asum[:, None]
        c = np.nan_to_num(c)
        flux_f = area * np.einsum("ij,ij->i", mesh.face_normals, centres - c[label])
        flux = np.bincount(label, weights=flux_f, minlength=nb)
        # flux has units of volume; below round-off (e.g. a lone triangle, whose flux
        # about its own centroid is 0) the orientation is left as it is
        flip = flux < -1e-9 * asum ** 1.5
        if flip.any():
            mask = flip[label]
            faces = mesh.faces.copy()
            faces[mask] = faces[mask][:, ::-1]
            mesh.faces = faces
        # open bodies: bodies with an edge used by one face only
        open_faces = np.zeros(len(mesh.faces), dtype=bool)
        _, inv, cnt = np.unique(_edge_keys(mesh), return_inverse=True, return_counts=True)
        open_faces[np.nonzero(cnt[inv] == 1)[0] // 3] = True
        open_bodies = np.bincount(label[open_faces], minlength=nb) > 0
        entry.update(flipped_bodies=int(flip.sum()), flipped_faces=int(flip[label].sum()),
                     open_bodies=int(open_bodies.sum()))
    repairs.append(entry)
    return repairs


# ------------------------------------------------------------------------------- load


def load_mesh(
    source: str | os.PathLike | bytes | bytearray | memoryview,
    *,
    format: str | None = None,
    units: str = "m",
    scale: float = 1.0,
    max_faces: int = DEFAULT_MAX_FACES,
    max_vertices: int = MESH_LIMITS.vertices,
    max_bytes: int = MESH_LIMITS.bytes,
    repair: bool = True,
    fragment_area_fraction: float = 0.01,
    fragment_min_faces: int = 4,
) -> LoadedMesh:
    """Load a mesh from a path (``str`` or ``PathLike``) or from bytes.

    ``format``: one of :data:`FORMATS`; required for bytes, inferred from the extension
    for a path (a declared format wins). ``units``: the file's unit, one of :data:`UNITS`;
    ``scale``: a further factor, so that coordinates in metres are
    ``file * UNITS[units] * scale``. ``max_faces``, ``max_vertices``, ``max_bytes``: the
    budget (defaults :data:`graspq.limits.MESH_LIMITS`); more is an error, found before
    parsing from what the data declares and again after it. ``repair``: run the repairs (see the module
    docstring); without them only the checks and measures run. Raises :class:`MeshError`.
    """
    units, scale, max_faces = _check_options(units, scale, max_faces)
    max_vertices = _positive_int("max_vertices", max_vertices)
    max_bytes = _positive_int("max_bytes", max_bytes)
    if not (0 <= fragment_area_fraction < 1):
        raise MeshError("fragment_area_fraction", "invalid", "must be in [0, 1)")
    path: Path | None = None
    resolver = None
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
        fmt = _check_format(format, None)
    elif isinstance(source, (str, os.PathLike)):
        path = Path(source)
        fmt = _check_format(format, path)
        try:
            size = path.stat().st_size
            if size > max_bytes:
                raise _too_large(size, max_bytes)
            data = path.read_bytes()
        except FileNotFoundError:
            raise MeshError("path", "not_found", f"no such file: {_short(path)}") from None
        except OSError as exc:
            raise MeshError("path", "unreadable",
                            f"cannot read {_short(path)}: {exc.strerror or exc}") from None
        if fmt == "gltf":  # external buffers next to the file
            resolver = trimesh.resolvers.FilePathResolver(str(path))
    else:
        raise MeshError("source", "invalid",
                        f"must be a path or bytes, got {type(source).__name__}")

    if len(data) == 0:
        raise MeshError("data", "empty", "the data is empty (0 bytes)", format=fmt)
    check_budget(data, fmt, max_faces=max_faces, max_vertices=max_vertices, max_bytes=max_bytes)

    vertices, faces, notes = _parse(data, fmt, resolver)
    if len(faces) == 0:
        raise MeshError("data", "empty", f"the {fmt.upper()} data contains no triangles",
                        format=fmt)
    if len(faces) > max_faces:
        raise MeshError("data", "too_many_faces",
                        f"the mesh has {len(faces)} triangles, more than the limit of {max_faces}",
                        faces=int(len(faces)), max_faces=max_faces)
    if len(vertices) > max_vertices:
        raise MeshError("data", "too_many_vertices",
                        f"the mesh has {len(vertices)} vertices, more than the limit of "
                        f"{max_vertices}", vertices=int(len(vertices)), max_vertices=max_vertices)
    used = np.unique(faces)
    bad = ~np.isfinite(vertices[used]).all(axis=1)
    if bad.any():
        raise MeshError("data", "non_finite",
                        f"{int(bad.sum())} of the {len(used)} vertices used by faces have "
                        "non-finite (NaN or infinite) coordinates", vertices=int(bad.sum()))

    factor = UNITS[units] * scale
    mesh = trimesh.Trimesh(vertices=vertices * factor, faces=faces, process=False,
                           validate=False)
    if not np.isfinite(mesh.vertices[used]).all():
        raise MeshError("scale", "non_finite", "coordinates overflow after scaling")

    repairs = _repair(mesh, fragment_area_fraction, int(fragment_min_faces)) if repair else []
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise MeshError("data", "empty", "no faces are left after removing degenerate faces "
                        "and fragments", repairs=repairs)
    mesh = trimesh.Trimesh(vertices=np.array(mesh.vertices), faces=np.array(mesh.faces),
                           process=False, validate=False)

    verts = mesh.vertices
    extents = verts.max(axis=0) - verts.min(axis=0)
    size = float(extents.max())
    centred = verts - verts.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][-1]
    proj = centred @ axis
    thickness = float(proj.max() - proj.min())
    if size <= 0 or thickness <= FLAT_RELATIVE_THICKNESS * size:
        raise MeshError("data", "zero_volume",
                        f"the mesh is flat (thickness {thickness:.3g} m across a size of "
                        f"{size:.3g} m), so it has no volume", thickness=thickness, size=size)

    watertight = bool(mesh.is_watertight)
    approximate = not (watertight and mesh.is_winding_consistent and mesh.volume > 0)
    if approximate:
        try:
            hull = mesh.convex_hull
            props = hull.mass_properties
        except Exception as exc:  # qhull on nearly flat input
            raise MeshError("data", "zero_volume",
                            f"the convex hull has no volume ({exc})") from None
        notes.append("mass properties from the convex hull (the mesh is not a closed volume)")
    else:
        props = mesh.mass_properties
    volume = float(props.volume)
    if not np.isfinite(volume) or volume <= (FLAT_RELATIVE_THICKNESS * size) * size * size:
        raise MeshError("data", "zero_volume", f"the mesh encloses no volume ({volume:.3g} m^3)",
                        volume=volume)
    com = np.asarray(props.center_mass, dtype=float)
    inertia = np.asarray(props.inertia, dtype=float)
    char_len = float(np.linalg.norm(verts - com, axis=1).max())

    nb, _ = _bodies(mesh)
    _, cnt = np.unique(_edge_keys(mesh), return_counts=True)
    return LoadedMesh(
        mesh=mesh, watertight=watertight, volume=volume, center_of_mass=_readonly(com),
        inertia=_readonly(inertia), mass_properties_approximate=approximate,
        extents=_readonly(extents),
        bounds=_readonly(np.array([verts.min(axis=0), verts.max(axis=0)])),
        characteristic_length=char_len, repairs=tuple(repairs), source_format=fmt,
        units=units, scale=scale, bodies=int(nb), open_edges=int((cnt == 1).sum()),
        notes=tuple(notes),
    )
