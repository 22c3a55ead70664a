"""graspq.meshes.loading over the real meshes in ../shared/meshes and over small generated files.

The shared folder sits beside the repository root (``Path(repo_root).parent / "shared" /
"meshes"``); its MANIFEST.txt lists each mesh with its sha256, face count and
watertightness as trimesh loads it.
"""

from __future__ import annotations

import hashlib
import io
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from graspq import solvers
from graspq.meshes import FORMATS, UNITS, LoadedMesh, MeshError, load_mesh, snap_contacts

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED = REPO_ROOT.parent / "shared" / "meshes"

BROKEN = ("trimesh_bunny.ply", "trimesh_teapot.stl", "trimesh_soup.stl", "pybullet_mug.obj")


def _manifest() -> dict[str, dict]:
    path = SHARED / "MANIFEST.txt"
    if not path.exists():
        return {}
    entries: dict[str, dict] = {}
    name = None
    for line in path.read_text().splitlines():
        if line and not line.startswith(" ") and ":" not in line and "." in line:
            name = line.strip()
            entries[name] = {}
        elif name and line.startswith("  "):
            for key, value in re.findall(r"(\w+)=(\[[^\]]*\]|\S+)", line):
                entries[name][key] = value
    return {k: v for k, v in entries.items() if "faces" in v}


MANIFEST = _manifest()
MESHES = sorted(MANIFEST)
YCB = [m for m in MESHES if m.startswith("ycb_")]

needs_shared = pytest.mark.skipif(not MESHES, reason=f"no meshes at {SHARED}")


@lru_cache(maxsize=None)
def loaded(name: str, units: str = "m", scale: float = 1.0) -> LoadedMesh:
    return load_mesh(SHARED / name, units=units, scale=scale)


def _counts(repairs) -> list[dict]:
    """The repairs' counts, without their tolerances (which are lengths)."""
    return [{k: v for k, v in r.items() if not isinstance(v, float)} for r in repairs]


def _cube_bytes(fmt: str, extents=(1.0, 1.0, 1.0)) -> bytes:
    data = trimesh.creation.box(extents=extents).export(file_type=fmt)
    return data.encode() if isinstance(data, str) else data


# ------------------------------------------------------------------- the real meshes


@needs_shared
def test_manifest_lists_the_folder():
    files = {p.name for p in SHARED.iterdir() if p.suffix.lower().lstrip(".") in FORMATS}
    assert files == set(MESHES)
    assert len(YCB) == 16 and set(BROKEN) <= set(MESHES)


@needs_shared
@pytest.mark.parametrize("name", MESHES)
def test_every_mesh_loads(name):
    entry = MANIFEST[name]
    data = (SHARED / name).read_bytes()
    assert hashlib.sha256(data).hexdigest() == entry["sha256"], "shared mesh changed"
    lm = loaded(name)
    m = lm.mesh
    assert isinstance(m, trimesh.Trimesh) and lm.num_faces > 0
    # repairs only remove faces (fragments, duplicates, degenerate ones)
    assert lm.num_faces <= int(entry["faces"])
    assert np.isfinite(m.vertices).all()
    assert lm.volume > 0 and np.isfinite(lm.center_of_mass).all()
    assert lm.characteristic_length > 0
    np.testing.assert_allclose(
        lm.characteristic_length, np.linalg.norm(m.vertices - lm.center_of_mass, axis=1).max())
    # the inertia tensor is symmetric positive definite
    np.testing.assert_allclose(lm.inertia, lm.inertia.T, atol=1e-12 * np.abs(lm.inertia).max())
    assert (np.linalg.eigvalsh(lm.inertia) > 0).all()
    # extents as listed (units are metres by default: the file's numbers)
    listed = np.array([float(x) for x in entry["extents"].strip("[]").split(",")])
    np.testing.assert_allclose(np.sort(lm.extents), np.sort(listed), rtol=2e-3, atol=1e-4)
    assert lm.watertight == (not lm.mass_properties_approximate)
    assert [r["repair"] for r in lm.repairs] == [
        "merge_vertices", "remove_duplicate_faces", "remove_degenerate_faces",
        "remove_fragments", "fix_winding", "fix_normals"]
    defaults = lm.grasp_defaults()
    assert defaults["torque_scale"] == lm.characteristic_length
    np.testing.assert_array_equal(defaults["center"], lm.center_of_mass)
    assert lm.summary()["faces"] == lm.num_faces


@needs_shared
@pytest.mark.parametrize("name", BROKEN)
def test_broken_meshes_report_repairs(name):
    lm = loaded(name)
    assert not lm.watertight and lm.mass_properties_approximate
    assert lm.open_edges > 0
    assert any("convex hull" in note for note in lm.notes)
    # the mass properties are the convex hull's
    hull = lm.mesh.convex_hull
    assert lm.volume == pytest.approx(hull.volume, rel=1e-9)
    rep = {r["repair"]: r for r in lm.repairs}
    if name == "trimesh_bunny.ply":  # 94 bodies: one scan and loose specks
        assert rep["remove_duplicate_faces"]["removed"] > 0
        assert rep["remove_fragments"]["removed_bodies"] >= 60
        assert rep["remove_fragments"]["kept_bodies"] == 1 and lm.bodies == 1
        assert rep["fix_winding"]["flipped_faces"] > 0
        assert lm.mesh.is_winding_consistent
    elif name == "trimesh_teapot.stl":  # four open pieces, unindexed STL
        assert rep["merge_vertices"]["removed"] == 2682 - 480
        assert lm.bodies == 4 and rep["fix_normals"]["open_bodies"] == 4
    elif name == "trimesh_soup.stl":  # 100 loose triangles: nothing better to keep
        assert lm.bodies == 100 and lm.num_faces == 100
        assert rep["remove_fragments"]["removed_bodies"] == 0
        assert rep["remove_fragments"]["kept_bodies"] == 100
        assert lm.open_edges == 300
    elif name == "pybullet_mug.obj":  # closed cup and an open handle
        assert lm.bodies == 2 and rep["fix_normals"]["open_bodies"] == 1
        assert rep["remove_fragments"]["removed_bodies"] == 0


@needs_shared
@pytest.mark.parametrize("name", YCB)
def test_ycb_becomes_watertight_after_merging_texture_seams(name):
    lm = loaded(name)
    assert lm.watertight and not lm.mass_properties_approximate
    assert lm.units == "m" and lm.bodies == 1
    assert lm.repair("merge_vertices")["removed"] > 0
    assert lm.volume == pytest.approx(lm.mesh.volume, rel=1e-12)
    # as trimesh loads it, the scan is cut along its texture seams
    raw = trimesh.load_mesh(SHARED / name, process=False)
    assert not raw.is_watertight and len(raw.vertices) > lm.num_vertices


@needs_shared
def test_exact_cubes_and_units():
    cube = loaded("trimesh_unit_cube.STL")
    assert cube.watertight and cube.volume == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(cube.extents, 1.0, rtol=1e-12)
    np.testing.assert_allclose(cube.inertia, np.eye(3) / 6, atol=1e-12)
    assert cube.characteristic_length == pytest.approx(np.sqrt(3) / 2, rel=1e-12)

    # a 40-unit cube with one octant removed: 7/8 * 40^3 = 56000. The file's float32
    # corners are off the ideal ones by up to 1.2e-5 (6e-7 of the half-width), so its
    # polyhedron's volume is 56000 to within 1e-6 (it is 55999.996)
    eighths = loaded("trimesh_7_8ths_cube.stl")
    assert eighths.watertight and eighths.volume == pytest.approx(56000.0, rel=1e-6)
    np.testing.assert_allclose(eighths.extents, 40.0, rtol=1e-6)

    mm = loaded("trimesh_7_8ths_cube.stl", units="mm")
    assert mm.volume == pytest.approx(56000.0e-9, rel=1e-6)
    assert mm.volume == pytest.approx(eighths.volume * 1e-9, rel=1e-12)
    assert mm.characteristic_length == pytest.approx(eighths.characteristic_length * 1e-3,
                                                     rel=1e-12)
    np.testing.assert_allclose(mm.center_of_mass, eighths.center_of_mass * 1e-3, rtol=1e-9,
                               atol=1e-15)
    assert mm.metres_per_unit == 1e-3
    # tolerances are relative to the size, so the repairs are the same in any unit
    assert _counts(mm.repairs) == _counts(eighths.repairs)
    assert mm.repair("merge_vertices")["grid"] == pytest.approx(
        eighths.repair("merge_vertices")["grid"] * 1e-3)

    inch = loaded("trimesh_unit_cube.STL", units="in", scale=2.0)
    assert inch.volume == pytest.approx((2 * 0.0254) ** 3, rel=1e-12)
    cm = loaded("trimesh_unit_cube.STL", units="cm", scale=0.5)
    np.testing.assert_allclose(cm.extents, 0.005, rtol=1e-12)
    np.testing.assert_allclose(cm.inertia, np.eye(3) / 6 * 0.005 ** 5, rtol=1e-9)


@needs_shared
@pytest.mark.parametrize("name", ["ycb_mug.obj", "trimesh_bunny.ply", "trimesh_teapot.stl",
                                  "trimesh_unit_cube.STL"])
def test_bytes_loading_equals_path_loading(name):
    from_path = loaded(name)
    fmt = Path(name).suffix.lstrip(".")
    from_bytes = load_mesh((SHARED / name).read_bytes(), format=fmt)
    np.testing.assert_array_equal(from_bytes.mesh.vertices, from_path.mesh.vertices)
    np.testing.assert_array_equal(from_bytes.mesh.faces, from_path.mesh.faces)
    assert from_bytes.summary() == from_path.summary()
    assert from_bytes.source_format == fmt.lower()


@needs_shared
def test_snapped_contacts_give_a_force_closed_grasp_with_the_mesh_defaults():
    lm = loaded("ycb_cracker_box.obj")
    c = lm.center_of_mass
    size = lm.extents
    # four points near the faces of the box, snapped onto its surface
    guess = c + np.array([[0.5, 0.1, 0.05], [-0.5, -0.1, 0.05], [0.05, 0.5, -0.1],
                          [0.05, -0.5, 0.1]]) * size
    p, n = snap_contacts(lm, guess)
    g = solvers.make_grasp(p, n, friction=0.5, **lm.grasp_defaults())
    assert solvers.force_closure_linear(g).closed
    assert solvers.epsilon_l1(g) > 0


# ---------------------------------------------------------------- generated inputs


def test_ascii_and_binary_stl_of_the_same_cube(tmp_path):
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    binary = tmp_path / "cube_binary.stl"
    ascii_ = tmp_path / "cube_ascii.stl"
    binary.write_bytes(trimesh.exchange.stl.export_stl(box))
    ascii_.write_text(trimesh.exchange.stl.export_stl_ascii(box))
    assert ascii_.read_bytes().startswith(b"solid")
    a, b = load_mesh(ascii_), load_mesh(binary)
    for lm in (a, b):
        assert lm.watertight and lm.num_faces == 12 and lm.num_vertices == 8
        assert lm.volume == pytest.approx(0.006, rel=1e-6)
        assert lm.repair("merge_vertices")["removed"] == 36 - 8
    np.testing.assert_allclose(a.center_of_mass, b.center_of_mass, atol=1e-7)


@pytest.mark.parametrize("fmt", ["off", "glb", "ply", "obj", "stl"])
def test_round_trip_through_trimesh_export(tmp_path, fmt):
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    box.apply_translation([0.01, -0.02, 0.03])
    path = tmp_path / f"box.{fmt}"
    path.write_bytes(_cube_bytes(fmt, (0.1, 0.2, 0.3)) if fmt != "off" else
                     box.export(file_type="off").encode())
    lm = load_mesh(path)
    assert lm.source_format == fmt and lm.watertight
    assert lm.volume == pytest.approx(0.006, rel=1e-6)
    np.testing.assert_allclose(np.sort(lm.extents), [0.1, 0.2, 0.3], rtol=1e-6)
    if fmt == "off":
        np.testing.assert_allclose(lm.center_of_mass, [0.01, -0.02, 0.03], atol=1e-9)


def test_gltf_multi_body_scene_becomes_one_mesh(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box(extents=(0.1, 0.1, 0.1)),
                       transform=trimesh.transformations.translation_matrix([0.2, 0, 0]))
    scene.add_geometry(trimesh.creation.icosphere(subdivisions=2, radius=0.05),
                       transform=trimesh.transformations.translation_matrix([-0.2, 0, 0]))
    data = scene.export(file_type="glb")
    lm = load_mesh(data, format="glb")
    assert lm.bodies == 2 and lm.watertight and not lm.mass_properties_approximate
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    assert lm.volume == pytest.approx(0.001 + sphere.volume, rel=1e-6)
    assert lm.bounds[0][0] == pytest.approx(-0.25) and lm.bounds[1][0] == pytest.approx(0.25)
    assert any("concatenated" in note for note in lm.notes)
    # bytes cannot name other files: a glTF with external buffers loads from its path only
    files = scene.export(file_type="gltf")
    for name, blob in files.items():
        (tmp_path / name).write_bytes(blob)
    assert load_mesh(tmp_path / "model.gltf").volume == pytest.approx(lm.volume, rel=1e-9)
    err = _error(files["model.gltf"], format="gltf")
    assert err.reason == "unreadable" and "external file" in err.message
    # and the same through a .gltf file with its buffer embedded
    gltf = tmp_path / "scene.gltf"
    files = scene.export(file_type="gltf", embed_buffers=True)
    gltf.write_bytes(files["model.gltf"])
    assert load_mesh(gltf).volume == pytest.approx(lm.volume, rel=1e-9)


def test_inverted_and_duplicated_input_is_repaired():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    faces = box.faces[:, ::-1].copy()  # inside out
    faces[:3] = faces[:3, ::-1]  # and three faces wound against their neighbours
    faces = np.vstack([faces, faces[:2]])  # two duplicated faces
    bad = trimesh.Trimesh(box.vertices, faces, process=False)
    # a far-away speck: one small tetrahedron
    speck = trimesh.creation.box(extents=(1e-4, 1e-4, 1e-4))
    speck.apply_translation([1.0, 0, 0])
    data = trimesh.util.concatenate([bad, speck]).export(file_type="ply")
    lm = load_mesh(data, format="ply")
    rep = {r["repair"]: r for r in lm.repairs}
    assert rep["remove_duplicate_faces"]["removed"] == 2
    assert rep["remove_fragments"]["removed_bodies"] == 1
    assert rep["fix_winding"]["flipped_faces"] == 3
    assert rep["fix_normals"]["flipped_bodies"] == 1
    assert lm.watertight and lm.volume == pytest.approx(0.001, rel=1e-6)  # float32 PLY
    assert lm.mesh.volume > 0


def test_a_degenerate_cap_inside_a_closed_surface_is_kept():
    # a tetrahedron whose edge AB is split at its midpoint M on one side only: the zero-area
    # face (A, M, B) closes the surface, so removing it would open a slit
    A, B, C, D = [0.0, 0, 0], [0.1, 0, 0], [0.0, 0.1, 0], [0.0, 0, 0.1]
    M = [0.05, 0, 0]
    v = np.array([A, B, C, D, M])
    a, b, c, d, m = range(5)
    faces = np.array([[a, c, m], [m, c, b], [a, b, d], [b, c, d], [a, d, c], [a, m, b]])
    tet = trimesh.Trimesh(v, faces, process=False)
    if tet.volume < 0:
        tet.invert()
    lm = load_mesh(tet.export(file_type="off").encode(), format="off")
    rep = lm.repair("remove_degenerate_faces")
    assert rep["removed"] == 0 and rep["kept_in_closed_surface"] == 1
    assert lm.watertight and lm.volume == pytest.approx(0.1 ** 3 / 6, rel=1e-12)
    # surface queries never land on the zero-area face
    from graspq.meshes import closest_points

    s = closest_points(lm, [[0.05, -0.01, -0.01], [0.05, 0.0, 0.0]])
    np.testing.assert_allclose(s.points, [[0.05, 0, 0], [0.05, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1.0)
    assert lm.mesh.area_faces[s.face_index].min() > 0


@settings(max_examples=25)
@given(units=st.sampled_from(sorted(UNITS)), scale=st.floats(1e-2, 1e2))
def test_units_and_scale_scale_every_measure(units, scale):
    data = _cube_bytes("stl", (1.0, 2.0, 3.0))
    base = load_mesh(data, format="stl")
    lm = load_mesh(data, format="stl", units=units, scale=scale)
    s = UNITS[units] * scale
    assert lm.volume == pytest.approx(base.volume * s ** 3, rel=1e-9)
    assert lm.characteristic_length == pytest.approx(base.characteristic_length * s, rel=1e-9)
    np.testing.assert_allclose(lm.extents, base.extents * s, rtol=1e-9)
    np.testing.assert_allclose(lm.inertia, base.inertia * s ** 5, rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(lm.inertia_for_mass(2.0), base.inertia_for_mass(2.0) * s ** 2,
                               rtol=1e-9, atol=1e-300)


# ------------------------------------------------------------------------- errors


def _error(source, **kw) -> MeshError:
    with pytest.raises(MeshError) as info:
        load_mesh(source, **kw)
    err = info.value
    assert isinstance(err, ValueError)
    assert str(err).startswith(f"{err.field}: ") and len(err.message) > 10
    assert err.as_dict()["reason"] == err.reason
    return err


@pytest.mark.parametrize("fmt", FORMATS)
def test_corrupt_bytes(fmt):
    rng = np.random.default_rng(7)
    data = rng.integers(0, 256, 3000, dtype=np.uint8).tobytes()
    err = _error(data, format=fmt)
    # any 84 bytes are a binary STL header: its face count is checked before reading
    declared = int.from_bytes(data[80:84], "little")
    expected = ("too_many_faces",) if fmt == "stl" and declared > 500_000 else ("unreadable", "empty")
    assert err.field == "data" and err.reason in expected
    assert fmt.upper() in err.message


@pytest.mark.parametrize("ext", ["stl", "obj", "ply", "off", "glb", "gltf"])
def test_garbage_with_a_valid_extension(tmp_path, ext):
    path = tmp_path / f"garbage.{ext}"
    path.write_text("this is not a mesh\n" * 20)
    err = _error(path)
    assert err.field == "data" and err.reason in ("unreadable", "empty")


@pytest.mark.parametrize("ext", ["stl", "obj", "glb"])
def test_empty_file(tmp_path, ext):
    path = tmp_path / f"empty.{ext}"
    path.write_bytes(b"")
    err = _error(path)
    assert err.reason == "empty" and "0 bytes" in err.message


def test_nan_vertices():
    obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 nan\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
    err = _error(obj, format="obj")
    assert err.reason == "non_finite" and "NaN" in err.message and err.details["vertices"] == 1
    # a NaN vertex that no face uses is harmless
    ok = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv nan 0 0\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    assert load_mesh(ok, format="obj").volume == pytest.approx(1 / 6)


def test_infinite_coordinates_in_binary_stl():
    tri = trimesh.creation.box().triangles.astype("<f4")
    tri[0, 0, 0] = np.inf
    record = np.dtype([("normal", "<f4", 3), ("tri", "<f4", (3, 3)), ("attr", "<u2")])
    rows = np.zeros(len(tri), dtype=record)
    rows["tri"] = tri
    data = b"\0" * 80 + np.uint32(len(tri)).tobytes() + rows.tobytes()
    err = _error(data, format="stl")
    assert err.reason == "non_finite" and "infinite" in err.message


def test_flat_meshes_have_no_volume():
    square = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"
    err = _error(square, format="obj")
    assert err.reason == "zero_volume" and "flat" in err.message
    # closed but flat: both sides of the square
    both = square + b"f 3 2 1\nf 4 3 1\n"
    assert _error(both, format="obj").reason in ("zero_volume", "empty")


def test_too_many_faces():
    sphere = trimesh.creation.icosphere(subdivisions=3)  # 1280 faces
    # binary STL declares its count in the header: rejected before parsing
    err = _error(sphere.export(file_type="stl"), format="stl", max_faces=1000)
    assert err.reason == "too_many_faces" and "declares 1280" in err.message
    assert err.details == {"faces": 1280, "max_faces": 1000}
    for fmt in ("ply", "off", "obj", "glb"):
        data = sphere.export(file_type=fmt)
        data = data.encode() if isinstance(data, str) else data
        assert _error(data, format=fmt, max_faces=1000).reason == "too_many_faces"
        assert load_mesh(data, format=fmt, max_faces=1280).num_faces == 1280
    # quads: 600 'f' lines are 1200 triangles, found after parsing
    grid = trimesh.creation.box().subdivide().subdivide()  # 192 triangles
    quads = "".join(f"v {x} {y} {z}\n" for x, y, z in grid.vertices)
    quads += "".join(f"f {a + 1} {b + 1} {c + 1} {c + 1}\n" for a, b, c in grid.faces[:150])
    err = _error(quads.encode(), format="obj", max_faces=100)
    assert err.reason == "too_many_faces"


def test_bad_options(tmp_path):
    data = _cube_bytes("stl")
    assert _error(data).field == "format"
    assert _error(data, format="fbx").reason == "unsupported_format"
    assert _error(data, format="stl", units="km").field == "units"
    assert _error(data, format="stl", scale=-1.0).field == "scale"
    assert _error(data, format="stl", scale=float("nan")).field == "scale"
    assert _error(data, format="stl", max_faces=0).field == "max_faces"
    assert _error(tmp_path / "missing.stl").reason == "not_found"
    noext = tmp_path / "cube"
    noext.write_bytes(data)
    assert _error(noext).field == "format"
    assert load_mesh(noext, format=".STL").watertight  # a declared format wins
    with pytest.raises(MeshError):
        load_mesh(io.BytesIO(data), format="stl")  # file objects are not accepted
