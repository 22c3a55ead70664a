"""A typed Python client for the GraspQ REST API v1 (sync and async, on httpx).

    from graspq.client import GraspQClient
    with GraspQClient("http://127.0.0.1:8000") as c:
        mesh = c.upload_mesh("../shared/meshes/ycb_banana.obj")
        q = c.quality(contacts, mesh_id=mesh["mesh_id"], metrics=["epsilon_l1"])

Errors come back as :class:`APIError` carrying the problem+json document.
"""

from __future__ import annotations

import json
from os import PathLike
from pathlib import Path
from typing import Any, Iterator, Literal, Sequence, TypedDict

import httpx

Vector = Sequence[float]


class ContactDict(TypedDict, total=False):
    position: Vector
    normal: Vector  # unit, pointing INTO the object
    friction: float
    torsional_friction: float
    model: Literal["frictionless", "hard", "soft"]
    tangent: Vector


class APIError(Exception):
    """A 4xx/5xx answer. ``problem`` is the RFC 9457 document (type, title, status,
    detail, errors: [{field, reason, message}])."""

    def __init__(self, status: int, problem: dict):
        self.status = status
        self.problem = problem
        super().__init__(f"{status} {problem.get('title', '')}: {problem.get('detail', '')}")


def _check(r: httpx.Response) -> httpx.Response:
    if r.status_code >= 400:
        try:
            problem = r.json()
        except ValueError:
            problem = {"status": r.status_code, "detail": r.text}
        raise APIError(r.status_code, problem)
    return r


def _list(x):
    return None if x is None else [list(v) for v in x]


def _grasp(contacts: Sequence[ContactDict], **fields: Any) -> dict:
    return {"contacts": list(contacts), **{k: v for k, v in fields.items() if v is not None}}


def _simulation(mesh_id: str, grasps: Sequence[dict], mass: float | None, density: float | None,
                **fields: Any) -> dict:
    given = {"mass": mass, "density": density}  # the server refuses both or neither
    return {"mesh_id": mesh_id, "grasps": list(grasps), **{k: v for k, v in given.items() if v is not None}, **fields}


def _rank(mesh_id: str, grasps: Sequence[dict], metric: str | None, **fields: Any) -> dict:
    """A rank body; without ``metric`` the server's default (the one it documents) applies."""
    return {"mesh_id": mesh_id, "grasps": list(grasps), **({} if metric is None else {"metric": metric}), **fields}


def _boxes(gripper: dict | None, opening: float) -> dict:
    return {"gripper": dict(gripper or {"type": "parallel_jaw"}), "opening": opening}


def _mesh_request(source: str | PathLike | bytes, format: str | None, units: str, scale: float):
    if isinstance(source, (bytes, bytearray)):
        data = bytes(source)
        if format is None:
            raise ValueError("format is required when uploading bytes")
    else:
        path = Path(source)
        data = path.read_bytes()
        format = format or path.suffix.lstrip(".").lower()
    return {"format": format, "units": units, "scale": scale}, data


class GraspQClient:
    """Synchronous client. Every method returns the decoded JSON answer."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", timeout: float = 60.0,
                 client: httpx.Client | None = None):
        self._http = client or httpx.Client(base_url=base_url, timeout=timeout)

    def __enter__(self) -> "GraspQClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def _post(self, path: str, body: dict) -> dict:
        return _check(self._http.post(path, json=body)).json()

    # operations
    def health(self) -> dict:
        return _check(self._http.get("/healthz")).json()

    def ready(self) -> dict:
        return _check(self._http.get("/readyz")).json()

    # meshes
    def upload_mesh(self, source: str | PathLike | bytes, *, format: str | None = None,
                    units: str = "m", scale: float = 1.0) -> dict:
        params, data = _mesh_request(source, format, units, scale)
        return _check(self._http.post("/v1/meshes", params=params, content=data,
                                      headers={"content-type": "application/octet-stream"})).json()

    def list_meshes(self, offset: int = 0, limit: int = 50) -> dict:
        return _check(self._http.get("/v1/meshes", params={"offset": offset, "limit": limit})).json()

    def get_mesh(self, mesh_id: str) -> dict:
        return _check(self._http.get(f"/v1/meshes/{mesh_id}")).json()

    def delete_mesh(self, mesh_id: str) -> None:
        _check(self._http.delete(f"/v1/meshes/{mesh_id}"))

    def mesh_geometry(self, mesh_id: str) -> dict:
        """GET /v1/meshes/{mesh_id}/geometry: ``vertices`` (m) and ``faces`` (vertex
        indices), as loaded and repaired, with the centre of mass, torque scale and bounds."""
        return _check(self._http.get(f"/v1/meshes/{mesh_id}/geometry")).json()

    def gripper_boxes(self, opening: float, gripper: dict | None = None) -> dict:
        """POST /v1/grippers/parallel-jaw/boxes: the gripper's collision boxes and pads at
        ``opening`` (m), and ``hand_from_grasp``; ``gripper`` as in synthesis (default the
        Franka Emika Hand)."""
        return self._post("/v1/grippers/parallel-jaw/boxes", _boxes(gripper, opening))

    # analysis
    def grasp_map(self, contacts: Sequence[ContactDict], **fields: Any) -> dict:
        return self._post("/v1/grasp-map", _grasp(contacts, **fields))

    def quality(self, contacts: Sequence[ContactDict], *, metrics: Sequence[str] | None = None,
                **fields: Any) -> dict:
        return self._post("/v1/quality", _grasp(contacts, metrics=metrics, **fields))

    def forces(self, contacts: Sequence[ContactDict], *, external_wrenches: Sequence[Vector] | None = None,
               objective: str = "min_normal_sum", max_normal_force: float | None = None,
               **fields: Any) -> dict:
        """Optimal contact forces for ``external_wrenches``, or for a ``motion`` /
        ``trajectory`` (with ``body``), plus ``environment``, ``hand`` and
        ``joint_torque_limits``, ``max_acceleration`` as keyword fields."""
        return self._post("/v1/forces", _grasp(contacts, external_wrenches=_list(external_wrenches),
                                               objective=objective, max_normal_force=max_normal_force,
                                               **fields))

    def hand_analyze(self, body: dict) -> dict:
        """POST /v1/hand/analyze with the whole request body (fingers, contacts, ...)."""
        return self._post("/v1/hand/analyze", body)

    def plot(self, contacts: Sequence[ContactDict], *, width: int = 800, height: int = 400,
             **fields: Any) -> bytes:
        """The PNG of the grasp wrench space (POST /v1/grasps/plot)."""
        r = _check(self._http.post("/v1/grasps/plot", params={"width": width, "height": height},
                                   json=_grasp(contacts, **fields)))
        return r.content

    # grasps
    def synthesize(self, mesh_id: str, gripper: dict, **fields: Any) -> dict:
        return self._post("/v1/grasps/synthesize", {"mesh_id": mesh_id, "gripper": gripper, **fields})

    def rank(self, mesh_id: str, grasps: Sequence[dict], metric: str | None = None, **fields: Any) -> dict:
        """POST /v1/grasps/rank: contact sets or jaw poses, sorted by ``metric`` (default:
        the server's); ``metrics``, ``robust``, ``gripper``, ... as keywords."""
        return self._post("/v1/grasps/rank", _rank(mesh_id, grasps, metric, **fields))

    def simulate(self, mesh_id: str, grasps: Sequence[dict], *, mass: float | None = None,
                 density: float | None = None, **fields: Any) -> dict:
        """POST /v1/grasps/simulate: jaw poses (as synthesize returns each grasp's ``pose``),
        exactly one of ``mass`` (kg) or ``density`` (kg/m^3); ``friction``, ``gripper``,
        ``protocol``, ``decomposition`` as keywords. One result per grasp, in order."""
        return self._post("/v1/grasps/simulate", _simulation(mesh_id, grasps, mass, density, **fields))

    def rank_stream(self, mesh_id: str, grasps: Sequence[dict], metric: str | None = None,
                    **fields: Any) -> Iterator[dict]:
        body = _rank(mesh_id, grasps, metric, **fields)
        with self._http.stream("POST", "/v1/grasps/rank", json=body,
                               headers={"accept": "application/x-ndjson"}) as r:
            if r.status_code >= 400:
                r.read()
                _check(r)
            for line in r.iter_lines():
                if line:
                    yield json.loads(line)


class AsyncGraspQClient:
    """Asynchronous client with the same methods as :class:`GraspQClient` (awaitable)."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", timeout: float = 60.0,
                 client: httpx.AsyncClient | None = None):
        self._http = client or httpx.AsyncClient(base_url=base_url, timeout=timeout)

    async def __aenter__(self) -> "AsyncGraspQClient":
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    async def _post(self, path: str, body: dict) -> dict:
        return _check(await self._http.post(path, json=body)).json()

    async def health(self) -> dict:
        return _check(await self._http.get("/healthz")).json()

    async def ready(self) -> dict:
        return _check(await self._http.get("/readyz")).json()

    async def upload_mesh(self, source: str | PathLike | bytes, *, format: str | None = None,
                          units: str = "m", scale: float = 1.0) -> dict:
        params, data = _mesh_request(source, format, units, scale)
        return _check(await self._http.post("/v1/meshes", params=params, content=data,
                                            headers={"content-type": "application/octet-stream"})).json()

    async def list_meshes(self, offset: int = 0, limit: int = 50) -> dict:
        return _check(await self._http.get("/v1/meshes", params={"offset": offset, "limit": limit})).json()

    async def get_mesh(self, mesh_id: str) -> dict:
        return _check(await self._http.get(f"/v1/meshes/{mesh_id}")).json()

    async def delete_mesh(self, mesh_id: str) -> None:
        _check(await self._http.delete(f"/v1/meshes/{mesh_id}"))

    async def mesh_geometry(self, mesh_id: str) -> dict:
        """GET /v1/meshes/{mesh_id}/geometry (see :meth:`GraspQClient.mesh_geometry`)."""
        return _check(await self._http.get(f"/v1/meshes/{mesh_id}/geometry")).json()

    async def gripper_boxes(self, opening: float, gripper: dict | None = None) -> dict:
        """POST /v1/grippers/parallel-jaw/boxes (see :meth:`GraspQClient.gripper_boxes`)."""
        return await self._post("/v1/grippers/parallel-jaw/boxes", _boxes(gripper, opening))

    async def grasp_map(self, contacts: Sequence[ContactDict], **fields: Any) -> dict:
        return await self._post("/v1/grasp-map", _grasp(contacts, **fields))

    async def quality(self, contacts: Sequence[ContactDict], *, metrics: Sequence[str] | None = None,
                      **fields: Any) -> dict:
        return await self._post("/v1/quality", _grasp(contacts, metrics=metrics, **fields))

    async def forces(self, contacts: Sequence[ContactDict], *, external_wrenches: Sequence[Vector] | None = None,
                     objective: str = "min_normal_sum", max_normal_force: float | None = None,
                     **fields: Any) -> dict:
        return await self._post("/v1/forces", _grasp(contacts, external_wrenches=_list(external_wrenches),
                                                     objective=objective,
                                                     max_normal_force=max_normal_force, **fields))

    async def hand_analyze(self, body: dict) -> dict:
        return await self._post("/v1/hand/analyze", body)

    async def plot(self, contacts: Sequence[ContactDict], *, width: int = 800, height: int = 400,
                   **fields: Any) -> bytes:
        r = _check(await self._http.post("/v1/grasps/plot", params={"width": width, "height": height},
                                         json=_grasp(contacts, **fields)))
        return r.content

    async def synthesize(self, mesh_id: str, gripper: dict, **fields: Any) -> dict:
        return await self._post("/v1/grasps/synthesize", {"mesh_id": mesh_id, "gripper": gripper, **fields})

    async def rank(self, mesh_id: str, grasps: Sequence[dict], metric: str | None = None,
                   **fields: Any) -> dict:
        return await self._post("/v1/grasps/rank", _rank(mesh_id, grasps, metric, **fields))

    async def simulate(self, mesh_id: str, grasps: Sequence[dict], *, mass: float | None = None,
                       density: float | None = None, **fields: Any) -> dict:
        """POST /v1/grasps/simulate (see :meth:`GraspQClient.simulate`)."""
        return await self._post("/v1/grasps/simulate", _simulation(mesh_id, grasps, mass, density, **fields))
