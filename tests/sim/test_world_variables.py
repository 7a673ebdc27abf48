"""The world's variables are the paper's, and ``hidden`` removes exactly what it names (Fig. 2)."""

from __future__ import annotations

import pytest

from sim import VARIABLE_NAMES, UnknownVariableError, World

ALL = ("u_x", "u_y", "h_x", "h_y", "x_rl", "x_lr", "y_tb", "z_f", "bang", "e_l", "e_r", "e_t")


def test_variables_are_named_exactly_as_in_the_paper() -> None:
    with World(seed=0) as world:
        assert world.variable_names == ALL == VARIABLE_NAMES
        assert world.motor_names == ("u_x", "u_y")
        kinds = {v.name: v.kind for v in world.variables}
        assert [n for n in ALL if kinds[n] == "motor"] == ["u_x", "u_y"]
        assert [n for n in ALL if kinds[n] == "nominal"] == ["bang"]
        assert sum(kind == "continuous" for kind in kinds.values()) == 9
        bang = world.variables[ALL.index("bang")]
        assert (bang.low, bang.high, bang.values) == (0.0, 1.0, (0.0, 1.0))
        # the first reading is a new block's: it carries the flag (sim.variables.REPLACED)
        assert tuple(world.reset()) == (*ALL, "replaced")
        assert "replaced" not in world.step((0.0, 0.0))


def test_the_block_s_readings_are_replaceable_and_flagged_when_a_new_block_comes() -> None:
    with World(seed=0) as world:
        replaceable = [v.name for v in world.variables if v.replaceable]
        assert replaceable == ["x_rl", "x_lr", "y_tb", "z_f", "bang", "e_l", "e_r", "e_t"]
        world.reset()
        flagged = []
        for step in range(4000):
            motors = (1.0 if (step // 60) % 2 else -1.0, 1.0 if step % 200 < 100 else -1.0)
            reading = world.step(motors)
            if "replaced" in reading:
                assert reading["replaced"] == 1.0
                flagged.append(world.blocks_replaced)
        assert world.blocks_replaced >= 1
        assert flagged == list(range(1, world.blocks_replaced + 1))


def test_variables_have_the_fields_of_qlaps_variable_spec() -> None:
    from qlap.protocol import VariableSpec

    with World(seed=0) as world:
        specs = [VariableSpec(v.name, v.kind, v.low, v.high, v.values) for v in world.variables]
        assert [s.name for s in specs] == list(ALL)
        ranges = {v.name: (v.low, v.high) for v in world.variables}
        assert ranges["u_x"] == (-1.0, 1.0) and ranges["h_x"] == (-6.0, 6.0)
        assert ranges["h_y"] == (-1.5, 5.5)


def test_hiding_bang_and_z_f_removes_exactly_those_two() -> None:
    with World(seed=0, hidden=("bang", "z_f")) as world:
        expected = tuple(n for n in ALL if n not in ("bang", "z_f"))
        assert world.variable_names == expected
        assert tuple(world.reset()) == (*expected, "replaced")
        assert tuple(world.step((0.3, 0.1))) == expected
        assert world.hidden == ("z_f", "bang")


def test_reveal_brings_the_hidden_variables_back_from_the_next_reading() -> None:
    with World(seed=0, hidden=("bang", "z_f")) as world:
        world.reset()
        world.reveal(["bang", "z_f"])
        assert world.variable_names == ALL
        reading = world.step((0.0, 0.0))
        assert tuple(reading) == ALL and reading["bang"] == 0.0
        world.reveal(["bang"])  # revealing a visible variable changes nothing
        assert world.hidden == ()


@pytest.mark.parametrize("name", ["bong", "u_x", "Z_F"])
def test_hiding_an_unknown_or_motor_name_is_a_clear_error(name: str) -> None:
    with pytest.raises(UnknownVariableError, match=f"unknown variable '{name}'.*h_x, h_y"):
        World(hidden=(name,))


def test_a_reading_matches_the_variable_ranges_while_babbling() -> None:
    import numpy as np

    rng = np.random.default_rng(0)
    with World(seed=0) as world:
        world.reset()
        bounds = {v.name: (v.low, v.high) for v in world.variables}
        for step in range(2000):
            if step % 12 == 0:
                motors = rng.uniform(-1.0, 1.0, 2)
            reading = world.step(motors)
            for name in world.variable_names:
                value = reading[name]
                assert bounds[name][0] <= value <= bounds[name][1], (name, value)
