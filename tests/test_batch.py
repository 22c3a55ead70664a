"""Batch ranking (``graspq rank`` / ``graspq synthesize``) on real meshes from ../shared/meshes.

The runs are real subprocesses of the command: the default process pool and a 2-worker
Dask LocalCluster must give identical Parquet; a run killed with SIGKILL halfway and
rerun must finish with the same rows and no duplicates; a broken mesh is a recorded
failure while the rest completes; and the batch rows equal the answers of a real
server on loopback for the same requests.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from graspq.meshes.metrics import DEFAULT_METRIC
import trimesh
from _processes import alive, descendants, graspq as run_graspq
from _service_server import MESHES, REPO, Server, upload

from graspq.batch.manifest import parse_line, read_manifest
from graspq.batch.output import GRASPS, OBJECTS
from graspq.batch.pipeline import run
from graspq.cli import main

SYNTH = [("trimesh_unit_cube.STL", "cm"), ("trimesh_7_8ths_cube.stl", "mm"),
         ("trimesh_featuretype.STL", "cm"), ("pybullet_mug.obj", "m"), ("trimesh_torus.STL", "cm"),
         ("pybullet_concave_box.obj", "cm")]
ROBUST = {"samples": 4, "position_sigma": 0.002, "normal_sigma": 0.05, "friction_sigma": 0.05}


def _contact_sets(name: str, units: str, n: int, k: int, seed: int) -> list[dict]:
    mesh = trimesh.load(MESHES / name, force="mesh")
    mesh.apply_scale({"m": 1.0, "cm": 0.01, "mm": 0.001}[units])
    p, face = trimesh.sample.sample_surface(mesh, n * k, seed=seed)
    nrm = -mesh.face_normals[face]
    return [{"contacts": [{"position": p[k * i + j].tolist(), "normal": nrm[k * i + j].tolist()}
                          for j in range(k)]} for i in range(n)]


def _lines() -> list[dict]:
    lines = [{"id": name.split(".")[0], "mesh": str(MESHES / name), "units": units,
              "synthesize": {"gripper": {"type": "parallel_jaw"}, "count": 6, "metric": "robust_epsilon",
                             "robust": ROBUST, "seed": i}}
             for i, (name, units) in enumerate(SYNTH)]
    # a big object in 3 chunks of 100 (robust metrics: per-chunk seeds), with a second metric
    lines.append({"id": "cube-contacts", "mesh": str(MESHES / "trimesh_7_8ths_cube.stl"), "units": "mm",
                  "grasps": _contact_sets("trimesh_7_8ths_cube.stl", "mm", 240, 3, 1), "metric": "epsilon_l1",
                  "metrics": ["force_closure_margin"], "robust": {"samples": 3}, "seed": 5})
    lines.append({"id": "torus-poses", "mesh": str(MESHES / "trimesh_torus.STL"), "units": "cm",
                  "grasps": [{"position": [0.01 * i, 0.0, 0.0], "quaternion_xyzw": [0, 0, 0, 1], "opening": 0.04}
                             for i in range(-3, 4)], "metric": "epsilon_l1"})
    return lines


def _without_nulls(x):
    if isinstance(x, dict):
        return {k: _without_nulls(v) for k, v in x.items() if v is not None}
    return [_without_nulls(v) for v in x] if isinstance(x, list) else x


def _write(path: Path, lines: list, extra: str = "") -> Path:
    path.write_text("".join(json.dumps(x) + "\n" for x in lines) + extra)
    return path


def graspq(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return run_graspq(*args, timeout=timeout)


def _rows(out: Path):
    return pq.read_table(out / GRASPS)


@pytest.fixture(scope="module")
def manifest(tmp_path_factory) -> Path:
    return _write(tmp_path_factory.mktemp("batch") / "manifest.jsonl", _lines())


@pytest.fixture(scope="module")
def pool_run(manifest, tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    r = graspq("rank", str(manifest), "--out", str(out), "--chunk-size", "100", "--progress", "json")
    return out, r


def test_pool_run_completes_with_one_row_per_grasp(pool_run, manifest):
    out, r = pool_run
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exit_status"] == 0 and summary["failures"] == []
    assert summary["objects"]["complete"] == summary["objects"]["valid"] == len(SYNTH) + 2
    t = _rows(out)
    assert t.num_rows == summary["grasps"]["rows_in_output"]
    assert len(list((out / OBJECTS).glob("*.parquet"))) == len(SYNTH) + 2
    cube = t.filter(pc.equal(t["object"], "cube-contacts"))
    assert cube.num_rows == 240
    assert sorted(cube["grasp_index"].to_pylist()) == list(range(240))
    assert cube["rank"].to_pylist() == list(range(240))
    v = np.array(cube["value"].to_pylist(), float)
    assert np.all(np.diff(v) <= 0), "rows are best first"
    assert np.array_equal(v, np.array(cube["epsilon_l1"].to_pylist(), float))
    # every metric asked and the robust statistics are there; seeds differ per chunk
    for col in ("force_closure_margin", "robust_epsilon", "robust_lower", "force_closure_probability"):
        assert cube[col].null_count == 0, col
    assert len(set(cube["seed"].to_pylist())) == 3 and 5 in cube["seed"].to_pylist()
    # a closed grasp has positive epsilon and positive exact-closure margin, and conversely
    fcm = np.array(cube["force_closure_margin"].to_pylist())
    assert np.array_equal(v > 1e-9, fcm > 1e-7)
    synth = t.filter(pc.equal(t["kind"], "synthesize"))
    assert synth["pose_matrix"].null_count == 0 and synth["robust_std_epsilon"].null_count == 0
    for row in synth.to_pylist():
        q = _without_nulls(row["quality"])  # a struct: measures not asked are null
        assert row["epsilon_l1"] == q["epsilon_l1"]
        assert set(q) == {"epsilon_l1", "force_closure"}  # the default quality_metrics
        assert (row["force_closure_margin"] > 0) == q["force_closure"]["closed"]
    poses = t.filter(pc.equal(t["object"], "torus-poses"))
    assert poses.num_rows == 7 and poses["positions"].null_count == 7


def test_progress_json_lines(pool_run):
    _, r = pool_run
    events = [json.loads(x) for x in r.stdout.splitlines()]
    assert events[0]["event"] == "start" and events[-1]["event"] == "done"
    objs = [e for e in events if e["event"] == "object"]
    assert len(objs) == len(SYNTH) + 2 and all(e["status"] == "done" for e in objs)
    assert [e["objects_done"] for e in objs] == list(range(1, len(objs) + 1))
    assert objs[-1]["grasps_done"] == sum(e["grasps"] for e in objs)
    assert all("rate_grasps_per_s" in e and "eta_s" in e for e in objs)


def test_local_cluster_gives_identical_parquet(pool_run, manifest, tmp_path):
    out, _ = pool_run
    r = graspq("rank", str(manifest), "--out", str(tmp_path), "--chunk-size", "100",
               "--scheduler", "local:2", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["executor"].startswith("dask LocalCluster")
    assert _rows(tmp_path).equals(_rows(out))
    for f in (out / OBJECTS).glob("*.parquet"):
        assert pq.read_table(tmp_path / OBJECTS / f.name).equals(pq.read_table(f))


def test_existing_dask_cluster_over_tcp(pool_run, tmp_path):
    """A real `dask scheduler` and `dask worker` on loopback, as on a cluster's head node."""
    out, _ = pool_run
    from _service_server import free_port

    port = free_port()
    dask = Path(sys.executable).with_name("dask")
    log = open(tmp_path / "dask.log", "wb")
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=log, stderr=subprocess.STDOUT, start_new_session=True)]
    try:
        procs.append(subprocess.Popen([str(dask), "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1",
                                       "--nthreads", "1", "--no-dashboard", "--local-directory", str(tmp_path)],
                                      stdout=log, stderr=subprocess.STDOUT, cwd=REPO, start_new_session=True))
        lines = [x for x in _lines() if x["id"] in ("trimesh_unit_cube", "pybullet_mug", "cube-contacts")]
        m = _write(tmp_path / "m.jsonl", lines)
        r = graspq("rank", str(m), "--out", str(tmp_path / "out"), "--chunk-size", "100",
                   "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet")
        assert r.returncode == 0, r.stderr + (tmp_path / "dask.log").read_text()[-3000:]
        summary = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert summary["executor"] == f"dask cluster at tcp://127.0.0.1:{port}"
        files = sorted((tmp_path / "out" / OBJECTS).glob("*.parquet"))
        assert len(files) == 3
        for f in files:  # the same rows as the local pool's run of the same lines (at other line numbers)
            a, b = pq.read_table(f), pq.read_table(out / OBJECTS / f.name)
            assert a.drop_columns(["line"]).equals(b.drop_columns(["line"]))
    finally:
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()


def test_killed_run_resumes_to_the_same_rows(pool_run, manifest, tmp_path):
    out, _ = pool_run
    cmd = [sys.executable, "-m", "graspq.cli", "rank", str(manifest), "--out", str(tmp_path),
           "--chunk-size", "100", "--workers", "1", "--progress", "json"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            start_new_session=True)
    finished = 0
    try:
        for text in proc.stdout:
            if json.loads(text)["event"] == "object":
                finished += 1
                if finished == 2:
                    break
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and its pool workers, all at once
        proc.wait(30)
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    written = list((tmp_path / OBJECTS).glob("*.parquet"))
    assert 2 <= len(written) < len(SYNTH) + 2, "the kill must land halfway"
    assert not (tmp_path / GRASPS).exists()
    for f in written:  # whatever was written is whole
        assert pq.read_table(f).num_rows > 0

    r = graspq("rank", str(manifest), "--out", str(tmp_path), "--chunk-size", "100", "--quiet")
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["objects"]["skipped_already_complete"] == len(written)
    assert summary["objects"]["done_this_run"] == len(SYNTH) + 2 - len(written)
    t = _rows(tmp_path)
    assert t.equals(_rows(out))
    keys = list(zip(t["object"].to_pylist(), t["grasp_index"].to_pylist()))
    assert len(keys) == len(set(keys)), "no duplicate rows"
    assert not list((tmp_path / OBJECTS).glob(".tmp-*"))


def test_broken_mesh_is_reported_and_the_rest_completes(tmp_path):
    broken = tmp_path / "broken.stl"
    broken.write_text("solid nothing\nendsolid nothing\n")
    good = _lines()[:2]
    lines = [good[0],
             {"id": "broken", "mesh": str(broken), "synthesize": {"gripper": {"type": "parallel_jaw"}}},
             {"id": "missing", "mesh": "no/such/file.obj", "synthesize": {"gripper": {"type": "parallel_jaw"}}},
             {"id": "bad-count", "mesh": str(broken), "synthesize": {"gripper": {"type": "parallel_jaw"},
                                                                     "count": 0}},
             good[1]]
    m = _write(tmp_path / "m.jsonl", lines, "{not json\n")
    out = tmp_path / "out"
    r = graspq("rank", str(m), "--out", str(out), "--workers", "2")
    assert r.returncode == 1, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    fails = {f["line"]: f for f in summary["failures"]}
    assert set(fails) == {2, 3, 4, 6}
    assert fails[2]["id"] == "broken" and fails[2]["field"] == "mesh" and fails[2]["phase"] == "load"
    assert fails[3]["reason"] == "not_found" and fails[3]["field"] == "mesh"
    assert fails[4]["field"] == "synthesize.count" and fails[4]["phase"] == "manifest"
    assert fails[6]["reason"] == "malformed_json"
    assert summary["objects"]["complete"] == 2
    assert set(_rows(out)["object"].to_pylist()) == {good[0]["id"], good[1]["id"]}
    assert "line 2 (broken): mesh:" in r.stderr

    # fix the manifest: the rerun skips what is complete, redoes only what changed
    lines = [good[0], {**good[1], "synthesize": {**good[1]["synthesize"], "seed": 99}}]
    _write(m, lines)
    r = graspq("rank", str(m), "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objects"]["skipped_already_complete"] == 1
    assert [o["id"] for o in summary["objects_this_run"]] == [good[1]["id"]]
    assert set(_rows(out)["seed"].to_pylist()) == {0, 99}


def test_chunking_does_not_change_deterministic_metrics(tmp_path):
    line = {"id": "c", "mesh": str(MESHES / "trimesh_unit_cube.STL"), "units": "cm",
            "grasps": _contact_sets("trimesh_unit_cube.STL", "cm", 60, 4, 3), "metric": "signed_epsilon_l1",
            "metrics": ["epsilon_l1", "delta_l1"]}
    # a pose the service refuses (quaternion not unit), in the third chunk of 7
    poses = [{"position": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 1]}] * 16 + [
        {"position": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 0.5]}]
    bad = {"id": "p", "mesh": line["mesh"], "units": "cm", "grasps": poses}
    m = _write(tmp_path / "m.jsonl", [line, bad])
    a = run(m, tmp_path / "a", workers=1, chunk_size=7)
    b = run(m, tmp_path / "b", workers=1, chunk_size=10_000)
    assert a["exit_status"] == b["exit_status"] == 1
    ta, tb = (_rows(tmp_path / x).drop_columns(["seed"]) for x in "ab")
    assert ta.num_rows == 60 and ta.equals(tb)
    for s in (a, b):  # the failure names the grasp by its index in the line, whatever the chunk
        (f,) = s["failures"]
        assert (f["line"], f["field"], f["reason"]) == (2, "grasps[16].quaternion_xyzw", "not_unit")


def test_batch_rows_equal_the_service_answers(pool_run, tmp_path):
    out, _ = pool_run
    t = _rows(out)
    server = Server(tmp_path / "data", {"GRASPQ_MAX_BATCH": "10000"})
    try:
        http = server.client
        lines = {x["id"]: x for x in _lines()}
        for oid, name, units in [("pybullet_mug", "pybullet_mug.obj", "m"),
                                 ("trimesh_torus", "trimesh_torus.STL", "cm")]:
            mesh_id = upload(http, name, units=units).json()["mesh_id"]
            got = http.post("/v1/grasps/synthesize", json={**lines[oid]["synthesize"], "mesh_id": mesh_id}).json()
            rows = t.filter(pc.equal(t["object"], oid)).to_pylist()
            assert len(rows) == len(got["grasps"]) > 0
            for row, g in zip(rows, got["grasps"]):
                assert row["positions"] == [c["position"] for c in g["contacts"]]
                assert row["epsilon_l1"] == g["quality"]["epsilon_l1"]
                assert row["robust_epsilon"] == g["robust"]["mean_epsilon"]
                assert row["pose_matrix"] == g["pose"]["matrix"]
                # every measure the service gave (its JSON leaves out nulls)
                assert _without_nulls(row["quality"]) == g["quality"]
        mesh_id = upload(http, "trimesh_torus.STL", units="cm").json()["mesh_id"]
        body = {k: v for k, v in lines["torus-poses"].items() if k not in ("id", "mesh", "units")}
        got = http.post("/v1/grasps/rank", json={**body, "mesh_id": mesh_id}).json()["results"]
        rows = t.filter(pc.equal(t["object"], "torus-poses")).to_pylist()
        assert [r["grasp_index"] for r in rows] == [x["index"] for x in got]
        assert [r["value"] for r in rows] == [x["value"] for x in got]
    finally:
        server.stop()


def test_synthesize_command(tmp_path, capsys):
    cube = str(MESHES / "trimesh_unit_cube.STL")
    # a 1 cm cube: its contact pairs all lie within the default 1 cm separation, so ask for
    # 2 mm to get three distinct ones
    args = ["synthesize", cube, "--units", "cm", "--count", "3", "--robust-samples", "4", "--seed", "2",
            "--request", json.dumps({"separation": {"distance": 0.002}})]
    r = graspq(*args, "--out", str(tmp_path / "g.json"))
    assert r.returncode == 0, r.stderr
    body = json.loads((tmp_path / "g.json").read_text())
    assert len(body["grasps"]) == 3 and len(body["mesh_id"]) == 64
    value = [g["value"] for g in body["grasps"]]  # best first by the default ranking metric
    assert body["metric"] == DEFAULT_METRIC and value == sorted(value, reverse=True)
    assert all(g["robust"]["samples"] == 4 for g in body["grasps"])
    # in-process (stdout) gives the same answer: same seed, same grasps
    assert main([*args, "--indent", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["grasps"] == body["grasps"]
    assert main(["synthesize", cube, "--count", "0"]) == 2
    assert "synthesize.count" in capsys.readouterr().err
    assert main(["synthesize", cube, "--metric", "robust_lower"]) == 2
    assert "synthesize.robust" in capsys.readouterr().err
    assert main(["synthesize", str(tmp_path / "none.stl")]) == 2
    assert "mesh: no such file" in capsys.readouterr().err


@pytest.mark.parametrize("line,field,reason", [
    ({"mesh": "a.stl"}, "synthesize", "missing"),
    ({"mesh": "a.stl", "synthesize": {"gripper": {"type": "claw"}}}, "synthesize.gripper", "union_tag_invalid"),
    ({"mesh": "a.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}, "metric": "robust_epsilon"}},
     "synthesize.robust", "value_error"),
    ({"mesh": "a.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}}, "friction": 1}, "friction",
     "extra_forbidden"),
    ({"mesh": "a.stl", "grasps": [], "metric": "epsilon_l1"}, "grasps", "too_short"),
    ({"mesh": "a.stl", "grasps": [{"position": [0, 0, 0]}]}, "grasps[0].matrix", "value_error"),  # no orientation
    ({"mesh": "a.stl", "grasps": [{"position": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 1]}],
      "metric": "robust_lower"}, "robust", "required"),
    ({"mesh": "a.xyz", "synthesize": {"gripper": {"type": "parallel_jaw"}}}, "format", "unknown_format"),
    ({"mesh": "a.stl", "units": "ft", "synthesize": {}}, "units", "literal_error"),
    ({"mesh": "a.stl", "scale": True, "synthesize": {}}, "scale", "float_type"),  # JSON's types, as the API
    ({"mesh": "a.stl", "scale": "2", "synthesize": {}}, "scale", "float_type"),
    ({"mesh": "a.stl", "synthesize": {"mesh_id": "x", "gripper": {"type": "parallel_jaw"}}}, "mesh_id",
     "not_allowed"),
    ([1, 2], "line", "not_an_object"),
])
def test_bad_lines_name_the_field(line, field, reason):
    r = parse_line(line, 4, Path("/data"))
    assert (r.line, r.field, r.reason) == (4, field, reason), r


def test_manifest_ids_paths_and_directories(tmp_path):
    (tmp_path / "sub").mkdir()
    for name in ("trimesh_unit_cube.STL", "trimesh_7_8ths_cube.stl"):
        (tmp_path / "sub" / name).write_bytes((MESHES / name).read_bytes())
    (tmp_path / "notes.txt").write_text("not a mesh")
    specs, fails = read_manifest(tmp_path, directory_request={"gripper": {"type": "parallel_jaw"}, "count": 2})
    assert fails == [] and [s.id for s in specs] == ["sub/trimesh_7_8ths_cube.stl", "sub/trimesh_unit_cube.STL"]
    assert specs[0].mesh == str((tmp_path / "sub" / "trimesh_7_8ths_cube.stl").resolve())
    m = _write(tmp_path / "m.jsonl", [{"id": "a", "mesh": "sub/trimesh_unit_cube.STL", "synthesize": {
        "gripper": {"type": "parallel_jaw"}}}, {"id": "a", "mesh": "sub/trimesh_unit_cube.STL", "synthesize": {
        "gripper": {"type": "parallel_jaw"}, "count": 10}}])
    specs, fails = read_manifest(m)
    assert [f.field for f in fails] == ["id"] and fails[0].reason == "duplicate"
    # defaults written out or left implicit: the same fingerprint
    a = parse_line({"mesh": "x.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}}}, 1, tmp_path)
    b = parse_line({"mesh": "x.stl", "units": "m", "synthesize": {"gripper": {"type": "parallel_jaw"},
                                                                  "count": 10, "seed": 0}}, 7, tmp_path)
    c = parse_line({"mesh": "x.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}, "seed": 1}}, 1, tmp_path)
    assert a.fingerprint == b.fingerprint != c.fingerprint


def test_quality_metrics_without_epsilon_keep_the_ranking_value(tmp_path):
    """`quality_metrics` chooses the measures kept in `quality`; the epsilon_l1 column (and
    `value`, the ranking metric's) is filled whatever it names, and force_closure (an object
    in the service's answer) is flattened into force_closure_margin."""
    base = {"mesh": str(MESHES / "trimesh_7_8ths_cube.stl"), "units": "mm"}
    synth = {"gripper": {"type": "point_contacts", "count": 3}, "count": 4, "seed": 2}
    lines = [{"id": "default", **base, "synthesize": synth},
             {"id": "fc", **base, "synthesize": {**synth, "quality_metrics": ["force_closure"]}},
             {"id": "none", **base, "synthesize": {**synth, "quality_metrics": []}}]
    s = run(_write(tmp_path / "m.jsonl", lines), tmp_path / "out", workers=1)
    assert s["exit_status"] == 0, s["failures"]
    t = _rows(tmp_path / "out")
    by = {oid: t.filter(pc.equal(t["object"], oid)).to_pylist() for oid in ("default", "fc", "none")}
    assert len(by["default"]) == 4
    eps = [r["epsilon_l1"] for r in by["default"]]
    assert all(e is not None for e in eps) and max(eps) > 0
    for oid, keys in (("default", {"epsilon_l1", "force_closure"}), ("fc", {"force_closure"}), ("none", set())):
        assert [r["epsilon_l1"] for r in by[oid]] == eps, oid
        assert [r["value"] for r in by[oid]] == eps, oid
        assert all(set(_without_nulls(r["quality"])) == keys for r in by[oid]), oid
    for r in by["fc"]:
        fc = r["quality"]["force_closure"]
        assert r["force_closure_margin"] == (fc["margin"] if fc["closed"] else 0.0)
        assert fc["closed"] or r["epsilon_l1"] == 0  # the inscribed pyramid closes only if the cone does
    assert all(r["force_closure_margin"] is None for r in by["none"])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_exit_when_the_run_is_killed_alone(manifest, tmp_path):
    """SIGKILL to the command only (not its process group, as `kill -9 PID` does): the pool's
    processes (forked from the forkserver, not from the command) must not outlive it."""
    cmd = [sys.executable, "-m", "graspq.cli", "rank", str(manifest), "--out", str(tmp_path),
           "--chunk-size", "100", "--workers", "2", "--progress", "json"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            start_new_session=True)
    try:
        for text in proc.stdout:
            if json.loads(text)["event"] == "object":
                break
        family = descendants(proc.pid)
        assert len(family) >= 2, family  # the forkserver and at least one worker
    finally:
        proc.kill()
        proc.wait(30)
        proc.stdout.close()
    try:
        for _ in range(200):
            left = {p for p in family if alive(p)}
            if not left:
                break
            time.sleep(0.1)
        assert not left, f"pool processes outlived the killed run: {sorted(left)}"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of this test's own run
        except ProcessLookupError:
            pass


SHORT_PROTOCOL = {"shake_axes": ["x", "rz"], "lift_time": 0.3, "hold_time": 0.05}


def test_rank_simulate_adds_the_sim_columns_and_resumes(tmp_path):
    ball = {"id": "ball", "mesh": str(MESHES / "ycb_tennis_ball.obj"),
            "synthesize": {"gripper": {"type": "parallel_jaw"}, "count": 3, "seed": 0, "mass": 0.058},
            "simulate": {"mass": 0.058}}  # the default protocol: synthesised grasps hold through it
    # poses to rank, simulated with the --simulate settings; the last starts too wide for the gripper
    poses = {"id": "cube-poses", "mesh": str(MESHES / "trimesh_unit_cube.STL"), "units": "cm",
             "grasps": [{"position": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 1], "opening": 0.02},
                        {"position": [0.3, 0, 0], "quaternion_xyzw": [0, 0, 0, 1]}]}
    plain = {"id": "plain", "mesh": str(MESHES / "trimesh_unit_cube.STL"), "units": "cm",
             "grasps": [{"position": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 1]}]}
    m = _write(tmp_path / "m.jsonl", [ball, poses])
    simulate = json.dumps({"density": 1000, "protocol": SHORT_PROTOCOL, "decomposition": {"method": "convex_hull"}})
    out = tmp_path / "out"
    r = graspq("rank", str(m), "--out", str(out), "--simulate", simulate, "--quiet")
    assert r.returncode == 0, r.stderr
    t = _rows(out)
    sim_cols = [c for c in t.column_names if c.startswith("sim_")]
    assert sim_cols == ["sim_success", "sim_reason", "sim_slip_distance", "sim_slip_rotation", "sim_lost_at",
                        "sim_contact_points", "sim_approach_collision"]
    rows = t.to_pylist()
    assert all(x["sim_success"] is not None and x["sim_contact_points"] is not None for x in rows)
    balls = [x for x in rows if x["object"] == "ball"]
    assert len(balls) == 3 and all(x["sim_success"] for x in balls)  # synthesised tennis-ball grasps hold
    cube = {x["grasp_index"]: x for x in rows if x["object"] == "cube-poses"}
    assert cube[1]["sim_reason"] == "no_contact" and cube[1]["sim_lost_at"] == "close"  # 30 cm away
    # the same answers as the API's operation on the same poses
    from graspq.api import domain_simulate
    from graspq.api.schemas_simulate import SimulateRequest
    from graspq.batch.jobs import load_object_mesh

    store = load_object_mesh({"mesh": ball["mesh"], "format": "obj", "units": "m", "scale": 1.0})
    grasps = [{"position": x["pose_matrix"][0][3:] + x["pose_matrix"][1][3:] + x["pose_matrix"][2][3:],
               "matrix": x["pose_matrix"], "opening": x["opening"]} for x in balls]
    req = SimulateRequest.model_validate({**ball["simulate"], "mesh_id": store.mesh_id, "grasps": grasps})
    got = domain_simulate.simulate(req, store, out / "sim-cache")
    assert got["decomposition"]["cached"]  # the run's cache, under the output directory
    assert [x["sim_slip_distance"] for x in balls] == [g["slip_distance"] for g in got["results"]]
    assert [x["sim_success"] for x in balls] == [g["success"] for g in got["results"]]
    # on Dask, the same rows
    dask = graspq("rank", str(m), "--out", str(tmp_path / "dask"), "--simulate", simulate, "--scheduler", "local:2",
                  "--quiet")
    assert dask.returncode == 0, dask.stderr
    assert _rows(tmp_path / "dask").equals(t)
    # resumable: a rerun skips both; a changed protocol is a different object
    again = run(m, out, workers=1, simulate=json.loads(simulate))
    assert again["objects"]["skipped_already_complete"] == 2 and again["objects"]["done_this_run"] == 0
    ball["simulate"]["protocol"] = {**SHORT_PROTOCOL, "hold_time": 0.1}
    _write(m, [ball, poses, plain])
    changed = run(m, out, workers=1, simulate=json.loads(simulate))
    assert changed["exit_status"] == 0
    assert sorted(o["id"] for o in changed["objects_this_run"]) == ["ball", "plain"]
    assert _rows(out).filter(pc.equal(_rows(out)["object"], "plain"))["sim_success"].null_count == 0


@pytest.mark.parametrize("line,field,reason", [
    ({"mesh": "a.stl", "grasps": [{"contacts": [{"position": [0, 0, 0], "normal": [1, 0, 0]}]}],
      "simulate": {"mass": 1.0}}, "simulate", "needs_poses"),
    ({"mesh": "a.stl", "synthesize": {"gripper": {"type": "point_contacts"}}, "simulate": {"mass": 1.0}},
     "simulate", "needs_poses"),
    ({"mesh": "a.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}}, "simulate": {}}, "simulate.mass",
     "value_error"),
    ({"mesh": "a.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}},
      "simulate": {"mass": 1.0, "protocol": {"lift_height": -1}}}, "simulate.protocol.lift_height",
     "greater_than_equal"),
    ({"mesh": "a.stl", "synthesize": {"gripper": {"type": "parallel_jaw"}}, "simulate": 3}, "simulate",
     "dict_type"),
])
def test_bad_simulate_lines_name_the_field(line, field, reason):
    r = parse_line(line, 2, Path("/data"))
    assert (r.line, r.field, r.reason) == (2, field, reason), r
