"""Synonym variables (qlap/synonyms.py) and the named variant that keeps DBNs between them
from becoming plans (``Params.synonym_plans``)."""

import math
from dataclasses import replace

import numpy as np

from qlap.agent import Agent
from qlap.events import Event
from qlap.protocol import VariableSpec
from qlap.synonyms import synonym_pairs
from tests.qlap.test_agent import FAST, U_PLUS, X_UP, _deterministic_dbn, live


def _walk(steps=2000, seed=0):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.choice([-0.1, 0.0, 0.1], size=steps))


def test_synonyms_move_together_or_against_each_other_at_almost_every_change():
    x = _walk()
    rng = np.random.default_rng(1)
    other = _walk(seed=2)
    nudged = x + 2.0
    nudged[rng.choice(len(x), 150, replace=False)] += 0.5  # about 15 % of its changes disagree
    readings = np.column_stack([x, x + 2.0, -x, other, nudged])
    names = ["x", "shifted", "mirrored", "other", "nudged"]
    found = synonym_pairs(readings, names, [0.01] * 5, agreement=0.95, min_steps=10)
    assert found == {
        frozenset(("x", "shifted")),
        frozenset(("x", "mirrored")),
        frozenset(("shifted", "mirrored")),
    }
    # a looser agreement takes the nudged copy in too; too few changing steps, nothing
    assert frozenset(("x", "nudged")) in synonym_pairs(readings, names, [0.01] * 5, 0.7, 10)
    assert synonym_pairs(readings[:5], names, [0.01] * 5, 0.95, min_steps=10) == set()


def test_unknown_readings_and_a_single_row_give_no_synonyms():
    x = _walk(200)
    unknown = np.full(200, np.nan)
    assert (
        synonym_pairs(np.column_stack([x, unknown]), ["x", "later"], [0.01] * 2, 0.95, 10) == set()
    )
    assert synonym_pairs(np.zeros((1, 2)), ["a", "b"], [0.01] * 2, 0.95, 1) == set()


class Rulers:
    """A motor moves a point along [0, 6]; a second ruler reads the same point from 1 unit
    further away (``y = x + 1``): two names for one motion."""

    variables = (
        VariableSpec("u", "motor", -1.0, 1.0),
        VariableSpec("x", "continuous", 0.0, 6.0),
        VariableSpec("y", "continuous", 1.0, 7.0),
    )

    def reset(self, seed=None):
        self.x, self.u = 2.0, 0.0
        return self._read()

    def step(self, motors):
        self.u = float(motors["u"])
        self.x = min(6.0, max(0.0, self.x + 0.3 * self.u))
        return self._read()

    def reveal(self, names):
        pass

    def _read(self):
        return {"u": self.u, "x": self.x, "y": self.x + 1.0}


X_HIGH = Event("x", 3.0, math.inf)
Y_HIGH = Event("y", 4.0, math.inf)


def _rulers(**variant):
    """After 3 000 steps in the Rulers world (landmarks 3 on x, 4 on y), the plans for
    ``qa(x, (3, +∞))`` handed to the agent and a deterministic ``⟨∅ : x→(3, +∞) ⇒ y→(4, +∞)⟩``
    offered to ``_make_plans``."""
    agent = Agent(Rulers.variables, replace(FAST, **variant), seed=3)
    agent.model.add_landmark("x", 3.0, t=0)
    agent.model.add_landmark("y", 4.0, t=0)
    live(agent, Rulers(), 3000)
    for antecedent, consequent in ((U_PLUS, X_UP), (X_UP, X_HIGH)):
        _deterministic_dbn(agent, antecedent, consequent, 19, 20)
        agent._make_plans(agent.t)
        for _ in range(10):
            agent.actions[consequent].record(True, agent.params)
    restated = _deterministic_dbn(agent, X_HIGH, Y_HIGH, 19, 20)
    agent._make_plans(agent.t)
    return agent, restated


def test_without_synonym_plans_a_dbn_that_only_restates_the_geometry_is_no_plan():
    agent, restated = _rulers(synonym_plans=False)
    assert agent._synonyms() == {frozenset(("x", "y"))}
    assert restated.id not in agent.plans and agent.action("qa(y, (4, +∞))") is None
    assert agent.action("qa(x, (3, +∞))") is not None  # the plans on one variable stay
    default, restated = _rulers()
    assert restated.id in default.plans  # QLAP.md §6: every deterministic DBN may be one
