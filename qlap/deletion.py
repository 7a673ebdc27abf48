"""Deletion for cognitive load (§7; the paper's §III, restriction 3).

Three rules, applied every learning period; each returns ids and leaves the cascade (an action
losing its last plan, plans whose antecedent action is gone) to :class:`qlap.agent.Agent`:

(a) when an action is closed, every DBN predicting its event that is not one of its plans;
(b) a DBN that has not become a plan ``dbn_plan_deadline`` steps after it was created;
(c) when the action is not closed, a plan whose reliability is below ``min_plan_reliability``
    in every context value (values with at least ``min_context_count`` trials; a plan with no
    such value is kept until it has evidence).  Reliability is read two ways [ours]: the DBN's
    CPT, and the plan's own record of successes by the context value it was started in.  The
    second catches plans whose DBN is reliable only in a context value the plan cannot reach
    (seen: ``⟨z_f' : y_tb'→+ ⇒ e_t'→−⟩``, reliable while a new block settles, 0 of 95 as a plan).
    With ``min_plan_success`` [ours] a plan whose whole record is below that floor goes as well.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from qlap.actions import CLOSED, Action
from qlap.dbn import DBN
from qlap.events import Event
from qlap.options import Plan
from qlap.params import Params


def unused_dbns_of_closed_actions(
    dbns: Mapping[int, DBN], actions: Mapping[Event, Action], params: Params
) -> list[int]:
    """Rule (a): DBNs predicting a closed action's event that are not its plans."""
    doomed = []
    for dbn_id, dbn in dbns.items():
        action = actions.get(dbn.consequent)
        if action is None or action.motor or action.status(params) != CLOSED:
            continue
        if dbn_id not in action.plans:
            doomed.append(dbn_id)
    return doomed


def stale_dbns(
    dbns: Mapping[int, DBN], plans: Mapping[int, Plan], t: int, params: Params
) -> list[int]:
    """Rule (b): DBNs that are not plans ``dbn_plan_deadline`` steps after creation."""
    return [
        dbn_id
        for dbn_id, dbn in dbns.items()
        if dbn_id not in plans and t - dbn.created_at >= params.dbn_plan_deadline
    ]


def unreliable_plans(
    dbns: Mapping[int, DBN],
    plans: Mapping[int, Plan],
    actions: Mapping[Event, Action],
    params: Params,
) -> list[int]:
    """Rule (c): plans of non-closed actions below ``min_plan_reliability`` everywhere."""
    doomed = []
    for plan_id, plan, dbn in judged_plans(dbns, plans, actions, params):
        if (
            never_reliable(dbn, params)
            or plan.never_reliable(params.min_context_count, params.min_plan_reliability)
            or rarely_succeeds(plan, params)
        ):
            doomed.append(plan_id)
    return doomed


def judged_plans(
    dbns: Mapping[int, DBN],
    plans: Mapping[int, Plan],
    actions: Mapping[Event, Action],
    params: Params,
) -> Iterator[tuple[int, Plan, DBN]]:
    """``(id, plan, DBN)`` of the plans rule (c) judges: those of actions that are not closed."""
    for plan_id, plan in plans.items():
        action = actions.get(plan.goal)
        dbn = dbns.get(plan_id)
        if action is not None and dbn is not None and action.status(params) != CLOSED:
            yield plan_id, plan, dbn


def rarely_succeeds(plan: Plan, params: Params) -> bool:
    """Rule (c) with ``min_plan_success`` [ours]: the plan's whole record, over at least
    ``min_plan_success_attempts`` attempts, is below ``min_plan_success``."""
    if params.min_plan_success <= 0.0 or plan.attempts < params.min_plan_success_attempts:
        return False
    return (plan.successes + 1) / (plan.attempts + 2) < params.min_plan_success


def never_reliable(dbn: DBN, params: Params) -> bool:
    """True when every counted context value of ``dbn`` has rel below the floor (rule c)."""
    counted = [
        (successes + 1) / (trials + 2)
        for successes, trials in dbn.table().values()
        if trials >= params.min_context_count
    ]
    return bool(counted) and max(counted) < params.min_plan_reliability
