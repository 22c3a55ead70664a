"""The graspq command line: a real grasp file in, a JSON report out; bad input refused."""

import json
from pathlib import Path

import pytest

from graspq.cli import main

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "cube_grasp.json"


def test_analyze_example(capsys):
    assert main(["analyze", str(EXAMPLE)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["force_closure"]["closed"] is True
    assert report["form_closure"]["closed"] is False
    assert 0 < report["epsilon_l1"] <= report["exact_cone_epsilon"]["upper"]
    assert report["torque_scale"] == pytest.approx(0.0866)
    forces = report["forces"][0]
    assert forces["status"] == "optimal"
    # two side contacts carry the 9.81 N weight by friction (mu = 0.5): 2 x 9.81 N normal
    assert forces["objective_value"] == pytest.approx(2 * 9.81, rel=1e-6)
    assert sum(f[2] for f in forces["object_frame"]) == pytest.approx(9.81, rel=1e-6)


@pytest.mark.parametrize("body,message", [
    ("{not json", "not valid JSON"),
    ('{"contacts": []}', "contacts: must be a non-empty list"),
    ('{"contacts": [{"position": [0, 0, 1]}]}', "contacts[0].normal: required"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 0]}]}', "not a unit vector"),
    ('{"contacts": [{"position": [0, 0, "x"], "normal": [0, 0, 1]}]}', "contacts[0].position"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1], "model": "glue"}]}', "unknown contact model"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1]}], "friction": -1}', "non-negative"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1]}], "cone_edges": 1}', "cone_edges"),
])
def test_analyze_refuses_bad_input_with_the_field(tmp_path, capsys, body, message):
    path = tmp_path / "grasp.json"
    path.write_text(body)
    assert main(["analyze", str(path)]) == 2
    assert message in capsys.readouterr().err
