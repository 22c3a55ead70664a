"""Strict input: JSON's types for numbers and booleans in every request schema, JSON
bodies only (415 otherwise), too-large integers named, unknown query parameters refused
and query enumerations case-insensitive. Every refusal is problem+json naming the field."""

from __future__ import annotations

import json
import typing

import pytest
from hypothesis import given, settings, strategies as st
from fastapi.testclient import TestClient
from pydantic import BaseModel, ValidationError

from graspq.api import schemas, schemas_hand, schemas_report, schemas_simulate, schemas_viewer
from graspq.api.fields import schema_errors
from graspq.api.schemas_grasp import Strict
from graspq.service.app import create_app
from graspq.service.settings import Settings

from _service_server import CUBE, MESHES, assert_problem

JSON = {"content-type": "application/json"}
SCHEMA_MODULES = (schemas, schemas_hand, schemas_report, schemas_simulate, schemas_viewer)


@pytest.fixture(scope="module")
def http(tmp_path_factory):
    app = create_app(Settings(data_dir=str(tmp_path_factory.mktemp("strict") / "data")))
    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="module")
def mesh_id(http):
    data = (MESHES / "ycb_mustard_bottle.obj").read_bytes()
    r = http.post("/v1/meshes", params={"format": "obj"}, content=data,
                  headers={"content-type": "application/octet-stream"})
    assert r.status_code in (200, 201), r.text
    return r.json()["mesh_id"]


def quality(**fields) -> dict:
    return {"contacts": CUBE, "metrics": ["force_closure"], **fields}


# ------------------------------------------------------------ numbers and booleans

@pytest.mark.parametrize("fields,field", [
    ({"friction": True}, "friction"),
    ({"friction": "0.5"}, "friction"),
    ({"torque_scale": False}, "torque_scale"),
    ({"cone_edges": True}, "cone_edges"),
    ({"cone_edges": "8"}, "cone_edges"),
    ({"cone_edges": 8.5}, "cone_edges"),
    ({"snap": 1}, "snap"),
    ({"snap": "true"}, "snap"),
    ({"contacts": [dict(CUBE[0], friction=True), *CUBE[1:]]}, "contacts[0].friction"),
    ({"contacts": [dict(CUBE[0], position=[0.05, "0", 0]), *CUBE[1:]]}, "contacts[0].position[1]"),
    ({"contacts": [dict(CUBE[0], normal=[True, 0, 0]), *CUBE[1:]]}, "contacts[0].normal[0]"),
    ({"center": [0, 0, True]}, "center[2]"),
])
def test_numbers_and_booleans_take_json_types_only(http, fields, field):
    body = assert_problem(http.post("/v1/quality", json=quality(**fields)), 422, field)
    entry = next(e for e in body["errors"] if e["field"] == field)
    assert entry["in"] == "body" and entry["message"].startswith("must be ")


def test_a_number_may_be_an_integer_and_an_integer_an_integral_number(http):
    r = http.post("/v1/quality", json=quality(friction=1, cone_edges=8.0))
    assert r.status_code == 200, r.text
    assert r.json()["cone_edges"] == 8


@pytest.mark.parametrize("path,body,field", [
    ("/v1/forces", {"contacts": CUBE, "external_wrenches": [[0, 0, True, 0, 0, 0]]}, "external_wrenches[0][2]"),
    ("/v1/forces", {"contacts": CUBE, "external_wrenches": [[0, 0, -9.81, 0, 0, 0]], "max_normal_force": "50"},
     "max_normal_force"),
    ("/v1/grasp-map", {"contacts": CUBE, "primitive_wrenches": 1}, "primitive_wrenches"),
    ("/v1/grippers/parallel-jaw/boxes", {"gripper": {"type": "parallel_jaw"}, "opening": True}, "opening"),
])
def test_every_endpoint_refuses_loose_types(http, path, body, field):
    assert_problem(http.post(path, json=body), 422, field)


def test_synthesis_and_rank_refuse_loose_types(http, mesh_id):
    synth = {"mesh_id": mesh_id, "gripper": {"type": "point_contacts", "count": True}}
    assert_problem(http.post("/v1/grasps/synthesize", json=synth), 422)
    assert_problem(http.post("/v1/grasps/synthesize", json={"mesh_id": mesh_id, "gripper": {"type": "parallel_jaw"},
                                                            "count": True}), 422, "count")
    assert_problem(http.post("/v1/grasps/synthesize", json={"mesh_id": mesh_id, "gripper": {"type": "parallel_jaw"},
                                                            "friction": "0.5"}), 422, "friction")
    rank = {"mesh_id": mesh_id, "grasps": [{"contacts": CUBE}], "metric": "epsilon_l1", "seed": "3"}
    assert_problem(http.post("/v1/grasps/rank", json=rank), 422, "seed")


def _request_models() -> list[type[BaseModel]]:
    found = {m for mod in SCHEMA_MODULES for m in vars(mod).values()
             if isinstance(m, type) and issubclass(m, Strict) and m is not Strict}
    return sorted(found, key=lambda m: m.__name__)


def _scalar(annotation) -> type | None:
    """float, int or bool when the annotation is one of them (maybe optional), else None."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is typing.Union and len(args) == 1:
        annotation = args[0]
    if typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation if annotation in (float, int, bool) else None


WRONG = {float: [True, "0.5"], int: [True, "3", 2.5], bool: [1, "true"]}
WANTED = {float: "float_type", int: "int_type", bool: "bool_type"}


def test_every_number_and_boolean_of_every_request_schema_is_strict():
    """For every field of every request model that is a number, an integer or a boolean:
    a boolean, a string (or a fraction for an integer) is a type error at that field."""
    checked = 0
    for model in _request_models():
        for name, info in model.model_fields.items():
            kind = _scalar(info.annotation)
            if kind is None:
                continue
            for value in WRONG[kind]:
                with pytest.raises(ValidationError) as exc:
                    model.model_validate({name: value})
                mine = [e for e in exc.value.errors() if e["loc"] == (name,)]
                assert mine and mine[0]["type"] == WANTED[kind], (model.__name__, name, value, mine)
                assert schema_errors(mine)[0].field == name
                checked += 1
    assert checked > 100  # friction, cone_edges, snap, seed, count, mass, every protocol number, ...


# ------------------------------------------------------------------ media type

@pytest.mark.parametrize("content_type", ["text/plain", "application/xml", "application/x-www-form-urlencoded",
                                          "text/json", None])
def test_a_body_that_is_not_json_is_415(http, content_type):
    headers = {} if content_type is None else {"content-type": content_type}
    r = http.post("/v1/quality", content=json.dumps(quality()).encode(), headers=headers)
    body = assert_problem(r, 415, "content-type")
    assert body["type"].endswith("/unsupported-media-type")
    assert body["errors"][0]["in"] == "header"


def test_every_json_operation_answers_415_for_other_media(http):
    ops = [(path, m) for path, item in http.app.openapi()["paths"].items() for m, op in item.items()
           if "application/json" in (op.get("requestBody") or {}).get("content", {})]
    assert len(ops) >= 9
    for path, method in ops:
        r = http.request(method.upper(), path, content=b"<grasp/>", headers={"content-type": "application/xml"})
        assert_problem(r, 415, "content-type")


def test_json_media_types_are_accepted(http):
    for ctype in ("application/json", "application/json; charset=utf-8", "application/vnd.graspq+json"):
        r = http.post("/v1/quality", content=json.dumps(quality()).encode(), headers={"content-type": ctype})
        assert r.status_code == 200, (ctype, r.text)


# -------------------------------------------------------------- huge integers

@pytest.mark.parametrize("field,text", [
    ("cone_edges", '"cone_edges": 1' + "0" * 5000),
    ("friction", '"friction": -' + "9" * 5000),
    ("torque_scale", '"torque_scale": 1' + "0" * 400),
])
def test_a_huge_integer_is_a_422_naming_its_field(http, field, text):
    raw = '{"contacts": %s, %s}' % (json.dumps(CUBE), text)
    body = assert_problem(http.post("/v1/quality", content=raw.encode(), headers=JSON), 422, field)
    assert body["errors"][0]["reason"] == "number_too_large"
    assert "too large" in body["detail"]


def test_a_huge_integer_inside_a_list_is_named_too(http):
    raw = '{"contacts": [{"position": [1%s, 0, 0], "normal": [-1, 0, 0]}]}' % ("0" * 5000)
    assert_problem(http.post("/v1/quality", content=raw.encode(), headers=JSON), 422, "contacts[0].position[0]")


def test_large_but_representable_integers_reach_the_schema(http):
    # 10**40 is a float: the schema's bound refuses it, by name
    assert_problem(http.post("/v1/quality", json=quality(cone_edges=10 ** 40)), 422, "cone_edges")


# -------------------------------------------------------------- query strings

def test_unknown_query_parameters_are_refused_by_name(http, mesh_id):
    body = assert_problem(http.post("/v1/quality?fricton=0.4", json=quality()), 422, "fricton")
    assert body["errors"][0]["in"] == "query" and body["errors"][0]["reason"] == "extra_forbidden"
    assert_problem(http.get("/v1/meshes", params={"offset": 0, "limt": 5}), 422, "limt")
    assert_problem(http.get(f"/v1/meshes/{mesh_id}", params={"verbose": 1}), 422, "verbose")
    assert_problem(http.get(f"/v1/meshes/{mesh_id}/geometry", params={"lod": 2}), 422, "lod")
    assert_problem(http.post("/v1/grasps/plot", params={"width": 400, "dpi": 72}, json={"contacts": CUBE}),
                   422, "dpi")
    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    assert_problem(http.post("/v1/meshes", params={"format": "stl", "unit": "mm"}, content=data,
                             headers={"content-type": "application/octet-stream"}), 422, "unit")
    # the parameters an operation takes still work
    assert http.get("/v1/meshes", params={"offset": 0, "limit": 5}).status_code == 200


def test_query_enumerations_are_case_insensitive(http):
    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    r = http.post("/v1/meshes", params={"format": "STL", "units": "MM"}, content=data,
                  headers={"content-type": "application/octet-stream"})
    assert r.status_code in (200, 201), r.text
    same = http.post("/v1/meshes", params={"format": "stl", "units": "mm"}, content=data,
                     headers={"content-type": "application/octet-stream"})
    assert same.status_code == 200 and same.json()["mesh_id"] == r.json()["mesh_id"]
    assert r.json()["format"] == "stl" and r.json()["units"] == "mm"
    obj = (MESHES / "ycb_banana.obj").read_bytes()
    r = http.post("/v1/meshes", params={"format": "OBJ", "units": "M"}, content=obj,
                  headers={"content-type": "application/octet-stream"})
    assert r.status_code in (200, 201), r.text
    assert r.json()["format"] == "obj" and r.json()["units"] == "m"
    # an unknown value is still refused, by name
    assert_problem(http.post("/v1/meshes", params={"format": "stl", "units": "Furlong"}, content=data,
                             headers={"content-type": "application/octet-stream"}), 422, "units")


# ------------------------------------------- strict_loads: the fast path and the checked parse

_NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers().map(str),
    st.builds(lambda m, e, sign, E: f"{m}{E}{sign}{e}", st.integers(-999, 999),
              st.integers(0, 1200), st.sampled_from(["", "+", "-"]), st.sampled_from(["e", "E"])),
    st.builds(lambda n, e: "1" + "0" * n + e, st.integers(0, 400), st.sampled_from(["", ".5", "e2", "e-2"])),
    st.sampled_from(["NaN", "Infinity", "-Infinity", "1e308", "1.7976931348623157e308", "2e308"]))


def _checked_only(body: bytes):
    """The parse strict_loads falls back to, run on every body: (value, None) or (None, kind)."""
    from graspq.service.errors import _NonFinite, _parse_float, _parse_int, _refused

    obj = json.loads(body, parse_constant=_NonFinite, parse_float=_parse_float, parse_int=_parse_int)
    bad = list(_refused(obj))
    return (None, True) if bad else (obj, None)


@settings(max_examples=300, deadline=None)
@given(st.lists(_NUMBER_TEXT, min_size=1, max_size=6), st.text(max_size=12))
def test_strict_loads_fast_path_answers_as_the_checked_parse(numbers, text):
    """Bodies that may hold a refusable number take the checked parse; the others the C
    parser alone. Either way the answer (value or 422) is the checked parse's."""
    from graspq.service.errors import ProblemError, strict_loads

    body = json.dumps({"s": text}).encode()[:-1] + b', "x": [' + ", ".join(numbers).encode() + b"]}"
    expected, refused = _checked_only(body)
    try:
        got = strict_loads(body)
    except ProblemError as e:
        assert refused, body
        assert e.status_code == 422
        return
    assert not refused, body
    assert got == expected


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-32"])
@pytest.mark.parametrize("text", ['{"friction": NaN}', '{"friction": 1e400}', '{"seed": 1' + "0" * 400 + "}"])
def test_strict_loads_checks_utf16_and_utf32_bodies_too(text, encoding):
    """JSON may come as UTF-16 or UTF-32 (json.loads detects it): those bodies take the
    checked parse, whose refusals the UTF-8 byte tests of the fast path cannot see."""
    from graspq.service.errors import ProblemError, strict_loads

    with pytest.raises(ProblemError) as e:
        strict_loads(text.encode(encoding))
    assert e.value.status_code == 422
