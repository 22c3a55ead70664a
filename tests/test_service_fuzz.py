"""Schemathesis against /openapi.json: every operation of a real server, with a bounded
budget (at least 1,000 generated requests in all, valid and invalid ones). No answer may
be a 5xx, and every answer must conform to the document: a documented status, the
documented content type, and a body that validates against the documented schema.

The server runs with small limits (a few contacts, small synthesis, ranking and
simulation budgets) so that valid requests stay cheap: the budget goes to the shape of
requests, not to expensive computations. A real mesh is uploaded first, and half of the
generated bodies that carry a ``mesh_id`` get its id, so the mesh endpoints are fuzzed
past "unknown mesh".
"""

from __future__ import annotations

import hashlib
import json
import math

import pytest
import schemathesis
from schemathesis import GenerationMode
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable

from _service_server import MESHES, Server
from graspq.service.app import create_app
from graspq.service.settings import Settings

POSITIVE_PER_OPERATION = 60  # requests that match the schema
NEGATIVE_PER_OPERATION = 30  # requests that break it (each must be a 4xx)
MIN_REQUESTS = 1000
FUZZ_LIMITS = {"GRASPQ_MAX_CONTACTS": "4", "GRASPQ_MAX_WRENCHES": "8", "GRASPQ_MAX_BATCH": "8",
               "GRASPQ_MAX_SYNTHESIS": "3", "GRASPQ_MAX_ROBUST_SAMPLES": "3", "GRASPQ_TIME_LIMIT_S": "60",
               "GRASPQ_MAX_FACES": "20000", "GRASPQ_MAX_INFLIGHT": "64", "GRASPQ_MAX_SIMULATE": "2"}
CHECKS = ("not_a_server_error", "status_code_conformance", "content_type_conformance",
          "response_schema_conformance", "negative_data_rejection")


def _schema(tmp_path) -> schemathesis.BaseSchema:
    spec = create_app(Settings(data_dir=tmp_path / "unused")).openapi()
    return schemathesis.openapi.from_dict(json.loads(json.dumps(spec)))


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("fuzz") / "data", FUZZ_LIMITS)
    data = (MESHES / "trimesh_unit_cube.STL").read_bytes()
    r = s.client.post("/v1/meshes", params={"format": "stl", "units": "cm"}, content=data)
    assert r.status_code == 201, r.text
    s.mesh_id = r.json()["mesh_id"]
    yield s
    s.stop()


def _unit_normals(obj) -> None:
    """Scale every non-zero numeric ``normal`` to unit length (in place)."""
    if isinstance(obj, dict):
        n = obj.get("normal")
        if (isinstance(n, list) and 2 <= len(n) <= 3 and all(isinstance(x, (int, float))
                                                          and not isinstance(x, bool) for x in n)):
            norm = math.hypot(*(float(x) for x in n))
            if 0 < norm < math.inf:
                obj["normal"] = [float(x) / norm for x in n]
        for v in obj.values():
            _unit_normals(v)
    elif isinstance(obj, list):
        for v in obj:
            _unit_normals(v)


def _steer(case, mesh_id: str) -> None:
    """Half of the valid bodies (chosen by a hash, so runs repeat) get unit normals and the
    real mesh id, so that the fuzzing reaches the math behind the schema's checks."""
    body = case.body
    if isinstance(body, (dict, list)) and hashlib.sha256(repr(body).encode()).digest()[0] % 2 == 0:
        _unit_normals(body)
        if isinstance(body, dict) and "mesh_id" in body:
            body["mesh_id"] = mesh_id


def test_fuzz_every_operation(fuzz_server, tmp_path):
    from schemathesis import checks as C

    checks = [getattr(C, name) for name in CHECKS]
    schema = _schema(tmp_path)
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 12
    counts: dict[str, int] = {}
    statuses: dict[int, int] = {}
    for op in operations:
        for mode, n in ((GenerationMode.POSITIVE, POSITIVE_PER_OPERATION),
                        (GenerationMode.NEGATIVE, NEGATIVE_PER_OPERATION)):
            label = f"{op.method.upper()} {op.path} ({mode.value})"
            counts[label] = 0

            @settings(max_examples=n, deadline=None, derandomize=True, database=None,
                      phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck))
            @given(case=op.as_strategy(generation_mode=mode))
            def run(case):
                if mode is GenerationMode.POSITIVE:
                    _steer(case, fuzz_server.mesh_id)
                response = case.call_and_validate(base_url=fuzz_server.url, checks=checks, timeout=60)
                counts[label] += 1
                statuses[response.status_code] = statuses.get(response.status_code, 0) + 1

            try:
                run()
            except Unsatisfiable:  # no way to break an operation without inputs (GET /healthz)
                assert mode is GenerationMode.NEGATIVE and not op.definition.raw.get("parameters") \
                    and "requestBody" not in op.definition.raw, label
    total = sum(counts.values())
    print(json.dumps({"requests": total, "per_operation": counts, "statuses": statuses}, indent=1))
    assert total >= MIN_REQUESTS, counts
    assert not [s for s in statuses if s >= 500], statuses
    assert fuzz_server.unhandled() == 0
    assert fuzz_server.client.get("/healthz").status_code == 200
