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
    forces = report["forces"]["results"][0]  # what POST /v1/forces answers
    assert forces["status"] == "optimal"
    # two side contacts carry the 9.81 N weight by friction (mu = 0.5): 2 x 9.81 N normal
    assert forces["objective_value"] == pytest.approx(2 * 9.81, rel=1e-6)
    assert sum(f["object_frame"][2] for f in forces["forces"]) == pytest.approx(9.81, rel=1e-6)


# the command line validates with the HTTP schemas: the same field and message as a problem document
@pytest.mark.parametrize("body,message", [
    ("{not json", "not valid JSON"),
    ('{"contacts": []}', "invalid grasp: contacts: List should have at least 1 item"),
    ('{"contacts": [{"position": [0, 0, 1]}]}', "invalid grasp: contacts[0].normal: Field required"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 0]}]}',
     "invalid grasp: contacts[0].normal: normal is the zero vector; it must be a unit vector"),
    ('{"contacts": [{"position": [0, 0, "x"], "normal": [0, 0, 1]}]}', "invalid grasp: contacts[0].position[2]: "),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1], "model": "glue"}]}',
     "invalid grasp: contacts[0].model: Input should be 'frictionless', 'hard' or 'soft'"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1]}], "friction": -1}',
     "invalid grasp: friction: Input should be greater than or equal to 0"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1]}], "cone_edges": 1}', "invalid grasp: cone_edges: "),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1]}, {"position": [0, 0, 1], "normal": [0, 0, -1]}]}',
     "invalid grasp: contacts[1]: coincides with contacts[0]"),
    ('{"contacts": [{"position": [0, 0, 1], "normal": [0, 0, 1]}], "external_wrenches": [[0, 0, 1]]}',
     "invalid grasp: external_wrenches[0]: must have 6 numbers"),
])
def test_analyze_refuses_bad_input_with_the_field(tmp_path, capsys, body, message):
    path = tmp_path / "grasp.json"
    path.write_text(body)
    assert main(["analyze", str(path)]) == 2
    assert message in capsys.readouterr().err
