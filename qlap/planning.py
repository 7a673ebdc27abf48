"""Plan making and the upkeep of the learned structure (docs/algorithm.md §6, §7).

:class:`Planning` is the part of :class:`qlap.agent.Agent` that turns sufficiently
deterministic DBNs into plans of actions under restriction 2 (the antecedent is a motor value
or a reliably achievable action; the context value can be brought about, its parts reachable
or persistent), runs the deletion rules of §7 with their cascades (a deleted DBN takes its
plan, an action without plans goes, a frame of the call stack that lost its plan ends), and
keeps motor actions in step with the motors' landmarks.

It owns the actions, the plans and the deletion counts; it is given the model and the
parameters (:class:`Planning`'s constructor).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING

from qlap import deletion
from qlap.actions import CLOSED, Action
from qlap.events import Event
from qlap.landmarks import LandmarkChange
from qlap.options import Plan
from qlap.params import Params
from qlap.qualitative import (
    DIRECTION,
    DIRECTION_ZERO,
    MOTOR,
)
from qlap.replay import Replay

if TYPE_CHECKING:
    from qlap.model import Model

DELETION_CAUSES = ("closed_action", "stale", "unreliable", "landmark", "cascade")
"""Why DBNs were deleted, counted in :attr:`Planning.deletions` (§7 rules a, b, c; §5;
cascades)."""


class Planning:
    """The learned structure of an agent (§6, §7): its actions, its plans and the count of its
    deletions by cause, owned here.  It is given the model (whose DBNs the plans are made of,
    and which it deletes DBNs from) and the parameters; it never touches the call stack: after
    any change the agent has the call stack drop the frames whose plan or action is gone
    (:meth:`qlap.calls.CallStack.validate`)."""

    def __init__(
        self,
        model: Model,
        params: Params,
        actions: dict[Event, Action] | None = None,
        plans: dict[int, Plan] | None = None,
        deletions: dict[str, int] | None = None,
    ) -> None:
        self.model = model
        self.params = params
        self.actions: dict[Event, Action] = {} if actions is None else actions
        """Every action by its goal event, motor actions included (§6)."""
        self.plans: dict[int, Plan] = {} if plans is None else plans
        """Every plan by the id of its DBN (§6)."""
        self.deletions: dict[str, int] = (
            dict.fromkeys(DELETION_CAUSES, 0) if deletions is None else deletions
        )
        """DBNs deleted so far, by cause (:data:`DELETION_CAUSES`)."""

    def is_closed(self, event: Event) -> bool:
        """True when the action ``qa(event)`` exists and is closed (§3 rule 5, §6)."""
        action = self.actions.get(event)
        return action is not None and action.status(self.params) == CLOSED

    def sorted_actions(self) -> list[Action]:
        """The actions in the order of their goals."""
        return [self.actions[g] for g in sorted(self.actions)]

    def action(self, name: str) -> Action | None:
        """The action called ``name`` (see :func:`qlap.actions.action_name`), if it exists."""
        for action in self.actions.values():
            if action.name == name:
                return action
        return None

    def delete(self, t: int, history: Callable[[], Replay] | None = None) -> None:
        """The three deletion rules of §7, with their cascades."""
        dbns, params = self.model.dbns, self.params
        for dbn_id in deletion.unused_dbns_of_closed_actions(dbns, self.actions, params):
            self._remove_dbn(dbn_id, "closed_action")
        for dbn_id in deletion.stale_dbns(dbns, self.plans, t, params):
            self._remove_dbn(dbn_id, "stale")
        for plan_id in deletion.unreliable_plans(dbns, self.plans, self.actions, params):
            self._remove_plan(plan_id, "unreliable")
        if params.persistent_contexts and params.reachable_contexts_only:
            for plan_id in self.unreachable_plans(history):
                self._remove_plan(plan_id, "unreliable")

    def unreachable_plans(self, history: Callable[[], Replay] | None = None) -> list[int]:
        """With ``persistent_contexts``: plans of non-closed actions whose DBN's best context
        value (the highest rel over values with ``min_context_count`` trials) cannot be
        brought about (:meth:`_reachable_value`): contexts keep growing after a DBN became a
        plan, and "the block in the air" may come in only then.  ``history()``: the learning
        step's history table (default: built here)."""
        history = history or self.history_table()
        doomed = []
        plans = dict(sorted(self.plans.items()))
        for plan_id, _, dbn in deletion.judged_plans(
            self.model.dbns, plans, self.actions, self.params
        ):
            best = dbn.best_value
            if best is not None and not all(
                self._reachable_cell(dbn, name, index, history)
                for name, index in zip(dbn.context, best, strict=True)
            ):
                doomed.append(plan_id)
        return doomed

    def apply_landmark_change(self, change: LandmarkChange, motors: Iterable[str], t: int) -> None:
        """Delete what a split interval invalidated; restart plans whose states shifted (§5)."""
        for event in sorted(change.invalidated):
            if event in self.actions:
                self._remove_action(event)
        for plan in list(self.plans.values()):
            if plan.antecedent in change.invalidated and plan.dbn_id in self.plans:
                self._remove_plan(plan.dbn_id, "landmark")
            elif (set(plan.context) - set(plan.cuts)) & set(change.variables):
                plan.reset(plan.context, plan.cuts)  # its states' indices shifted
        self.sync_motor_actions(motors, t)
        self.sync_plans()

    def make_plans(self, t: int, history: Callable[[], Replay] | None = None) -> None:
        """Turn sufficiently deterministic DBNs into plans, under restriction 2 (§6)."""
        history = history or self.history_table()
        for dbn_id in sorted(self.model.dbns):
            dbn = self.model.dbns[dbn_id]
            if dbn_id in self.plans or not dbn.sufficiently_deterministic:
                continue
            action = self.actions.get(dbn.consequent)
            if action is not None and not action.accepts_plans(self.params):
                continue
            if not self._achievable(dbn.antecedent):
                continue
            if self.params.reachable_contexts_only and not self.reachable_context(dbn, history):
                continue
            if action is None:
                action = Action(dbn.consequent, motor=False, created_at=t)
                action.success_rate = self.params.initial_success_rate
                self.actions[dbn.consequent] = action
            plan = Plan(dbn_id, dbn.consequent, dbn.antecedent, tuple(dbn.context), t)
            plan.cuts = dict(dbn.cuts)
            plan.success_rate = self.params.initial_success_rate
            self.plans[dbn_id] = plan
            action.plans.append(dbn_id)

    def reachable_context(self, dbn, replay: Callable[[], Replay] | None = None) -> bool:
        """Some context value in which the DBN is sufficiently deterministic can be brought
        about: each of its directions of change is 0 or has an action (``reachable_contexts_only``).
        "The block is already falling" (``z_f'`` = −) is no context a plan can set up.  With
        ``persistent_contexts`` each other value (motors aside) is reliably achievable or
        persists (:meth:`Replay.longest_run` ≥ ``persistent_context_steps``): "the block in
        the air" is neither.  ``replay()`` gives the learning step's history table (default:
        built here)."""
        replay = replay or self.history_table()
        for value in self._deterministic_values(dbn):
            if all(
                self._reachable_cell(dbn, name, index, replay)
                for name, index in zip(dbn.context, value, strict=True)
            ):
                return True
        return False

    def history_table(self) -> Callable[[], Replay]:
        """The history table under the current landmarks, built on the first call only."""
        return functools.cache(lambda: Replay.of(self.model))

    def _reachable_cell(self, dbn, name: str, cell: int, replay: Callable[[], Replay]) -> bool:
        """Some value of ``name`` in ``dbn``'s cell ``cell`` is reachable (the value itself,
        unless the DBN reads ``name`` through its own cuts, ``Model.cells``)."""
        return any(
            self._reachable_value(name, index, replay)
            for index in self.model.cell_members(dbn, name, cell)
        )

    def _reachable_value(self, name: str, index: int, replay: Callable[[], Replay]) -> bool:
        """One context variable's value, as :meth:`reachable_context` reads it."""
        model = self.model
        kind = model.variables[name].kind
        if kind == DIRECTION:
            return index == DIRECTION_ZERO or model.event_for(name, index) in self.actions
        if not self.params.persistent_contexts or kind == MOTOR:
            return True
        action = self.actions.get(model.event_for(name, index))
        if action is not None and action.reliably_achievable(self.params):
            return True
        return replay().longest_run(model, name, index) >= self.params.persistent_context_steps

    def _deterministic_values(self, dbn) -> Iterator[tuple[int, ...]]:
        """The context values with enough trials in which ``dbn`` is sufficiently deterministic
        (rel above its threshold, §4)."""
        for value, (_, trials) in dbn.table().items():
            if trials >= self.params.min_context_count and dbn.rel(value) > (
                dbn.deterministic_reliability
            ):
                yield value

    def _achievable(self, antecedent: Event) -> bool:
        """Restriction 2 [paper]: the antecedent is a motor value or a reliable action."""
        action = self.actions.get(antecedent)
        return action is not None and action.reliably_achievable(self.params)

    def sync_plans(self) -> None:
        """Drop plans whose DBN is gone; restart Q tables whose DBN's context changed."""
        for plan_id in [p for p in self.plans if p not in self.model.dbns]:
            self._remove_plan(plan_id)
        for plan in self.plans.values():
            dbn = self.model.dbns[plan.dbn_id]
            context = tuple(dbn.context)
            if context != plan.context or dbn.cuts != plan.cuts:
                plan.reset(context, dbn.cuts)

    def sync_motor_actions(self, motors: Iterable[str], t: int) -> None:
        """One motor action per value of every motor variable (§6), after any landmark change;
        a new one is created at ``t``."""
        wanted: set[Event] = set()
        for name in motors:
            variable = self.model.variables[name]
            wanted.update(self.model.event_for(name, i) for i in range(variable.size))
        for goal in [g for g, a in self.actions.items() if a.motor and g not in wanted]:
            self._remove_action(goal)
        for goal in sorted(wanted):
            if goal not in self.actions:
                self.actions[goal] = Action(goal, motor=True, created_at=t)

    # --- deletion cascades -------------------------------------------------------------------

    def _remove_dbn(self, dbn_id: int, cause: str) -> None:
        if dbn_id in self.plans:
            self._remove_plan(dbn_id, cause)
        elif dbn_id in self.model.dbns:
            self.model.remove_dbn(dbn_id, retire=self._retires(cause))
            self.deletions[cause] += 1

    def _retires(self, cause: str) -> bool:
        """Whether a deletion for ``cause`` retires the DBN's pair (``retire_deleted_pairs``)."""
        return self.params.retire_deleted_pairs and cause in ("stale", "unreliable")

    def _remove_plan(self, plan_id: int, cause: str = "cascade") -> None:
        """Delete a plan and its DBN; an action left with no plan goes too (§7)."""
        plan = self.plans.pop(plan_id, None)
        if plan_id in self.model.dbns:
            self.model.remove_dbn(plan_id, retire=self._retires(cause))
            self.deletions[cause] += 1
        if plan is None:
            return
        action = self.actions.get(plan.goal)
        if action is not None and plan_id in action.plans:
            action.plans.remove(plan_id)
            if not action.plans and not action.motor:
                self._remove_action(plan.goal)

    def _remove_action(self, goal: Event) -> None:
        """Delete an action: out of every plan's subactions; plans that need it go (§7)."""
        action = self.actions.pop(goal, None)
        if action is None:
            return
        for plan_id in list(action.plans):
            self._remove_plan(plan_id)
        for plan in list(self.plans.values()):
            if plan.antecedent == goal:
                self._remove_plan(plan.dbn_id)
            else:
                for row in plan.q.values():
                    row.pop(goal, None)
