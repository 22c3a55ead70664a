"""Faults: SIGKILL during an upload and during a synthesis, a data directory that cannot
be written or is full, solver and request time limits, and load shedding over capacity.

After every crash the server is restarted on the same data directory and the store must
be consistent: SQLite in WAL mode and intact, every listed mesh complete (its file's
content hash is its id), no temporary file left, and the client's retry of the same
upload idempotent (the id computed from the bytes, 201 once, then 200).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import resource
import shutil
import signal
import socket
import sqlite3
import threading
import time
from pathlib import Path

import httpx
import pytest

from _processes import alive, descendants
from _service_server import CUBE, MESHES, Server, assert_problem
from graspq.service.store import mesh_id_for

BIG = "ycb_power_drill.obj"  # 1.4 MB, 16k faces: parsing and writing take a while


def kill(server: Server) -> None:
    os.kill(server.proc.pid, signal.SIGKILL)
    server.proc.wait(10)
    server.client.close()
    server.log.close()


def upload_raw(client: httpx.Client, name: str, units: str = "m") -> httpx.Response:
    data = (MESHES / name).read_bytes()
    return client.post("/v1/meshes", params={"format": name.rsplit(".", 1)[1].lower(), "units": units},
                       content=data, headers={"content-type": "application/octet-stream"})


def assert_store_consistent(data_dir: Path, client: httpx.Client) -> list[dict]:
    """SQLite in WAL mode and intact; every listed mesh complete; no temporary file."""
    with sqlite3.connect(data_dir / "graspq.sqlite3") as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert not list(data_dir.rglob(".tmp-*")), "a partial file survived the restart"
    items = client.get("/v1/meshes", params={"limit": 500}).json()["items"]
    for m in items:
        path = data_dir / "meshes" / m["mesh_id"][:2] / f"{m['mesh_id']}.{m['format']}"
        data = path.read_bytes()
        assert len(data) == m["size_bytes"]
        assert mesh_id_for(data, m["format"], m["units"], m["scale"]) == m["mesh_id"], "a listed mesh is partial"
        assert client.get(f"/v1/meshes/{m['mesh_id']}").status_code == 200
    return items


def retry_is_idempotent(client: httpx.Client, name: str, units: str) -> None:
    data = (MESHES / name).read_bytes()
    expected = mesh_id_for(data, name.rsplit(".", 1)[1].lower(), units, 1.0)
    first = upload_raw(client, name, units)
    assert first.status_code in (200, 201), first.text
    assert first.json()["mesh_id"] == expected
    again = upload_raw(client, name, units)
    assert again.status_code == 200 and again.json()["mesh_id"] == expected


def test_sigkill_during_uploads_then_restart(tmp_path):
    data_dir = tmp_path / "data"
    server = Server(data_dir)
    body = (MESHES / BIG).read_bytes()
    # 1. killed while the body is still arriving (half of it sent on a raw socket)
    with socket.create_connection(("127.0.0.1", server.port)) as s:
        s.sendall(f"POST /v1/meshes?format=obj&units=mm HTTP/1.1\r\nHost: x\r\n"
                  f"Content-Type: application/octet-stream\r\nContent-Length: {len(body)}\r\n\r\n".encode())
        s.sendall(body[: len(body) // 2])
        time.sleep(0.2)
        kill(server)
    # 2. a dead writer's partial file, as a SIGKILL between write and rename leaves it
    shard = data_dir / "meshes" / "ab"
    shard.mkdir(parents=True, exist_ok=True)
    (shard / ".tmp-dead.part").write_bytes(body[:1000])
    # 3. killed while parsing or writing, at several moments
    for units, delay in (("m", 0.05), ("cm", 0.2), ("in", 0.5)):
        server = Server(data_dir)
        pool = cf.ThreadPoolExecutor(1)
        fut = pool.submit(upload_raw, httpx.Client(base_url=server.url, timeout=30), BIG, units)
        time.sleep(delay)
        kill(server)
        try:
            fut.result(30)
        except httpx.HTTPError:
            pass  # the connection died with the server: the client will retry
        pool.shutdown()
    server = Server(data_dir)
    try:
        assert_store_consistent(data_dir, server.client)
        for units in ("m", "cm", "in", "mm"):
            retry_is_idempotent(server.client, BIG, units)
        items = assert_store_consistent(data_dir, server.client)
        assert len({m["mesh_id"] for m in items}) == len(items) == 4
        assert server.unhandled() == 0
    finally:
        server.stop()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_sigkill_leaves_no_parser_process_behind(tmp_path):
    """The upload parsers (a forkserver and its worker) exit when the server is killed:
    an idle worker is not told, and it kept the forkserver alive too, after every crash."""
    server = Server(tmp_path / "data")
    assert upload_raw(server.client, "ycb_banana.obj").status_code == 201
    parsers = descendants(server.proc.pid)
    assert parsers, "the upload was parsed in no child process"
    kill(server)
    deadline = time.monotonic() + 20
    while left := [p for p in parsers if alive(p)]:
        assert time.monotonic() < deadline, f"parser processes outlived the killed server: {left}"
        time.sleep(0.2)


def test_sigkill_during_synthesis_then_restart(tmp_path):
    data_dir = tmp_path / "data"
    server = Server(data_dir)
    mesh_id = upload_raw(server.client, "ycb_banana.obj").json()["mesh_id"]
    request = {"mesh_id": mesh_id, "gripper": {"type": "parallel_jaw"}, "count": 100,
               "robust": {"samples": 150}, "metric": "robust_epsilon", "seed": 3}
    pool = cf.ThreadPoolExecutor(1)
    fut = pool.submit(httpx.Client(base_url=server.url, timeout=60).post, "/v1/grasps/synthesize", json=request)
    time.sleep(0.3)
    assert not fut.done(), "synthesis finished before the kill; make it longer"
    kill(server)
    with pytest.raises(httpx.HTTPError):
        fut.result(30)
    pool.shutdown()
    server = Server(data_dir)
    try:
        items = assert_store_consistent(data_dir, server.client)
        assert [m["mesh_id"] for m in items] == [mesh_id]
        small = {**request, "count": 3, "robust": {"samples": 5}}
        a = server.client.post("/v1/grasps/synthesize", json=small)
        b = server.client.post("/v1/grasps/synthesize", json=small)
        assert a.status_code == 200, a.text
        assert a.json()["grasps"] == b.json()["grasps"]  # seeded: the same answer
        retry_is_idempotent(server.client, "ycb_banana.obj", "m")
    finally:
        server.stop()


def _writes_blocked(directory: Path) -> bool:
    try:
        (directory / ".probe").write_bytes(b"x")
    except OSError:
        return True
    (directory / ".probe").unlink()
    return False


def test_unwritable_data_directory_answers_503(tmp_path):
    """chmod a-w when it stops writes (not root); as root, where chmod does not, the
    directory the store writes into is replaced by a regular file (ENOTDIR)."""
    data_dir = tmp_path / "data"
    server = Server(data_dir)
    try:
        kept = upload_raw(server.client, "trimesh_unit_cube.STL").json()["mesh_id"]
        meshes = data_dir / "meshes"
        modes = {p: p.stat().st_mode for p in [meshes, *meshes.iterdir()]}
        for p in modes:
            p.chmod(0o555)
        how = "chmod"
        if not _writes_blocked(meshes):  # root: permissions do not apply
            for p, mode in modes.items():
                p.chmod(mode)
            shutil.move(meshes, tmp_path / "moved-meshes")
            meshes.write_bytes(b"not a directory")
            how = "collision"
        r = upload_raw(server.client, "trimesh_7_8ths_cube.stl")
        body = assert_problem(r, 503, "data_dir")
        assert body["type"].endswith("store-unavailable") and r.headers["retry-after"]
        assert server.client.get("/readyz").status_code == 503
        assert server.client.get("/healthz").status_code == 200
        # what is stored can still be read
        assert server.client.get(f"/v1/meshes/{kept}").status_code == 200
        assert server.client.post("/v1/quality", json={"contacts": CUBE, "mesh_id": kept,
                                                       "metrics": ["epsilon_l1"]}).status_code == 200
        # repaired: writes work again, and nothing half-written is visible
        if how == "chmod":
            for p, mode in modes.items():
                p.chmod(mode)
        else:
            meshes.unlink()
            shutil.move(tmp_path / "moved-meshes", meshes)
        assert upload_raw(server.client, "trimesh_7_8ths_cube.stl").status_code == 201
        assert server.client.get("/readyz").status_code == 200
        assert len(assert_store_consistent(data_dir, server.client)) == 2
        assert server.unhandled() == 0
    finally:
        server.stop()


def test_full_data_directory_answers_507(tmp_path):
    """A file-size limit on the server process (RLIMIT_FSIZE, which holds for root too):
    writing a file past it fails with EFBIG, as a full disk fails with ENOSPC."""
    data_dir = tmp_path / "data"
    server = Server(data_dir)
    try:
        limit = 1_000_000
        resource.prlimit(server.proc.pid, resource.RLIMIT_FSIZE, (limit, limit))
        assert (MESHES / BIG).stat().st_size > limit
        body = assert_problem(upload_raw(server.client, BIG), 507, "data_dir")
        assert body["type"].endswith("store-full")
        assert upload_raw(server.client, "trimesh_unit_cube.STL").status_code == 201  # small files fit
        assert server.client.get("/healthz").status_code == 200
        items = assert_store_consistent(data_dir, server.client)
        assert [m["faces"] for m in items] == [12]
        assert server.unhandled() == 0
    finally:
        server.stop()


def test_solver_time_limit_is_a_status(tmp_path):
    server = Server(tmp_path / "data", {"GRASPQ_SOLVER_TIME_LIMIT_S": "1e-7"})
    try:
        r = server.client.post("/v1/forces", json={"contacts": CUBE, "external_wrenches": [[0, 0, -9.81, 0, 0, 0]] * 3})
        assert r.status_code == 200, r.text
        assert [x["status"] for x in r.json()["results"]] == ["time_limit"] * 3
        assert all(x.get("forces") is None for x in r.json()["results"])
        # the closure solvers of /v1/quality get the same limit: undecided, not "not closed"
        q = server.client.post("/v1/quality", json={"contacts": CUBE, "metrics": [
            "force_closure", "force_closure_linearized", "form_closure"]})
        assert q.status_code == 200, q.text
        for name in ("force_closure", "force_closure_linearized"):
            c = q.json()[name]
            assert c["status"] == "time_limit" and c["closed"] is False and c.get("margin") is None, (name, c)
        # four frictionless contacts span rank 3 < 6: decided by the rank test, no solver needed
        assert q.json()["form_closure"] == {**q.json()["form_closure"], "status": "optimal", "closed": False, "rank": 3}
    finally:
        server.stop()


def test_request_time_limit_answers_503(tmp_path):
    server = Server(tmp_path / "data", {"GRASPQ_TIME_LIMIT_S": "0.01", "GRASPQ_MAX_WRENCHES": "2000"})
    try:
        many = [[0, 0, -9.81, 0.1 * i, 0, 0] for i in range(2000)]
        r = server.client.post("/v1/forces", json={"contacts": CUBE, "external_wrenches": many})
        body = assert_problem(r, 503, "body")
        assert body["type"].endswith("time-limit") and r.headers["retry-after"]
        assert server.client.get("/healthz").status_code == 200
        # the abandoned computation is counted while it still holds its thread, then released
        text = server.client.get("/metrics").text
        assert "graspq_time_limit_exceeded_total 1.0" in text
        deadline = time.monotonic() + 60
        while "graspq_compute_abandoned 0.0" not in text and time.monotonic() < deadline:
            time.sleep(0.2)
            text = server.client.get("/metrics").text
        assert "graspq_compute_abandoned 0.0" in text
        # the pool is free again: a small request answers (a few tries: at a 10 ms limit, a
        # loaded or slowed machine can take longer for one of them)
        for _ in range(5):
            ok = server.client.post("/v1/forces", json={"contacts": CUBE, "external_wrenches": many[:1]})
            if ok.status_code == 200:
                break
            assert_problem(ok, 503, "body")
        assert ok.status_code == 200 and ok.json()["results"][0]["status"] == "optimal", ok.text
    finally:
        server.stop()


def test_over_capacity_sheds_with_503_and_retry_after(tmp_path):
    env = {"GRASPQ_MAX_INFLIGHT": "1", "GRASPQ_MAX_QUEUE": "1", "GRASPQ_QUEUE_TIMEOUT_S": "30",
           "GRASPQ_RETRY_AFTER_S": "2", "GRASPQ_THREADS": "1", "GRASPQ_MAX_WRENCHES": "1000"}
    server = Server(tmp_path / "data", env)
    slow = {"contacts": CUBE, "external_wrenches": [[0, 0, -9.81, 0.1 * i, 0, 0] for i in range(1000)]}
    barrier = threading.Barrier(12)

    def one(_):
        with httpx.Client(base_url=server.url, timeout=60) as c:
            barrier.wait()
            return c.post("/v1/forces", json=slow)

    try:
        with cf.ThreadPoolExecutor(12) as pool:
            answers = list(pool.map(one, range(12)))
        codes = sorted(r.status_code for r in answers)
        assert set(codes) == {200, 503}, codes
        assert codes.count(200) >= 2  # the one running and the one queued
        for r in answers:
            if r.status_code == 503:
                body = assert_problem(r, 503, "request")
                assert body["type"].endswith("overloaded") and r.headers["retry-after"] == "2"
                assert body["errors"][0]["reason"] == "queue_full"
        # health and metrics are never shed; the shed requests are counted
        assert server.client.get("/healthz").status_code == 200
        text = server.client.get("/metrics").text
        assert f'graspq_shed_total{{reason="queue_full"}} {float(codes.count(503))}' in text
        # once the burst is over, requests are served again
        assert server.client.post("/v1/quality", json={"contacts": CUBE, "metrics": ["epsilon_l1"]}).status_code == 200
    finally:
        server.stop()


def test_queue_timeout_sheds(tmp_path):
    env = {"GRASPQ_MAX_INFLIGHT": "1", "GRASPQ_MAX_QUEUE": "8", "GRASPQ_QUEUE_TIMEOUT_S": "0.05",
           "GRASPQ_THREADS": "1"}
    server = Server(tmp_path / "data", env)
    slow = {"contacts": CUBE, "external_wrenches": [[0, 0, -9.81, 0.1 * i, 0, 0] for i in range(1000)]}
    try:
        with cf.ThreadPoolExecutor(4) as pool:
            answers = list(pool.map(lambda _: httpx.post(server.url + "/v1/forces", json=slow, timeout=60), range(4)))
        shed = [r for r in answers if r.status_code == 503]
        assert shed and any(r.status_code == 200 for r in answers)
        assert {assert_problem(r, 503, "request")["errors"][0]["reason"] for r in shed} <= {"queue_timeout", "queue_full"}
    finally:
        server.stop()


def test_runtime_run_hands_back_results_errors_limits_and_drops():
    """Runtime.run, the thread hop of every computation: the worker's result, its exception,
    503 past the time limit (the running thread counted as abandoned until it ends), and a
    computation the pool drops before it runs (shut down) cancels its request at once."""
    import asyncio
    from types import SimpleNamespace

    from graspq.service.errors import ProblemError
    from graspq.service.runtime import Metrics, Runtime

    async def scenario():
        pool = cf.ThreadPoolExecutor(1)
        metrics = Metrics()
        rt = Runtime(SimpleNamespace(time_limit_s=0.2, retry_after_s=1), None, pool, metrics)
        assert await rt.run(lambda a, b: a + b, 2, 3) == 5
        with pytest.raises(ZeroDivisionError):
            await rt.run(lambda: 1 / 0)
        with pytest.raises(ProblemError) as exc:
            await rt.run(time.sleep, 0.6)
        assert exc.value.status_code == 503
        assert metrics.abandoned._value.get() == 1
        await asyncio.sleep(0.6)
        assert metrics.abandoned._value.get() == 0
        blocker = asyncio.ensure_future(rt.run(time.sleep, 0.15))
        queued = asyncio.ensure_future(rt.run(lambda: "never"))
        await asyncio.sleep(0.02)
        pool.shutdown(wait=False, cancel_futures=True)
        t0 = time.perf_counter()
        with pytest.raises(asyncio.CancelledError):
            await queued
        assert time.perf_counter() - t0 < 0.1
        assert await blocker is None  # the one already running still answers
        assert metrics.in_flight._value.get() == 0

        pool = cf.ThreadPoolExecutor(1)  # a request that goes away takes its queued job with it
        rt = Runtime(SimpleNamespace(time_limit_s=5, retry_after_s=1), None, pool, metrics)
        ran = []
        blocker = asyncio.ensure_future(rt.run(time.sleep, 0.2))
        queued = asyncio.ensure_future(rt.run(ran.append, 1))
        await asyncio.sleep(0.02)
        queued.cancel()
        with pytest.raises(asyncio.CancelledError):
            await queued
        await blocker
        await asyncio.sleep(0.05)
        assert ran == [] and metrics.abandoned._value.get() == 0

        def own_timeout():  # fn's own TimeoutError is its error, not the time limit's 503
            raise TimeoutError("the robot's own")

        with pytest.raises(TimeoutError, match="robot"):
            await rt.run(own_timeout)
        pool.shutdown()

    asyncio.run(scenario())
