"""RunLoop: stepping, evaluations, checkpoints, resume, the transfer reveal (docs/design.md)."""

import json
from dataclasses import replace

import pytest

from app.runs.loop import RunConfig, RunConfigError, RunLoop
from qlap.params import Params
from qlap.protocol import VariableSpec

SPECS = (
    VariableSpec("u_x", "motor", -1.0, 1.0),
    VariableSpec("u_y", "motor", -1.0, 1.0),
    VariableSpec("h_x", "continuous", -6.5, 6.5),
    VariableSpec("z_f", "continuous", 0.0, 7.0),
    VariableSpec("bang", "nominal", 0.0, 1.0, (0.0, 1.0)),
)


class Toy:
    """A hand on a line; the block falls whenever the hand passes x = 3 going right."""

    made: list = []

    def __init__(self, seed=None, hidden=()):
        self.seed, self._hidden = seed, set(hidden)
        self.blocks_replaced, self.replacement_reasons = 0, {"fell": 0}
        self.closed = 0
        self.x = 0.0
        Toy.made.append(self)

    @property
    def variables(self):
        return tuple(v for v in SPECS if v.name not in self._hidden)

    @property
    def hidden(self):
        return tuple(v.name for v in SPECS if v.name in self._hidden)

    def reveal(self, names):
        self._hidden -= set(names)

    def reset(self, seed=None):
        self.x = 0.0
        return self._read(0.0, 0.0, False)

    def step(self, motors):
        before = self.x
        self.x = max(-6.5, min(6.5, self.x + 0.25 * motors["u_x"]))
        fell = before < 3.0 <= self.x
        self.blocks_replaced += fell
        self.replacement_reasons["fell"] += fell
        return self._read(motors["u_x"], motors["u_y"], fell)

    def _read(self, ux, uy, fell):
        reading = {
            "u_x": ux,
            "u_y": uy,
            "h_x": self.x,
            "z_f": 0.0 if fell else 7.0,
            "bang": float(fell),
        }
        return {k: v for k, v in reading.items() if k not in self._hidden}

    def close(self):
        self.closed += 1


SMALL = replace(Params(), learning_period=200, babble_only_steps=400)


def config(**changes):
    base = RunConfig(
        seed=3,
        steps=1000,
        evaluate_every=500,
        evaluation_episodes=3,
        checkpoint_every=400,
        params=SMALL,
        episode_steps=20,
    )
    return replace(base, **changes)


def test_runs_evaluates_checkpoints_and_reports(tmp_path):
    evaluations, checkpoints, progress = [], [], []
    with RunLoop(config(), checkpoint_dir=tmp_path, world_factory=Toy) as loop:
        loop.run(
            on_progress=progress.append,
            progress_every=250,
            on_evaluation=lambda step, result: evaluations.append((step, result)),
            on_checkpoint=checkpoints.append,
        )
        assert loop.t == 1000
        assert loop.evaluation_world.seed == config().evaluation_seed != 3
        assert loop.evaluation_world.hidden == ()
    assert [s["step"] for s in progress] == [250, 500, 750, 1000]
    assert [step for step, _ in evaluations] == [500, 1000]
    assert all(r.episodes == 3 and len(r.rewards) == 3 for _, r in evaluations)
    assert checkpoints == [tmp_path / "step-400", tmp_path / "step-800"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "runloop.json",
        "step-400.json",
        "step-400.npz",
        "step-800.json",
        "step-800.npz",
    ]
    snapshot = progress[-1]
    assert snapshot["steps_per_second"] > 0 and snapshot["evaluations"] == 2
    assert snapshot["blocks_replaced"] == 6 and snapshot["replacement_reasons"] == {"fell": 6}
    assert snapshot["hidden"] == []
    assert json.loads(json.dumps(snapshot, allow_nan=False)) == snapshot


def test_the_paper_episode_end_is_used_and_logged_when_asked():
    with RunLoop(config(steps=500, episode_end="moved"), world_factory=Toy) as loop:
        loop.run()
        assert [e["episode_end"] for e in loop.evaluations] == ["moved"]
    with RunLoop(config(steps=500), world_factory=Toy) as loop:
        loop.run()
        assert [e["episode_end"] for e in loop.evaluations] == ["task"]


def test_resume_continues_from_the_latest_checkpoint(tmp_path):
    with RunLoop(config(steps=800), checkpoint_dir=tmp_path, world_factory=Toy) as first:
        first.run()
        saved = first.agent.snapshot()
    with RunLoop(
        config(steps=1000), checkpoint_dir=tmp_path, resume=True, world_factory=Toy
    ) as again:
        assert again.t == 800
        assert again.agent.snapshot()["plans"] == saved["plans"]
        assert [e["step"] for e in again.evaluations] == [500]
        assert again.baseline is not None
        again.run()
        assert again.t == 1000
        assert [e["step"] for e in again.evaluations] == [500, 1000]


def test_resume_without_checkpoint_starts_afresh(tmp_path):
    with RunLoop(
        config(), checkpoint_dir=tmp_path / "empty", resume=True, world_factory=Toy
    ) as loop:
        assert loop.t == 0


def test_reveal_at_makes_hidden_variables_known_after_that_step():
    cfg = config(steps=600, hidden=("bang", "z_f"), reveal_at=300, evaluate_every=None)
    with RunLoop(cfg, world_factory=Toy) as loop:
        assert "bang" not in loop.agent.model.variables
        for _ in range(300):
            loop.step()
        assert "bang" in loop.reading and "bang" in loop.agent.model.variables
        loop.run()
        assert loop.snapshot()["hidden"] == []
        assert "z_f'" in loop.agent.model.variables


def test_stop_early_and_close_twice():
    with RunLoop(config(evaluate_every=None), world_factory=Toy) as loop:
        loop.run(should_stop=lambda: loop.t >= 123)
        assert loop.t == 123
        loop.close()
    assert loop.world.closed == 2  # the world itself must be safe to close twice


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"steps": -1}, "steps"),
        ({"reveal_at": -5}, "reveal_at"),
        ({"evaluation_episodes": 0}, "evaluation_episodes"),
        ({"episode_end": "never"}, "episode_end must be one of task, moved, not 'never'"),
    ],
)
def test_bad_configs_are_named_errors(changes, message):
    with pytest.raises(RunConfigError, match=message):
        RunLoop(config(**changes), world_factory=Toy)


def test_config_round_trips_through_a_dict():
    from qlap.params import Params

    cfg = config(hidden=("bang", "z_f"), reveal_at=10, params=Params(action_choice="iac"))
    assert RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(RunConfigError, match="unknown"):
        RunConfig.from_dict({"sed": 1})


def test_the_agents_settings_live_in_params_and_old_configs_still_load():
    from qlap.params import Params

    assert "action_choice" not in RunConfig().to_dict()
    assert RunConfig().params.action_choice == "random"
    # a config logged when the run had its own action_choice: folded into params
    old = {**RunConfig().to_dict(), "action_choice": "iac"}
    assert RunConfig.from_dict(old).params == Params(action_choice="iac")


def test_the_real_world_runs_a_short_loop():
    pytest.importorskip("pybullet")
    with RunLoop(RunConfig(seed=1, steps=300, evaluate_every=None, checkpoint_every=None)) as loop:
        loop.run()
        snapshot = loop.snapshot()
    assert snapshot["step"] == 300 and snapshot["exploration_action"] == "babble"
    assert set(snapshot["landmarks"]) >= {"u_x", "u_y", "h_x", "x_rl"}


def test_qlap_run_prints_a_json_summary_and_writes_checkpoints(tmp_path, capsys):
    pytest.importorskip("pybullet")
    from app.cli import main

    code = main(
        [
            "run",
            "--steps",
            "400",
            "--seed",
            "2",
            "--evaluate-every",
            "200",
            "--episodes",
            "2",
            "--checkpoint-dir",
            str(tmp_path),
            "--json",
            "--quiet",
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["step"] == 400 and [e["step"] for e in summary["evaluations"]] == [200, 400]
    # no qa(bang, 1) this early: no episode called it
    assert [e["called_episodes"] for e in summary["evaluations"]] == [0, 0]
    assert (tmp_path / "step-400.json").exists() and (tmp_path / "runloop.json").exists()


def test_qlap_run_refuses_resume_without_a_folder(capsys):
    from app.cli import main

    assert main(["run", "--resume", "--steps", "10"]) == 2
    assert "--resume needs --checkpoint-dir" in capsys.readouterr().err


def test_qlap_run_names_an_unknown_hidden_variable(capsys):
    pytest.importorskip("pybullet")
    from app.cli import main

    assert main(["run", "--hidden", "bogus", "--steps", "10"]) == 2
    assert "unknown variable 'bogus'" in capsys.readouterr().err


def test_qlap_run_set_overrides_a_parameter_and_names_bad_ones(tmp_path, capsys):
    pytest.importorskip("pybullet")
    from app.cli import main
    from qlap.agent import Agent

    code = main(
        [
            "run",
            "--steps",
            "300",
            "--evaluate-every",
            "0",
            "--checkpoint-dir",
            str(tmp_path),
            "--checkpoint-every",
            "300",
            "--set",
            "action_choice=iac",
            "--set",
            "rest_ends_wait=false",
            "--set",
            "persistent_context_steps=20",
            "--quiet",
        ]
    )
    assert code == 0
    params = Agent.load(tmp_path / "step-300").params
    assert (params.action_choice, params.rest_ends_wait, params.persistent_context_steps) == (
        "iac",
        False,
        20,
    )
    capsys.readouterr()
    for item, message in (
        ("action_choice=greedy", "action_choice must be one of 'random', 'iac', not 'greedy'"),
        ("no_such=1", "unknown parameter 'no_such'"),
        ("rest_ends_wait=3", "bad value for rest_ends_wait: 3 (a bool like True)"),
        ("soon_window=abc", "bad value for soon_window: 'abc' (a int like 10)"),
        ("soon_window=2.5", "bad value for soon_window: 2.5 (a int like 10)"),
    ):
        assert main(["run", "--steps", "10", "--set", item]) == 2
        assert message in capsys.readouterr().err


def _snapshot(step: int) -> dict:
    return {"step": step, "dbns": 7, "plans": 2, "actions": {"closed": 1, "open": 3}}


def test_qlap_run_s_bar_shows_rate_eta_and_counts_on_a_terminal(monkeypatch):
    import io
    import sys

    from app.commands.run import ProgressBar

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    bar = ProgressBar(1000)
    bar.update(_snapshot(400))
    bar.update(_snapshot(1000))
    bar.close()
    last = terminal.getvalue().split("\r")[-1]
    assert " 1.00k/1.00k [" in last and "step/s" in last  # done, its rate
    assert last.rstrip().endswith("DBNs 7 plans 2 closed 1 open 3]")
    assert "<00:00" in terminal.getvalue()  # the time left


def test_qlap_run_s_bar_prints_nothing_off_a_terminal(capsys):
    from app.commands.run import ProgressBar

    bar = ProgressBar(1000)
    bar.update(_snapshot(1000))
    bar.close()
    assert capsys.readouterr().err == ""
