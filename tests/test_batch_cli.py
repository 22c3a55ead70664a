"""The batch command as a user meets it, on real meshes from ../shared/meshes: Ctrl-C and
SIGTERM stop a run cleanly and resumably; a mesh in the wrong units that gives no grasp
is warned about, with the reason, and changes the exit status; trimesh's sampling
notes stay off the output; the progress line keeps its times whole at 80 and 40
columns; the Parquet files describe themselves; the help text is plain text.
"""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import trimesh
from _processes import alive, descendants, graspq
from _service_server import MESHES, REPO

from graspq import __version__
from graspq.batch.output import GRASPS, OBJECTS, object_path

SYNTH = [("trimesh_unit_cube.STL", "cm"), ("pybullet_mug.obj", "m"), ("trimesh_torus.STL", "cm"),
         ("ycb_tennis_ball.obj", "m"), ("ycb_gelatin_box.obj", "m"), ("trimesh_7_8ths_cube.stl", "mm")]


def _write(path: Path, lines: list) -> Path:
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    return path


def _synth_manifest(path: Path) -> Path:
    return _write(path, [{"id": name.split(".")[0], "mesh": str(MESHES / name), "units": units,
                          "synthesize": {"gripper": {"type": "parallel_jaw"}, "count": 3, "seed": i}}
                         for i, (name, units) in enumerate(SYNTH)])


# ----------------------------------------------------------------------------- interruption

@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("signum, to_group", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["ctrl-c", "sigterm"])
def test_interrupted_run_stops_cleanly_and_resumes(tmp_path, signum, to_group):
    """Ctrl-C reaches the whole process group (as a terminal sends it); SIGTERM only the
    command (as `kill PID` does). Either way: one line on stderr and no traceback, the
    finished objects and summary.json written and marked interrupted, the pool gone, exit
    128 + signal; the rerun does the rest."""
    manifest = _synth_manifest(tmp_path / "m.jsonl")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "graspq.cli", "rank", str(manifest), "--out", str(out), "--workers", "1",
           "--progress", "json"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        for text in proc.stdout:
            if json.loads(text)["event"] == "object":
                break
        family = descendants(proc.pid)
        assert family, "the pool runs"
        os.killpg(proc.pid, signum) if to_group else os.kill(proc.pid, signum)
        rest, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(30)
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    said = [line for line in err.splitlines() if "interrupted" in line]
    assert len(said) == 1 and signal.Signals(signum).name in said[0] and "resume" in said[0], err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"]["signal"] == signal.Signals(signum).name
    assert summary["exit_status"] == 128 + signum
    done = summary["objects"]["complete"]
    assert 1 <= done < len(SYNTH), "the signal must land halfway"
    assert summary["objects"]["done_this_run"] == done
    assert summary["interrupted"]["objects_unfinished"] == len(SYNTH) - done
    assert len(list((out / OBJECTS).glob("*.parquet"))) == done
    assert pq.read_table(out / GRASPS).num_rows == summary["grasps"]["rows_in_output"] > 0
    assert json.loads(rest.splitlines()[-1])["event"] == "done"  # the JSON progress is closed too
    for _ in range(100):
        left = {p for p in family if alive(p)}
        if not left:
            break
        time.sleep(0.1)
    assert not left, f"pool processes outlived the run: {sorted(left)}"

    r = graspq("rank", str(manifest), "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    again = json.loads((out / "summary.json").read_text())
    assert again["interrupted"] is None
    assert again["objects"]["skipped_already_complete"] == done
    assert again["objects"]["done_this_run"] == len(SYNTH) - done
    assert again["objects"]["complete"] == len(SYNTH)


# ----------------------------------------------------------------------------- units

@pytest.fixture(scope="module")
def banana_mm(tmp_path_factory) -> Path:
    """The YCB banana exported in millimetres (its numbers x 1000)."""
    mesh = trimesh.load(MESHES / "ycb_banana.obj", force="mesh")
    mesh.apply_scale(1000.0)
    path = tmp_path_factory.mktemp("mm") / "banana_mm.stl"
    mesh.export(path)
    return path


def test_millimetre_mesh_read_as_metres_is_warned_about(banana_mm, tmp_path):
    manifest = _write(tmp_path / "m.jsonl", [
        {"id": "banana-as-m", "mesh": str(banana_mm), "units": "m",
         "synthesize": {"gripper": {"type": "parallel_jaw"}, "count": 3}},
        {"id": "banana-as-mm", "mesh": str(banana_mm), "units": "mm",
         "synthesize": {"gripper": {"type": "parallel_jaw"}, "count": 3}}])
    out = tmp_path / "out"
    r = graspq("rank", str(manifest), "--out", str(out), "--workers", "1", "--progress", "none")
    assert r.returncode == 3, r.stderr
    warned = [line for line in r.stderr.splitlines() if "warning" in line]
    assert len(warned) == 1 and "banana-as-m)" in warned[0] and "suggests mm" in warned[0], r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == 3 and summary["failures"] == []
    (w,) = summary["warnings"]
    assert (w["id"], w["reason"], w["units"]) == ("banana-as-m", "units_suspect", "m")
    assert "no antipodal line fits the gripper" in w["message"]
    rows = {o["id"]: o["grasps"] for o in summary["objects_this_run"]}
    assert rows == {"banana-as-m": 0, "banana-as-mm": 3}

    # a rerun skips both and still says so; --allow-empty accepts it
    r = graspq("rank", str(manifest), "--out", str(out), "--progress", "none")
    assert r.returncode == 3 and "suggests mm" in r.stderr, r.stderr
    r = graspq("rank", str(manifest), "--out", str(out), "--progress", "none", "--allow-empty")
    assert r.returncode == 0 and "suggests mm" in r.stderr, r.stderr
    assert json.loads((out / "summary.json").read_text())["warnings"][0]["reason"] == "units_suspect"

    # the JSON progress carries it on the object's event
    r = graspq("rank", str(manifest), "--out", str(tmp_path / "json"), "--workers", "1", "--progress", "json")
    events = [json.loads(x) for x in r.stdout.splitlines()]
    (ev,) = [e for e in events if e["event"] == "object" and e["id"] == "banana-as-m"]
    assert ev["status"] == "done" and ev["grasps"] == 0 and "suggests mm" in ev["warning"]


def test_synthesize_warns_about_a_millimetre_mesh(banana_mm):
    r = graspq("synthesize", str(banana_mm), "--count", "3", "--indent", "0")
    assert r.returncode == 3, r.stderr
    assert json.loads(r.stdout)["grasps"] == []  # the answer itself is unchanged
    assert "warning" in r.stderr and "suggests mm" in r.stderr and "Traceback" not in r.stderr
    r = graspq("synthesize", str(banana_mm), "--count", "3", "--units", "mm", "--indent", "0")
    assert r.returncode == 0 and len(json.loads(r.stdout)["grasps"]) == 3 and r.stderr == "", r.stderr


# ----------------------------------------------------------------------------- stray output

def test_commands_do_not_print_trimesh_sampling_notes(tmp_path):
    """The mug's surface gives fewer evenly spaced samples than asked: trimesh logs "only
    got N/M samples!", which no command may print; other logging still gets through."""
    r = graspq("synthesize", str(MESHES / "ycb_mug.obj"), "--gripper", "point_contacts", "--count", "2",
               "--indent", "0")
    assert r.returncode == 0, r.stderr
    assert "samples!" not in r.stderr and r.stderr == "", r.stderr
    code = ("import logging; from graspq.batch.trimesh_log import drop_sampling_shortfall; "
            "drop_sampling_shortfall(); log = logging.getLogger('trimesh.sample'); "
            "log.warning('mesh note'); log.warning('only got 139/200 samples!'); "
            "logging.getLogger('graspq').warning('graspq note')")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert "mesh note" in r.stderr and "graspq note" in r.stderr and "samples!" not in r.stderr


def test_rank_progress_bar_is_free_of_trimesh_notes(tmp_path):
    manifest = _write(tmp_path / "m.jsonl", [
        {"id": "mug", "mesh": str(MESHES / "ycb_mug.obj"), "units": "m",
         "synthesize": {"gripper": {"type": "point_contacts"}, "count": 2}}])
    r = graspq("rank", str(manifest), "--out", str(tmp_path / "out"), "--workers", "1", "--progress", "rich")
    assert r.returncode == 0, r.stderr
    assert "samples!" not in r.stderr


# ----------------------------------------------------------------------------- progress line

def _bar_line(stderr: str) -> str:
    lines = [x for x in stderr.splitlines() if "ETA" in x]
    assert lines, stderr
    return lines[-1]


@pytest.mark.parametrize("width", [80, 40])
def test_progress_line_keeps_its_times_whole(tmp_path, width):
    """The command at COLUMNS=80 and 40 (stderr not a terminal: rich draws the final line
    once): elapsed and ETA are both whole H:MM:SS and the line fits."""
    grasps = [{"contacts": [{"position": [0.005, 0, 0], "normal": [-1, 0, 0]},
                            {"position": [-0.005, 0, 0], "normal": [1, 0, 0]},
                            {"position": [0, 0.005, 0], "normal": [0, -1, 0]}]}] * 200
    manifest = _write(tmp_path / "m.jsonl", [
        *({"id": f"cube-{i}", "mesh": str(MESHES / "trimesh_unit_cube.STL"), "units": "cm", "grasps": grasps}
          for i in range(5)),
        {"id": "missing", "mesh": str(tmp_path / "no-such-mesh.stl"), "grasps": grasps[:1]}])
    r = graspq("rank", str(manifest), "--out", str(tmp_path / "out"), "--workers", "1", "--progress", "rich",
               env={"COLUMNS": str(width), "TERM": "dumb"})
    assert r.returncode == 1, r.stderr  # the missing mesh
    line = _bar_line(r.stderr)
    assert len(line) <= width, line
    assert re.search(r"(^|\s)\d+:\d\d:\d\d ETA \d+:\d\d:\d\d$", line), line
    if width >= 80:
        assert "6/6 objects, 1 failed" in line and "1000 grasps" in line, line


@pytest.mark.parametrize("width", [80, 40, 24])
def test_status_line_layout(width):
    """Rendered with rich at a given width: the times are always whole; the other parts
    give way (title and rate first, the bar before the objects)."""
    from rich.console import Console

    from graspq.batch.progress import RichProgress

    buf = io.StringIO()
    p = RichProgress(console=Console(file=buf, width=width, color_system=None))
    p.start(8, 800, 0)
    for i in range(3):
        p.object_done(f"o{i}", 100, 100, False)
    p.t0 = time.monotonic() - 3725  # 1:02:05 elapsed, 300 of 800 done: ETA 1:43:28
    p.finish({"interrupted": {"signal": "SIGINT"}})
    line = _bar_line(buf.getvalue())
    assert len(line) <= width
    assert line.endswith("1:02:05 ETA 1:43:28"), line
    if width >= 40:
        assert "3/8 objects" in line
    if width >= 80:
        assert "graspq rank" in line and "300 grasps" in line and "━" in line


# ----------------------------------------------------------------------------- parquet

def _small_synthesis(tmp_path: Path) -> tuple[Path, Path]:
    manifest = _write(tmp_path / "m.jsonl", [
        {"id": "cube", "mesh": str(MESHES / "trimesh_7_8ths_cube.stl"), "units": "mm",
         "synthesize": {"gripper": {"type": "point_contacts", "count": 3}, "count": 3, "seed": 2,
                        "quality_metrics": ["epsilon_l1", "force_closure"], "cone_edges": 6}},
        {"id": "cube-rank", "mesh": str(MESHES / "trimesh_unit_cube.STL"), "units": "cm",
         "grasps": [{"contacts": [{"position": [0.005, 0, 0], "normal": [-1, 0, 0]},
                                  {"position": [-0.005, 0, 0], "normal": [1, 0, 0]},
                                  {"position": [0, 0.005, 0], "normal": [0, -1, 0]}]}], "friction": 0.4}])
    out = tmp_path / "out"
    r = graspq("rank", str(manifest), "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    return manifest, out


def test_parquet_files_describe_themselves(tmp_path):
    manifest, out = _small_synthesis(tmp_path)
    for path in (out / GRASPS, object_path(out, "cube")):
        meta = pq.read_schema(path).metadata
        assert meta[b"graspq.version"].decode() == __version__
        conv = json.loads(meta[b"graspq.conventions"])
        assert {"units", "wrench", "normals", "torque", "friction_cones", "epsilon"} <= set(conv)
        cols = json.loads(meta[b"graspq.columns"])
        assert set(pq.read_schema(path).names) <= set(cols)
    t = pq.read_table(out / GRASPS)
    assert pa.types.is_struct(t.schema.field("quality").type)
    rows = {r["object"]: r for r in t.to_pylist()}
    synth, ranked = rows["cube"], rows["cube-rank"]
    assert synth["mesh"] == str((MESHES / "trimesh_7_8ths_cube.stl").resolve()) and synth["units"] == "mm"
    assert ranked["units"] == "cm" and ranked["friction"] == 0.4 and ranked["cone_edges"] == 8
    assert synth["cone_edges"] == 6 and synth["friction"] == 0.5
    # c and rho: the values synthesis itself echoes for the mesh
    r = graspq("synthesize", str(MESHES / "trimesh_7_8ths_cube.stl"), "--units", "mm", "--gripper",
               "point_contacts", "--count", "3", "--seed", "2", "--cone-edges", "6", "--indent", "0")
    answer = json.loads(r.stdout)
    assert synth["center"] == answer["center"] and synth["torque_scale"] == answer["torque_scale"]
    assert ranked["torque_scale"] > 0 and len(ranked["center"]) == 3
    q = synth["quality"]
    assert q["epsilon_l1"] == synth["epsilon_l1"] and isinstance(q["force_closure"]["closed"], bool)
    assert q["delta_l1"] is None  # not asked


def test_object_files_of_the_earlier_layout_still_resume(tmp_path):
    """An object file written before quality was a struct and before the mesh, units and
    frame columns: a rerun skips it (same fingerprint) and consolidates it."""
    manifest, out = _small_synthesis(tmp_path)
    before = pq.read_table(out / GRASPS)
    path = object_path(out, "cube")
    new = pq.read_table(path)
    old_cols = [n for n in new.column_names if n not in ("mesh", "units", "scale", "center", "torque_scale",
                                                         "cone_edges")]
    old = new.select(old_cols)
    i = old.column_names.index("quality")
    text = pa.array([json.dumps({k: v for k, v in q.items() if v is not None}) for q in old["quality"].to_pylist()])
    old = old.set_column(i, "quality", text)
    meta = {k: v for k, v in new.schema.metadata.items() if k in (b"graspq.fingerprint", b"graspq.object",
                                                                     b"graspq.spec", b"graspq.info")}
    pq.write_table(old.replace_schema_metadata(meta), path)
    r = graspq("rank", str(manifest), "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objects"]["skipped_already_complete"] == 2
    after = pq.read_table(out / GRASPS)
    cube = [r for r in after.to_pylist() if r["object"] == "cube"]
    want = [r for r in before.to_pylist() if r["object"] == "cube"]
    for a, b in zip(cube, want):
        assert a["quality"] == b["quality"] and a["mesh"] == b["mesh"] and a["units"] == "mm"
        assert a["center"] is None and a["epsilon_l1"] == b["epsilon_l1"]


def test_readme_parquet_snippet_runs(tmp_path):
    """The README's way of reading the output works with what is installed."""
    _, out = _small_synthesis(tmp_path)
    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("## Batch ranking"):]
    (snippet,) = re.findall(r"```python\n(.*?)```", section[:section.index("### Figures")], re.S)
    assert "pandas" not in snippet
    env = {}
    exec(snippet.replace('"DIR/', f'"{out}/'), env)  # noqa: S102 - our own README
    assert env["table"].num_rows == 4


# ----------------------------------------------------------------------------- help

@pytest.mark.parametrize("command", [[], ["rank"], ["synthesize"]])
def test_help_is_plain_text(command):
    r = graspq(*command, "--help")
    assert r.returncode == 0
    for markup in ("``", ":mod:", ":func:", ":class:", "`"):
        assert markup not in r.stdout, (markup, r.stdout)


def test_ctrl_c_during_synthesize_is_one_line():
    proc = subprocess.Popen([sys.executable, "-m", "graspq.cli", "synthesize", str(MESHES / "ycb_power_drill.obj"),
                             "--count", "40", "--robust-samples", "40", "--metric", "robust_epsilon"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        time.sleep(8)  # imports done, synthesis running
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(30)
    assert proc.returncode == 130 and "Traceback" not in err and err.strip() == "graspq: interrupted", err
