"""/v1/meshes: upload, list, get, delete."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Path, Query, Request, Response
from pydantic import WithJsonSchema

from graspq.api import domain_viewer
from ..errors import ProblemError, StrictJSONRoute, field_error
from ..runtime import Runtime, runtime
from graspq.api.schemas import MeshPage, MeshSummary
from graspq.api.schemas_viewer import MeshGeometry
from graspq.meshes.identity import MESH_ID_PATTERN, mesh_id_for
from graspq.limits import MESH_LIMITS
from graspq.meshes.loading import UNITS, check_budget

router = APIRouter(prefix="/v1/meshes", tags=["meshes"], route_class=StrictJSONRoute)

_FORMATS = ("stl", "obj", "ply", "off", "glb")
# read as text and checked in the route, case-insensitively: an unsupported format is a
# 415 (not a 422), as for a file name's extension; the document still lists the values
Format = Annotated[str, WithJsonSchema({"enum": list(_FORMATS), "type": "string"})]
MeshIdPath = Path(pattern=MESH_ID_PATTERN, description="64 lowercase hex digits.")

_UPLOAD_DOC = {
    "requestBody": {
        "description": "The mesh file: the raw bytes (any content type but multipart, with `format`), "
                       "or multipart/form-data with a `file` part (format from `format` or the file name).",
        "content": {
            "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
            "multipart/form-data": {"schema": {"type": "object", "properties": {
                "file": {"type": "string", "format": "binary", "description": "The mesh file."}},
                "required": ["file"]}},
        },
    },
    "responses": {"200": {"description": "Already stored: the same id.",
                          "content": {"application/json": {"schema": {"$ref": "#/components/schemas/MeshSummary"}}}}},
}


def _summary(rec: dict) -> dict:
    keys = MeshSummary.model_fields
    return {k: v for k, v in rec.items() if k in keys}


def _unsupported(what: str) -> ProblemError:
    return ProblemError(415, "unsupported-format", f"unsupported {what}",
                        [field_error("format", "unsupported_format", "one of " + ", ".join(_FORMATS), "query")])


def _format(value: str) -> str:
    fmt = value.strip().lower().lstrip(".")
    if fmt not in _FORMATS:
        raise _unsupported(f"mesh format {value[:40]!r}")
    return fmt


def _units(value: str) -> str:
    units = value.strip().lower()
    if units not in UNITS:
        raise ProblemError(422, "validation-error", f"units: {value[:40]!r} is not a unit",
                           [field_error("units", "literal_error", "one of " + ", ".join(UNITS), "query")])
    return units


def _identify(rt: Runtime, data: bytes, fmt: str, units: str, scale: float) -> tuple[str, dict | None]:
    """The upload's id and its record when stored; a new upload is checked against the
    budget first (a byte scan, no parsing: refusals come at once)."""
    mesh_id = mesh_id_for(data, fmt, units, scale)
    existing = rt.store.record(mesh_id)
    if existing is None:
        check_budget(data, fmt, **rt.store.budget())
    return mesh_id, existing


@router.post("", status_code=201, response_model=MeshSummary, openapi_extra=_UPLOAD_DOC,
             summary="Upload a mesh (201 new, 200 already stored)",
             description=f"""The mesh's id is the SHA-256 of its bytes and load options: the first upload of a
content gets 201, every later one (also a concurrent one) 200 and the same id. `format` and `units`
are case-insensitive; a format other than {', '.join(_FORMATS)} is 415 `unsupported-format`.

**Budget**, checked before parsing from what the file declares (headers, facets, `v`/`f` lines) and
again after it: at most `GRASPQ_MAX_FACES` triangles (default {MESH_LIMITS.faces:,}), `GRASPQ_MAX_VERTICES`
vertices ({MESH_LIMITS.vertices:,}) and `GRASPQ_MAX_MESH_BYTES` bytes ({MESH_LIMITS.bytes // 2**20} MiB), else
413 `mesh-too-many-faces`, `mesh-too-many-vertices` or `mesh-too-large`; a file that declares no face is
422 `mesh-empty` at once. Meshes are parsed in separate processes (`GRASPQ_PARSE_WORKERS`), so uploads
never hold up analysis requests.""")
async def upload(request: Request, response: Response,
                 format: Format | None = Query(None, description="stl, obj, ply, off or glb; required for a raw body."),
                 units: str = Query("m", description="Unit of the file's coordinates.",
                                    json_schema_extra={"enum": list(UNITS)}),
                 scale: float = Query(1.0, gt=0, le=1e6, allow_inf_nan=False,
                                      description="Further factor: metres = file * units * scale."),
                 rt: Runtime = Depends(runtime)):
    ctype = request.headers.get("content-type", "")
    filename = None
    if ctype.startswith("multipart/form-data"):
        form = await request.form(max_files=1, max_fields=4)
        part = form.get("file")
        if part is None or isinstance(part, str):
            raise ProblemError(422, "validation-error", "multipart upload needs a `file` part",
                               [field_error("file", "missing", "a multipart file part named `file` is required")])
        data = await part.read()
        filename = part.filename
        if format is None and filename and "." in filename:
            ext = filename.rsplit(".", 1)[1].lower()
            if ext not in _FORMATS:
                raise _unsupported(f"file extension .{ext[:40]}")
            format = ext
    else:
        data = await request.body()
    if format is None:
        raise ProblemError(422, "validation-error", "format: required",
                           [field_error("format", "missing", "give format=stl|obj|ply|off|glb", "query")])
    format, units = _format(format), _units(units)
    if not data:
        raise ProblemError(422, "mesh-empty", "the body is empty",
                           [field_error("data", "empty", "the mesh data is empty")])
    mesh_id, rec = await rt.run(_identify, rt, data, format, units, scale)
    created = False
    if rec is None:
        lm = await rt.parse(mesh_id, data, format, units, scale)
        rec, created = await rt.run(rt.store.insert, mesh_id, data, lm, filename)
    if not created:
        response.status_code = 200
    response.headers["Location"] = f"/v1/meshes/{rec['mesh_id']}"
    return _summary(rec)


@router.get("", response_model=MeshPage, summary="List stored meshes (paged)")
async def list_meshes(offset: int = Query(0, ge=0), limit: int = Query(50, ge=1, le=500),
                      rt: Runtime = Depends(runtime)):
    items, total = rt.store.list(offset, limit)
    return {"items": [_summary(r) for r in items], "total": total, "offset": offset, "limit": limit}


def _unknown(mesh_id: str) -> ProblemError:
    return ProblemError(404, "unknown-mesh", f"no mesh with id {mesh_id}",
                        [field_error("mesh_id", "not_found", "no such mesh", "path")])


@router.get("/{mesh_id}", response_model=MeshSummary, summary="One mesh's summary")
async def get_mesh(mesh_id: str = MeshIdPath, rt: Runtime = Depends(runtime)):
    rec = rt.store.record(mesh_id)
    if rec is None:
        raise _unknown(mesh_id)
    return _summary(rec)


@router.get("/{mesh_id}/geometry", response_model=MeshGeometry,
            summary="A stored mesh's `vertices` (metres) and `faces` (triangles as vertex indices), as loaded and repaired")
async def get_geometry(mesh_id: str = MeshIdPath, rt: Runtime = Depends(runtime)):
    if rt.store.record(mesh_id) is None:
        raise _unknown(mesh_id)
    return await rt.run(domain_viewer.mesh_geometry, rt.store, mesh_id)


@router.delete("/{mesh_id}", status_code=204, summary="Delete a mesh")
async def delete_mesh(mesh_id: str = MeshIdPath, rt: Runtime = Depends(runtime)):
    if not await rt.run(rt.store.delete, mesh_id):
        raise _unknown(mesh_id)
    return Response(status_code=204)
