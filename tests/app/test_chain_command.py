"""`qlap chain`: the ceiling reliability of each DBN on the way to bang, measured in the world."""

import json

import numpy as np

from app.cli import main
from app.commands.chain import chain_links, directions, followed, onsets


def test_followed_counts_while_the_cause_persists_then_soon():
    holds = np.array([0, 1, 1, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0], dtype=bool)
    consequent = np.zeros(14, dtype=bool)
    consequent[5] = True  # 2 rows after the first run ends: inside soon = 2
    starts = onsets(holds)
    assert starts.tolist() == [1, 7]
    assert followed(starts, holds, consequent, soon=2, max_wait=150).tolist() == [True, False]
    assert followed(starts, holds, consequent, soon=1, max_wait=150).tolist() == [False, False]
    assert followed(starts, holds, consequent, soon=2, max_wait=0).tolist() == [False, False]


def test_directions_use_the_deadband():
    assert directions(np.array([0.0, 0.5, 0.505, 0.2]), 0.01).tolist() == [0, 1, 0, -1]


def test_a_synthetic_push_over_the_edge_is_one_reliable_chain():
    n = 12
    readings = {
        "u_y": np.array([0, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0], dtype=float),
        "h_y": np.array([0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.4, 1.4, 1.4, 1.4]),
        "y_tb": np.array([-0.9, -0.7, -0.5, -0.3, -0.1, 0, 0, 0, 0, 0, 0, 0]),
        "x_rl": np.full(n, 1.0),
        "x_lr": np.full(n, -1.0),
        "e_t": np.array([0.9, 0.9, 0.9, 0.9, 0.9, 0.7, 0.5, 0.3, 0.3, 0.3, 0.3, 0.3]),
        "e_l": np.full(n, 4.0),
        "e_r": np.full(n, 4.0),
        "z_f": np.array([7, 7, 7, 7, 7, 7, 7, 7, 6, 4, 1, 0.0], dtype=float),
        "bang": np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1.0]),
    }
    links = chain_links(readings, lambda name: 0.01, soon=10, max_wait=150)
    assert [(x.name, x.n, x.successes) for x in links] == [
        ("hand moves", 1, 1),
        ("hand reaches block", 1, 1),
        ("hand pushes block", 1, 1),
        ("block goes over the far edge", 1, 1),
        ("block goes over the left edge", 0, 0),
        ("block goes over the right edge", 0, 0),
        ("block pushed past the far edge", 0, 0),
        ("block past the far edge falls", 0, 0),
        ("block hits the floor", 1, 1),
    ]
    assert links[0].reliability == 2 / 3


def test_chain_json_on_the_world(capsys):
    assert main(["chain", "--steps", "3000", "--seeds", "0", "--json"]) == 0
    [result] = json.loads(capsys.readouterr().out)
    assert (result["seed"], result["steps"], result["falls"]) == (0, 3000, 1)
    assert [(x["name"], x["n"], x["successes"]) for x in result["links"]] == [
        ("hand moves", 55, 55),
        ("hand reaches block", 0, 0),
        ("hand pushes block", 0, 0),
        ("block goes over the far edge", 0, 0),
        ("block goes over the left edge", 0, 0),
        ("block goes over the right edge", 0, 0),
        ("block pushed past the far edge", 0, 0),
        ("block past the far edge falls", 0, 0),
        ("block hits the floor", 1, 1),
    ]


def test_chain_bad_arguments_are_named_errors(capsys):
    assert main(["chain", "--steps", "10"]) == 2
    assert "--steps must be at least 100" in capsys.readouterr().err
    assert main(["chain", "--seeds", "a,b"]) == 2
    assert "--seeds must be integers" in capsys.readouterr().err
