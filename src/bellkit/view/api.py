"""The explorer's engine: a request's JSON object in, the answer as plain JSON data out.

Every number the page draws is computed here by bellkit's own planners and learners; this module
knows nothing of HTTP (:mod:`bellkit.view.server` routes requests to it), so it is tested directly.

Requests are checked with the options grammar every other surface uses
(:func:`bellkit.specs.check_options`, the step-size and exploration registries, the bandit policy
registry); a bad field raises :class:`RequestError` naming the field, its value and the allowed form.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from bellkit._json import jsonable
from bellkit._types import FloatArray, IntArray
from bellkit.mdp.model import FiniteMDP
from bellkit.mdp.registry import MODELS as REGISTERED
from bellkit.mdp.registry import NamedMDP, resolve, slip_default, title
from bellkit.specs import Param, Registry, check_options
from bellkit.view.costs import (
    CURVE_POINTS,
    HISTORY_LIMIT,
    MAX_PAIRS,
    MAX_PULLS,
    PYTHON_STEPS,
    RequestError,
    Size,
    bandit_cost,
    check_budget,
    learn_cost,
    plan_cost,
    record_limit,
)

__all__ = [
    "HISTORY_LIMIT",
    "MODELS",
    "RequestError",
    "ViewModel",
    "bandit",
    "learn",
    "models",
    "plan",
]


@dataclass(frozen=True)
class ViewModel:
    """One model of the explorer's menu.

    Attributes:
        name: The name :func:`bellkit.mdp.registry.resolve` loads it by.
        title: One line for the menu.
        arrows: The direction of each action (``"N"``, ``"S"``, ``"E"``, ``"W"``), or ``None`` where
            actions are not moves (the policy is then written out).
    """

    name: str
    title: str
    arrows: tuple[str, ...] | None = None


#: The page's compass letter for each of the one table of arrows (``_display.ARROWS``).
_LETTERS = {"↑": "N", "↓": "S", "→": "E", "←": "W"}


#: The explorer's menu: the named models whose record lists them (:data:`bellkit.mdp.registry.MODELS`).
MODELS: tuple[ViewModel, ...] = tuple(
    ViewModel(rec.menu, title(rec.menu), rec.arrows) for rec in REGISTERED if rec.menu is not None
)

#: The planners the page offers, by their ``Solution.method`` names.
METHODS = (
    "value_iteration",
    "gauss_seidel",
    "policy_iteration",
    "modified_policy_iteration",
    "inexact_policy_iteration",
    "linear_programming",
)


# ---------------------------------------------------------------------- requests
def _options(body: Any, table: Mapping[str, Param | Registry], what: str) -> dict[str, Any]:
    """``body`` checked against ``table`` field by field; a bad field raises :class:`RequestError`."""
    if not isinstance(body, Mapping):
        raise RequestError(None, f"the {what} request must be a JSON object, got {type(body).__name__}")
    unknown = sorted(set(body) - set(table))
    if unknown:
        raise RequestError(
            unknown[0], f"unknown {what} field(s) {', '.join(unknown)}; known: {', '.join(table)}"
        )
    out: dict[str, Any] = {}
    for name, rule in table.items():
        given = {name: body[name]} if name in body and body[name] is not None else {}
        if not given and isinstance(rule, Param) and rule.required:
            raise RequestError(name, f"the {what} request needs the field {name!r}")
        if given and isinstance(rule, Param):
            _json_type(name, rule, given[name])
        try:
            if given and isinstance(rule, Param) and callable(rule.kind):
                out[name] = rule.kind(given[name])  # a checker of JSON values, not only of text
            else:
                out.update(check_options(given, {name: rule}, what))
        except ValueError as exc:
            raise RequestError(
                name, f"{what} field {name}: {exc}" if name not in str(exc) else str(exc)
            ) from None
        out.setdefault(name, None if isinstance(rule, Registry) or rule.required else rule.default)
    return out


def _json_type(name: str, rule: Param, value: Any) -> None:
    """A JSON value of the field's own type: numbers as numbers (never text), integers as integers.

    The command line reads text, so its grammar converts ``"0.9"``; a JSON request has types, and
    ``"gamma": "0.9"`` or ``"seed": 1e30`` (a float) is refused rather than converted.
    """
    kind = rule.kind
    if kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
        raise RequestError(
            name, f"{name} must be a JSON integer (no quotes, no decimal point), got {value!r}"
        )
    if kind == "float" and (isinstance(value, bool) or not isinstance(value, (int, float))):
        raise RequestError(name, f"{name} must be a JSON number (no quotes), got {value!r}")
    if kind == "bool" and not isinstance(value, bool):
        raise RequestError(name, f"{name} must be true or false, got {value!r}")


def _model_name(text: Any) -> str:
    if not isinstance(text, str):
        raise ValueError(f"model must be a model name (see GET /api/models), got {text!r}")
    if text.endswith(".npz"):
        raise ValueError("the explorer loads built-in models and Gymnasium ids, not files")
    return text


_MODEL_FIELDS: dict[str, Param | Registry] = {
    "model": Param("model", _model_name),
    "gamma": Param("gamma", low=0.0, high=1.0, default=None),
    "slip": Param("slip", low=0.0, high=1.0, default=None),
    "rewards": Param("rewards", lambda x: x, default=None),  # checked against the model's shape
}


@functools.lru_cache(maxsize=32)
def _load(name: str, slip: float | None) -> NamedMDP:
    """A model the explorer accepts, kept for the next request (a refused one raises, and is never kept)."""
    named = resolve(name, slip=slip)
    _check_pairs(name, named.mdp.n_states, named.mdp.n_actions)
    return named


def _check_pairs(name: str, n_states: int, n_actions: int) -> None:
    if n_states * n_actions > MAX_PAIRS:
        raise RequestError(
            "model",
            f"{name} has {n_states:,} states x {n_actions} actions; the explorer plans on at most "
            f"{MAX_PAIRS:,} pairs (bellkit solve takes any size)",
        )


def model_size(name: str, slip: float | None = None) -> Size:
    """The size of the model ``name`` names, without building a large one.

    ``random:SxAxK`` and ``slow-grid:N`` are sized from their parameters; every other name is a
    fixed built-in or Gymnasium toy-text model, loaded (and kept) once it is known to fit.

    Raises:
        RequestError: For an unknown name, or a model over :data:`MAX_PAIRS`.
    """
    from bellkit.mdp.registry import record

    try:
        rec = record(name)
        if rec is not None and rec.size is not None and rec.parse is not None:
            S, A, nnz, build = rec.size(rec.parse(name))
            _check_pairs(name, S, A)
            return Size(S, A, nnz, build)
        mdp = _load(name, slip).mdp
    except RequestError:
        raise
    except ValueError as exc:
        field = "slip" if slip is not None and "slip" in str(exc) else "model"
        raise RequestError(field, str(exc)) from None
    T: Any = mdp.T
    nnz = int(T.nnz) if mdp.is_sparse else int(np.count_nonzero(T))
    return Size(mdp.n_states, mdp.n_actions, nnz)


def _model(fields: Mapping[str, Any]) -> tuple[NamedMDP, FiniteMDP]:
    """The request's model with its ``gamma``, ``slip`` and ``rewards`` applied."""
    name = fields["model"]
    try:
        named = _load(name, fields["slip"])
    except RequestError:
        raise
    except ValueError as exc:
        field = "slip" if fields["slip"] is not None and "slip" in str(exc) else "model"
        raise RequestError(field, str(exc)) from None
    mdp = named.mdp
    changes: dict[str, Any] = {}
    if fields["gamma"] is not None:
        changes["gamma"] = fields["gamma"]
    if fields["rewards"] is not None:
        changes["R"] = _rewards(fields["rewards"], mdp)
    try:
        return named, mdp.replace(**changes) if changes else mdp
    except ValueError as exc:  # rewards whose values would overflow at this gamma, say
        raise RequestError("rewards" if "R[" in str(exc) else "gamma", str(exc)) from None


def _rewards(value: Any, mdp: FiniteMDP) -> FloatArray:
    """``R[s][a]`` from the request: a list of ``S`` lists of ``A`` finite numbers (``null``: unchanged)."""
    S, A = mdp.n_states, mdp.n_actions
    if not isinstance(value, list) or len(value) != S:
        raise RequestError(
            "rewards", f"rewards must be a list of {S} rows (one per state), got {_short(value)}"
        )
    R = np.array(mdp.R, dtype=np.float64)
    for s, row in enumerate(value):
        if not isinstance(row, list) or len(row) != A:
            raise RequestError("rewards", f"rewards[{s}] must be a list of {A} numbers, got {_short(row)}")
        for a, x in enumerate(row):
            if x is None:
                continue
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise RequestError("rewards", f"rewards[{s}][{a}] must be a finite number or null, got {x!r}")
            R[s, a] = float(x)
    return R


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ---------------------------------------------------------------------- the model as drawn
def _arrows(named: NamedMDP) -> list[str | None] | None:
    if named.record is not None and named.record.arrows is not None:
        return list(named.record.arrows)
    from bellkit._display import arrow

    letters = [_LETTERS.get(arrow(a)) for a in named.mdp.actions]
    return letters if any(letters) else None


def layout(named: NamedMDP) -> dict[str, Any]:
    """How the page draws the states.

    Returns:
        ``kind`` (``line``, ``grid``, ``wrap``), ``rows``, ``cols``, each state's ``[row, col]``
        cell, a ``marks`` letter per state (``S``, ``G``, ``H``, ...) and the action ``arrows``.
    """
    mdp, S = named.mdp, named.mdp.n_states
    marks: list[str] = list(named.marks) if named.marks is not None else [""] * S
    if named.record is not None and named.record.layout == "line":
        kind, rows, cols = "line", 1, S
        cells = [[0, s] for s in range(S)]
    elif mdp.grid is not None:  # the model's own grid (a named one's record gave it)
        kind, (rows, cols) = "grid", mdp.grid
        if all(isinstance(x, tuple) for x in mdp.states):
            cells = [[int(x[0]), int(x[1])] for x in mdp.states]  # type: ignore[index]
        else:
            cells = [list(divmod(s, cols)) for s in range(S)]
        for s in np.flatnonzero(mdp.terminal):  # a goal, where the record marks nothing else
            marks[int(s)] = marks[int(s)] or "G"
    else:
        kind = "wrap"
        cols = min(S, max(2, math.ceil(math.sqrt(S * 2))))
        rows = math.ceil(S / cols)
        cells = [list(divmod(s, cols)) for s in range(S)]
    return {
        "kind": kind,
        "rows": rows,
        "cols": cols,
        "cells": cells,
        "marks": marks,
        "arrows": _arrows(named),
    }


@functools.lru_cache(maxsize=32)
def _layout(name: str, slip: float | None) -> dict[str, Any]:
    """:func:`layout` of a loaded model, kept: a slider drag re-plans without rebuilding envs."""
    return layout(_load(name, slip))


def _describe(named: NamedMDP, mdp: FiniteMDP, slip: float | None) -> dict[str, Any]:
    return {
        "model": named.name,
        "title": title(named.name),
        "gamma": mdp.gamma,
        "slip": _slip(named.name, slip),
        "states": [_label(x) for x in mdp.states],
        "actions": [str(a) for a in mdp.actions],
        "terminal": mdp.terminal.tolist(),
        "allowed": None if mdp.allowed is None else mdp.allowed.tolist(),
        "start": mdp.initial.tolist(),
        "R": _masked(mdp, mdp.R),
        "layout": _layout(named.name, slip),
    }


def _slip(name: str, slip: float | None) -> float | None:
    """The slip probability the model was built with (``None`` where it has none)."""
    return slip if slip is not None else slip_default(name)


def _label(x: Any) -> str:
    return ",".join(map(str, x)) if isinstance(x, tuple) else str(x)


def _masked(mdp: FiniteMDP, table: FloatArray) -> Any:
    """``table`` as lists, ``None`` where an action is not allowed (or the value is not finite)."""
    out = np.array(table, dtype=np.float64)
    if mdp.allowed is not None:
        out = np.where(mdp.allowed, out, np.nan)
    return jsonable(out)


def _greedy(mdp: FiniteMDP, Q: FloatArray) -> tuple[FloatArray, IntArray]:
    """``V = max_a Q`` and the greedy policy over the allowed actions (ties to the lowest index)."""
    from bellkit.choice import greedy, row_max

    if mdp.allowed is not None:
        Q = np.where(mdp.allowed, Q, -np.inf)
    Q = np.where(np.isnan(Q), -np.inf, Q)
    return row_max(Q), greedy(Q)


def _policy_labels(mdp: FiniteMDP, policy: IntArray) -> list[str | None]:
    return [None if mdp.terminal[s] else str(mdp.actions[a]) for s, a in enumerate(policy)]


# ---------------------------------------------------------------------- the endpoints
def models(extra: str | None = None) -> dict[str, Any]:
    """``GET /api/models``: the menu, with each model's size, discount and slip.

    Args:
        extra: Another model to list after the menu's (the one ``bellkit view MODEL`` opens).
    """
    names = [m.name for m in MODELS]
    out = []
    for name in [*names, *([extra] if extra and extra not in names else [])]:
        _, mdp = _model({"model": _model_name(name), "gamma": None, "slip": None, "rewards": None})
        out.append(
            {
                "name": name,
                "title": title(name),
                "n_states": mdp.n_states,
                "n_actions": mdp.n_actions,
                "gamma": mdp.gamma,
                "slip": _slip(name, None),
            }
        )
    return {"models": out, "methods": list(METHODS)}


def _method(text: Any) -> str:
    from bellkit.planning.registry import PLANNERS

    _text(text)
    by_name = {p.method: p.code for p in PLANNERS.values() if p.method in METHODS}
    codes = {code: code for code in by_name.values()}
    if text not in by_name and text not in codes:
        raise ValueError(f"method must be one of {', '.join(METHODS)} (or {', '.join(codes)}), got {text!r}")
    return str(by_name.get(text, text))


_PLAN_FIELDS: dict[str, Param | Registry] = {
    **_MODEL_FIELDS,
    "method": Param("method", _method, default="vi"),
    "record": Param("record", "bool", default=False),
    "tol": Param("tol", low=0.0, low_open=True, default=1e-6),
}


def plan(body: Any) -> dict[str, Any]:
    """``POST /api/plan``: solve the model; with ``record``, value iteration's iterates too.

    Body: ``model`` (required), ``gamma``, ``slip``, ``rewards`` (``R[s][a]``), ``method``
    (:data:`METHODS`, default ``value_iteration``), ``record`` (default false), ``tol`` (default 1e-6).

    Returns:
        The model as drawn (``states``, ``actions``, ``R``, ``layout``, ...) and the plan: ``Q``,
        ``V``, ``policy`` (action labels, ``null`` at terminal states), ``policy_index``,
        ``iterations``, ``converged``, ``error_bound``; with ``record``, ``history`` (``history[t]``
        is ``Q^t``, ``Q^0 = 0``, at most :func:`record_limit` of them), ``history_V`` and
        ``history_policy``, and ``history_complete`` (whether the last iterate is the answer).

    Raises:
        RequestError: For a bad field, or a model the planner cannot solve (``gamma = 1`` without
            an end).
    """
    from bellkit.planning.registry import PLANNERS
    from bellkit.planning.registry import plan as run_planner

    fields = _options(body, _PLAN_FIELDS, "plan")
    code, record = fields["method"], fields["record"]
    if record and code != "vi":
        raise RequestError(
            "record", f"record gives value iteration's iterates; method is {PLANNERS[code].method}"
        )
    size = model_size(fields["model"], fields["slip"])
    cost, max_iterations = plan_cost(size, code, record)
    check_budget(cost, "model", f"{PLANNERS[code].method} on {fields['model']}")
    named, mdp = _model(fields)
    options = {"tol": fields["tol"], "max_iterations": max_iterations}
    try:
        if record:
            kept = record_limit(size) - 1
            first = run_planner(mdp, "vi", tol=fields["tol"], max_iterations=kept, record=True)
            sol = first if first.converged else run_planner(mdp, "vi", **options)
            history = first.history
        else:
            sol, history = run_planner(mdp, code, **options), None
    except ValueError as exc:
        raise RequestError("gamma" if "gamma" in str(exc) else "model", str(exc)) from None
    _, policy = _greedy(mdp, sol.Q)
    out = _describe(named, mdp, fields["slip"])
    out.update(
        {
            "method": sol.method,
            "iterations": sol.iterations,
            "converged": sol.converged,
            "error_bound": sol.error_bound,
            "Q": _masked(mdp, sol.Q),
            "V": jsonable(sol.V),
            "policy": _policy_labels(mdp, policy),
            "policy_index": policy.tolist(),
        }
    )
    if history is not None:
        iterates = [_greedy(mdp, Q) for Q in history]
        out["history"] = [_masked(mdp, Q) for Q in history]
        out["history_V"] = [jsonable(v) for v, _ in iterates]
        out["history_policy"] = [p.tolist() for _, p in iterates]
        out["history_complete"] = bool(first.converged)
    return jsonable(out)  # type: ignore[no-any-return]


def _algorithm(text: Any) -> str:
    from bellkit.tabular.config import algorithm_name

    _text(text)
    return algorithm_name(text)


_LEARN_FIELDS: dict[str, Param | Registry] = {
    **_MODEL_FIELDS,
    "algorithm": Param("algorithm", _algorithm, default="q_learning"),
    "steps": Param("steps", "int", low=1, high=1_000_000, default=10_000),
    "frames": Param("frames", "int", low=1, high=1_000, default=50),
    "seed": Param("seed", "int", low=0, high=2**63 - 1, default=0),
    "q_init": Param("q_init", low=-1e100, high=1e100, default=0.0),
    "max_episode_steps": Param("max_episode_steps", "int", low=1, default=None),
}


def _learn_table() -> dict[str, Param | Registry]:
    from bellkit.tabular.parsing import ALPHA, EXPLORATION

    return {**_LEARN_FIELDS, "alpha": ALPHA, "epsilon": EXPLORATION}


def learn(body: Any) -> dict[str, Any]:
    """``POST /api/learn``: run a tabular learner on the model and return evenly spaced frames.

    Body: ``model`` (required), ``algorithm`` (``q_learning``, ``sarsa``, ``expected_sarsa``,
    ``double_q``), ``steps``, ``alpha`` (a number or ``count:OMEGA``), ``epsilon`` (a number, a
    schedule ``linear:1:0.05:5000``, ``softmax:T`` or ``ucb:C``), ``seed``, ``frames``, and the
    model fields of :func:`plan` (``gamma``, ``slip``, ``rewards``), ``q_init``,
    ``max_episode_steps``.

    Returns:
        ``frames``: ``frames`` snapshots, the last at ``steps``, each with ``step``, ``Q``, ``V``,
        ``policy``, ``visits`` (``N(s, a)`` so far), ``q_error`` (``||Q - Q*||``) and
        ``greedy_value`` (the greedy policy's exact value from the start); the model as drawn; the
        optimal ``Q_star`` and ``V_star`` (``null``, and so are ``q_error`` and ``greedy_value``,
        where ``gamma = 1`` leaves a value undefined).
    """
    from bellkit.planning import policy_iteration
    from bellkit.tabular import TabularConfig
    from bellkit.tabular import learn as run_learner

    fields = _options(body, _learn_table(), "learn")
    if fields["frames"] > fields["steps"]:
        raise RequestError("frames", f"frames ({fields['frames']}) must be at most steps ({fields['steps']})")
    size = model_size(fields["model"], fields["slip"])
    cost = learn_cost(size, fields["steps"], fields["frames"], evaluate=True)
    check_budget(
        cost, "steps", f"{fields['steps']:,} steps with {fields['frames']} frames on {fields['model']}"
    )
    named, mdp = _model(fields)
    config_fields = {k: fields[k] for k in ("alpha", "epsilon") if fields[k] is not None}
    config = TabularConfig(
        algorithm=fields["algorithm"],
        steps=fields["steps"],
        gamma=mdp.gamma,
        q_init=fields["q_init"],
        max_episode_steps=fields["max_episode_steps"] or named.max_episode_steps,
        n_checkpoints=fields["frames"],
        **config_fields,
    )
    backend: Literal["python", "numba"] = "python" if fields["steps"] <= PYTHON_STEPS else "numba"
    try:
        star = policy_iteration(mdp)
    except ValueError:  # no Q* to compare with (gamma = 1 and a state that never ends): learn only
        star = None
    res = run_learner(mdp, config, seed=fields["seed"], backend=backend, evaluate=star is not None)
    frames = []
    for j, step in enumerate(res.checkpoints):
        Q = res.snapshots[0, j]
        V, policy = _greedy(mdp, Q)
        frames.append(
            {
                "step": int(step),
                "Q": _masked(mdp, Q),
                "V": V,
                "policy": _policy_labels(mdp, policy),
                "visits": res.visits[0, j],
                "q_error": None if res.q_error is None else res.q_error[0, j],
                "greedy_value": None if res.greedy_value is None else res.greedy_value[0, j],
            }
        )
    out = _describe(named, mdp, fields["slip"])
    out.update(
        {
            "algorithm": fields["algorithm"],
            "steps": fields["steps"],
            "seed": fields["seed"],
            "backend": res.backend,
            "episodes": int(res.episode_returns[0].size),
            "frames": frames,
            "Q_star": None if star is None else _masked(mdp, star.Q),
            "V_star": None if star is None else star.V,
        }
    )
    return jsonable(out)  # type: ignore[no-any-return]


def _problem_name(text: Any) -> str:
    from bellkit.bandits.problems import PROBLEMS

    _text(text)
    if text not in PROBLEMS:
        raise ValueError(f"problem must be one of {', '.join(PROBLEMS)}, got {text!r}")
    return str(text)


def _text(value: Any) -> None:
    if not isinstance(value, str):
        raise ValueError(f"expected text, got {value!r}")


def _policies(value: Any) -> list[str]:
    from bellkit.bandits import parse_policy

    if isinstance(value, str):
        value = [x.strip() for x in value.split(",") if x.strip()]
    if not isinstance(value, list) or not value or not all(isinstance(x, str) for x in value):
        raise ValueError(
            f"policies must be a non-empty list of policy specs (eps:0.1, ucb:2, ...), got {value!r}"
        )
    if len(set(value)) != len(value):
        raise ValueError(f"policies lists a policy twice: {value!r}")
    for spec in value:
        parse_policy(spec)  # raises naming the spec and the allowed forms
    return list(value)


def _arm_means(value: Any) -> list[float]:
    if not isinstance(value, list) or not all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
    ):
        raise ValueError(f"means must be a list of numbers, got {value!r}")
    return [float(x) for x in value]


_BANDIT_FIELDS: dict[str, Param | Registry] = {
    "problem": Param("problem", _problem_name, default="testbed"),
    "means": Param("means", _arm_means, default=None),
    "k": Param("k", "int", low=2, high=1000, default=10),
    "offset": Param("offset", low=-1e6, high=1e6, default=0.0),
    "sd": Param("sd", low=0.0, high=1e6, default=1.0),
    "policies": Param("policies", _policies, default=["greedy", "eps:0.1", "eps:0.01"]),
    "steps": Param("steps", "int", low=1, high=100_000, default=1000),
    "runs": Param("runs", "int", low=1, high=10_000, default=200),
    "seed": Param("seed", "int", low=0, high=2**63 - 1, default=0),
}


def bandit(body: Any) -> dict[str, Any]:
    """``POST /api/bandit``: explore vs exploit, every policy on the same runs.

    Body: ``problem`` (``testbed``, ``nonstationary``, ``bernoulli``, ``gaussian``), ``means`` (for
    the last two), ``k``, ``offset``, ``sd``, ``policies`` (specs: ``greedy``, ``eps:0.1``,
    ``ucb:2``, ``ts``, ...), ``steps``, ``runs``, ``seed``.

    Returns:
        ``step`` (the x axis) and per policy ``average_reward``, ``optimal_percent`` and
        ``cumulative_regret``, each averaged over the runs (block means beyond
        :data:`CURVE_POINTS` steps).
    """
    from bellkit.bandits import parse_policy, simulate
    from bellkit.bandits.problems import make_problem

    fields = _options(body, _BANDIT_FIELDS, "bandit")
    pulls = fields["runs"] * fields["steps"] * len(fields["policies"])
    if pulls > MAX_PULLS:
        raise RequestError(
            "runs", f"runs x steps x policies = {pulls:,} pulls; the explorer simulates at most {MAX_PULLS:,}"
        )
    k = len(fields["means"]) if fields["means"] is not None else fields["k"]
    cost = bandit_cost(k, fields["runs"], fields["steps"], fields["policies"])
    check_budget(
        cost,
        "runs",
        f"{len(fields['policies'])} policies x {fields['runs']} runs x {fields['steps']} steps of {k} arms",
    )
    try:
        problem = make_problem(
            fields["problem"], fields["means"], k=fields["k"], offset=fields["offset"], sd=fields["sd"]
        )
    except ValueError as exc:
        raise RequestError("means", str(exc)) from None
    policies = {spec: parse_policy(spec) for spec in fields["policies"]}
    results = simulate(problem, policies, fields["runs"], fields["steps"], seed=fields["seed"])
    steps = fields["steps"]
    window = max(1, math.ceil(steps / CURVE_POINTS))
    blocks = _block_means(np.arange(1, steps + 1, dtype=np.float64), window)
    curves = []
    for spec, r in results.items():
        curves.append(
            {
                "policy": spec,
                "average_reward": _block_means(r.rewards.mean(axis=0), window),
                "optimal_percent": _block_means(100.0 * r.optimal.mean(axis=0), window),
                "cumulative_regret": _block_means(np.cumsum(r.regret, axis=1).mean(axis=0), window),
            }
        )
    return jsonable(  # type: ignore[no-any-return]
        {
            "problem": fields["problem"],
            "k": int(getattr(problem, "k", fields["k"])),
            "runs": fields["runs"],
            "steps": steps,
            "seed": fields["seed"],
            "window": window,
            "step": blocks,
            "curves": curves,
        }
    )


def _block_means(x: FloatArray, window: int) -> FloatArray:
    """Means of consecutive windows of ``window`` values (the last may be shorter)."""
    if window == 1:
        return x
    edges = np.arange(0, x.size, window)
    return np.add.reduceat(x, edges) / np.diff(np.append(edges, x.size))


#: The endpoints by path, for the server.
POST_ROUTES: dict[str, Callable[[Any], dict[str, Any]]] = {"plan": plan, "learn": learn, "bandit": bandit}
