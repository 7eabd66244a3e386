"""Cassandra's ``.pomdp`` format, read and written: the grammar of pomdp-solve's ``parser.y``.

A file is a preamble (``discount:``, ``values: reward|cost``, ``states:``, ``actions:``,
``observations:`` as a count or a list of names, and an optional ``start:``) and then entries:

==========================================  ==================================================
``T: a : s : s' p``                          one probability; ``T: a : s`` then a row (or
                                             ``uniform``, ``reset``); ``T: a`` then a matrix
                                             (or ``uniform``, ``identity``)
``O: a : s' : o p``                          likewise, rows over observations
``R: a : s : s' : o v``                      one reward; ``R: a : s : s'`` then ``|O|`` values;
                                             ``R: a : s`` then an ``|S| x |O|`` matrix
==========================================  ==================================================

Each of ``a``, ``s``, ``s'``, ``o`` is a name, an index or ``*`` (every one); a later entry
overwrites an earlier one. ``start:`` is a vector, ``uniform``, a state's name, or ``start include:``
/ ``start exclude:`` with a list of states (uniform over those). ``#`` starts a comment.

The reward ``R(s, a, s', o)`` is reduced to its expectation ``R(s, a) = sum_s' T(s'|s, a) sum_o
Z(o|s', a) R(s, a, s', o)``, which is all a planner needs; :func:`write_pomdp` writes that
expectation (``R: a : s : * : * v``), so a file read, written and read again gives the same model.
Rows summing to 1 within pomdp-solve's tolerance (``1e-5``) are normalised, with a warning that
counts them (pomdp.org's ``1d.POMDP`` has rows of ``0.333333`` three times); rows further off are
refused, naming the row, its sum and the line that last wrote it.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray
from bellkit.pomdp.model import FinitePOMDP

__all__ = ["FILE_TOLERANCE", "parse_pomdp", "read_pomdp", "write_pomdp"]

FILE_TOLERANCE = 1e-5
"""How far from 1 a row of a file may sum (pomdp-solve's ``EPSILON``); such rows are normalised."""

_KEYWORDS = {"discount", "values", "states", "actions", "observations", "start", "T", "O", "R"}
_RESERVED = _KEYWORDS | {"uniform", "identity", "reward", "cost", "include", "exclude", "reset"}
"""pomdp-solve's reserved words (``scanner.l``): never a name."""
_EXACT = 1e-12
"""A row within this of summing to 1 is kept as written (normalising it would change its bits)."""
_NAME = re.compile(r"[a-zA-Z][a-zA-Z0-9_\-]*\Z")
_TOKEN = re.compile(r"[^\s:]+|:")


class _Tokens:
    """The file's tokens with their line numbers; errors name the line."""

    def __init__(self, text: str, where: str) -> None:
        self.items: list[tuple[str, int]] = []
        for number, line in enumerate(text.splitlines(), start=1):
            self.items.extend((tok, number) for tok in _TOKEN.findall(line.split("#", 1)[0]))
        self.i = 0
        self.where = where

    def peek(self) -> str | None:
        return self.items[self.i][0] if self.i < len(self.items) else None

    def line(self) -> int:
        return self.items[min(self.i, len(self.items) - 1)][1] if self.items else 1

    def next(self, expected: str) -> str:
        if self.i >= len(self.items):
            raise self.error(f"expected {expected}, got the end of the file")
        tok = self.items[self.i][0]
        self.i += 1
        return tok

    def colon(self) -> None:
        tok = self.next("':'")
        if tok != ":":
            self.i -= 1
            raise self.error(f"expected ':', got {tok!r}")

    def error(self, message: str) -> ValueError:
        return ValueError(f"{self.where}:{self.line()}: {message}")

    def numbers(self) -> list[float]:
        """Every number from here to the next keyword (or the end)."""
        out: list[float] = []
        while (tok := self.peek()) is not None and _is_number(tok):
            out.append(float(tok))
            self.i += 1
        return out


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return tok.lower() not in ("nan", "inf", "-inf", "+inf", "infinity", "-infinity")


@dataclass
class _Space:
    """States, actions or observations: a count and, where the file named them, the names."""

    what: str
    n: int = 0
    names: list[str] | None = None

    def parse(self, tok: str, toks: _Tokens) -> list[int]:
        """The indices ``tok`` means: ``*`` is every one."""
        if tok == "*":
            return list(range(self.n))
        if self.names is not None and tok in self.names:
            return [self.names.index(tok)]
        if re.fullmatch(r"\d+", tok) and int(tok) < self.n:
            return [int(tok)]
        known = f"one of {' '.join(self.names)}" if self.names else f"an index in 0..{self.n - 1}"
        toks.i -= 1
        raise toks.error(f"unknown {self.what} {tok!r}: expected {known} or '*'")


@dataclass
class _Rewards:
    """``R(s, a, s', o)`` as the entries set it: a value per ``(a, s)`` and what overrides it."""

    A: int
    S: int
    base: FloatArray = field(init=False)
    over: dict[tuple[int, int], dict[int, tuple[float | None, dict[int, float]]]] = field(
        init=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        self.base = np.zeros((self.A, self.S))

    def set(self, a: int, s: int, s2: int | None, o: int | None, value: float, S: int) -> None:
        """Set ``R(s, a, s2, o)``; ``None`` is every next state or observation."""
        if s2 is None and o is None:
            self.base[a, s] = value
            self.over.pop((a, s), None)
            return
        cells = self.over.setdefault((a, s), {})
        for t in range(S) if s2 is None else (s2,):
            every, per_o = cells.get(t, (None, {}))
            if o is None:
                cells[t] = (value, {})
            else:
                cells[t] = (every, {**per_o, o: value})

    def expectation(self, T_rows: dict[tuple[int, int], dict[int, float]], Z: FloatArray) -> FloatArray:
        """``R(s, a) = sum_s' T sum_o Z R``, ``(S, A)``."""
        out = self.base.copy()
        for (a, s), cells in self.over.items():
            row, base = T_rows.get((a, s), {}), self.base[a, s]
            for t, (every, per_o) in cells.items():
                p = row.get(t, 0.0)
                if p == 0.0:
                    continue
                level = base if every is None else every
                values = np.full(Z.shape[2], level)
                for o, v in per_o.items():
                    values[o] = v
                out[a, s] += p * float(Z[a, t] @ (values - base))
        return np.asarray(out.T)


@dataclass
class _Model:
    """What the entries have set so far."""

    S: _Space
    A: _Space
    obs: _Space
    gamma: float | None = None
    cost: bool = False
    start: FloatArray | None = None
    T: dict[tuple[int, int], dict[int, float]] = field(default_factory=dict)
    T_line: dict[tuple[int, int], int] = field(default_factory=dict)
    Z: FloatArray | None = None
    Z_line: dict[tuple[int, int], int] = field(default_factory=dict)
    R: _Rewards | None = None


def read_pomdp(path: str | Path) -> FinitePOMDP:
    """Read a ``.pomdp`` file (never executes anything from it).

    Raises:
        ValueError: For a malformed file: one line naming the file, the line number and what was
            expected; or a row whose sum is not 1, naming the row, its sum and its line.
    """
    from bellkit._files import read_text

    return parse_pomdp(read_text(path, ".pomdp file"), str(path))


def parse_pomdp(text: str, where: str = "<pomdp>") -> FinitePOMDP:
    """The model a ``.pomdp`` text describes (see the module's grammar); ``where`` names it in errors."""
    toks = _Tokens(text, where)
    m = _Model(_Space("state"), _Space("action"), _Space("observation"))
    while (tok := toks.peek()) is not None:
        if tok not in _KEYWORDS:
            raise toks.error(f"expected one of {', '.join(sorted(_KEYWORDS))}, got {tok!r}")
        toks.i += 1
        if tok in ("states", "actions", "observations"):
            _space(toks, {"states": m.S, "actions": m.A, "observations": m.obs}[tok])
        elif tok == "discount":
            toks.colon()
            m.gamma = _number(toks, "the discount")
        elif tok == "values":
            toks.colon()
            kind = toks.next("'reward' or 'cost'")
            if kind not in ("reward", "cost"):
                toks.i -= 1
                raise toks.error(f"expected 'reward' or 'cost', got {kind!r}")
            m.cost = kind == "cost"
        elif tok == "start":
            m.start = _start(toks, m.S)
        else:
            _ready(toks, m)
            {"T": _transition, "O": _observation, "R": _reward}[tok](toks, m)
    _ready(toks, m)
    assert m.Z is not None and m.R is not None
    return _build(m, where)


def _space(toks: _Tokens, space: _Space) -> None:
    toks.colon()
    first = toks.next(f"the number or the names of the {space.what}s")
    if re.fullmatch(r"\d+", first):
        space.n = int(first)
        if space.n < 1:
            toks.i -= 1
            raise toks.error(f"the number of {space.what}s must be at least 1, got {first}")
        return
    names = []
    toks.i -= 1
    while (tok := toks.peek()) is not None and tok not in _KEYWORDS and tok != ":":
        if not _NAME.match(tok) or tok in _RESERVED:
            raise toks.error(
                f"{tok!r} is not a {space.what} name (a letter, then letters, digits, _ or -; not a "
                "reserved word)"
            )
        names.append(toks.next("a name"))
    if len(set(names)) != len(names):
        raise toks.error(f"a {space.what} name is listed twice: {names}")
    space.n, space.names = len(names), names


def _number(toks: _Tokens, what: str) -> float:
    tok = toks.next(what)
    if not _is_number(tok):
        toks.i -= 1
        raise toks.error(f"expected {what} (a number), got {tok!r}")
    return float(tok)


def _start(toks: _Tokens, S: _Space) -> FloatArray:
    if S.n == 0:
        raise toks.error("start must come after states:")
    mode = toks.next("':', 'include' or 'exclude'")
    if mode in ("include", "exclude"):
        toks.colon()
        chosen: set[int] = set()
        while (tok := toks.peek()) is not None and tok not in _KEYWORDS:
            chosen.update(S.parse(toks.next("a state"), toks))
        keep = chosen if mode == "include" else set(range(S.n)) - chosen
        if not keep:
            raise toks.error(f"start {mode}: leaves no state to start in")
        b = np.zeros(S.n)
        b[sorted(keep)] = 1.0 / len(keep)
        return b
    if mode != ":":
        toks.i -= 1
        raise toks.error(f"expected ':', 'include' or 'exclude' after start, got {mode!r}")
    tok = toks.peek()
    if tok == "uniform":
        toks.i += 1
        return np.full(S.n, 1.0 / S.n)
    if tok is not None and not _is_number(tok) and tok not in _KEYWORDS:
        b = np.zeros(S.n)
        b[S.parse(toks.next("a state"), toks)[0]] = 1.0
        return b
    values = toks.numbers()
    if len(values) == 1 and S.n > 1 and float(values[0]).is_integer() and int(values[0]) < S.n:
        b = np.zeros(S.n)
        b[int(values[0])] = 1.0
        return b
    if len(values) != S.n:
        raise toks.error(f"start: expected {S.n} probabilities, got {len(values)}")
    return np.array(values)


def _ready(toks: _Tokens, m: _Model) -> None:
    """The sizes are known: allocate what the entries fill (refusing what cannot fit)."""
    if m.Z is not None:
        return
    for space in (m.S, m.A, m.obs):
        if space.n == 0:
            raise toks.error(f"the preamble must declare the {space.what}s before the first entry")
    from bellkit._memory import require_memory

    A, S, n_obs = m.A.n, m.S.n, m.obs.n
    require_memory(
        8 * (A * S * n_obs + 2 * A * S), f"a POMDP of {S:,} states, {A:,} actions, {n_obs:,} observations"
    )
    m.Z = np.zeros((A, S, n_obs))
    m.R = _Rewards(A, S)


def _fields(toks: _Tokens, spaces: list[_Space]) -> list[list[int]]:
    """``x : y : z`` as far as the entry goes: the indices each field names."""
    out = [spaces[0].parse(toks.next(f"an {spaces[0].what}"), toks)]
    for space in spaces[1:]:
        if toks.peek() != ":":
            break
        toks.i += 1
        out.append(space.parse(toks.next(f"a {space.what}"), toks))
    return out


def _keyword(toks: _Tokens, allow: tuple[str, ...]) -> str | None:
    """The next token if it is one of ``allow`` (consumed), else ``None``."""
    tok = toks.peek()
    if tok is not None and tok in allow:
        toks.i += 1
        return tok
    return None


def _numbers(toks: _Tokens, count: int, what: str, allow: tuple[str, ...] = ()) -> list[float]:
    """Exactly ``count`` numbers (the message names the keywords ``allow`` offered instead)."""
    values = toks.numbers()
    if len(values) != count:
        word = f" or {' / '.join(allow)}" if allow else ""
        raise toks.error(f"expected {count} numbers for {what}{word}, got {len(values)}")
    return values


def _probability(toks: _Tokens, value: float) -> float:
    if not 0.0 <= value <= 1.0 + FILE_TOLERANCE:
        raise toks.error(f"a probability must lie in [0, 1], got {value!r}")
    return value


def _transition(toks: _Tokens, m: _Model) -> None:
    line = toks.items[toks.i - 1][1]  # the entry's own line
    toks.colon()
    f = _fields(toks, [m.A, m.S, m.S])
    S = m.S.n
    if len(f) == 3:
        p = _probability(toks, _number(toks, "a probability"))
        for a in f[0]:
            for s in f[1]:
                for t in f[2]:
                    m.T.setdefault((a, s), {})[t] = p
                    m.T_line[(a, s)] = line
        return
    forms = ("uniform", "reset") if len(f) == 2 else ("uniform", "identity")
    keyword = _keyword(toks, forms)
    if keyword is not None:
        rows = {s: _keyword_row(keyword, s, S, m.start) for s in (f[1] if len(f) == 2 else range(S))}
    elif len(f) == 2:
        row = _row(toks, _numbers(toks, S, "a row of T", forms))
        rows = dict.fromkeys(f[1], row)
    else:
        full = _numbers(toks, S * S, "a matrix of T", forms)
        rows = {s: _row(toks, full[s * S : (s + 1) * S]) for s in range(S)}
    for a in f[0]:
        for s, r in rows.items():
            m.T[(a, s)] = dict(r)
            m.T_line[(a, s)] = line


def _keyword_row(keyword: str, s: int, n: int, start: FloatArray | None) -> dict[int, float]:
    """The row a keyword means: ``uniform``, ``identity`` (row ``s``), ``reset`` (the start belief)."""
    if keyword == "uniform":
        return dict.fromkeys(range(n), 1.0 / n)
    if keyword == "identity":
        return {s: 1.0}
    b = start if start is not None else np.full(n, 1.0 / n)
    return {int(t): float(b[t]) for t in np.flatnonzero(b)}


def _row(toks: _Tokens, row: list[float]) -> dict[int, float]:
    for x in row:
        _probability(toks, x)
    return {t: x for t, x in enumerate(row) if x != 0.0}


def _observation(toks: _Tokens, m: _Model) -> None:
    line = toks.items[toks.i - 1][1]  # the entry's own line
    toks.colon()
    f = _fields(toks, [m.A, m.S, m.obs])
    S, n_obs = m.S.n, m.obs.n
    assert m.Z is not None
    if len(f) == 3:
        p = _probability(toks, _number(toks, "a probability"))
        for a in f[0]:
            for t in f[1]:
                m.Z[a, t, f[2]] = p
                m.Z_line[(a, t)] = line
        return
    targets = f[1] if len(f) == 2 else list(range(S))
    count = n_obs if len(f) == 2 else S * n_obs
    uniform = _keyword(toks, ("uniform",)) is not None
    what = "a row of O" if len(f) == 2 else "a matrix of O"
    values = [] if uniform else _numbers(toks, count, what, ("uniform",))
    for a in f[0]:
        for i, t in enumerate(targets):
            if uniform:
                m.Z[a, t] = 1.0 / n_obs
            else:
                chunk = values if len(f) == 2 else values[i * n_obs : (i + 1) * n_obs]
                m.Z[a, t] = [_probability(toks, x) for x in chunk]
            m.Z_line[(a, t)] = line


def _reward(toks: _Tokens, m: _Model) -> None:
    toks.colon()
    f = _fields(toks, [m.A, m.S, m.S, m.obs])
    S, n_obs = m.S.n, m.obs.n
    assert m.R is not None
    if len(f) == 1:
        raise toks.error("R: with only an action is the MDP form; a POMDP's entry names 'a : s'")
    if len(f) == 4:
        value = _number(toks, "a reward")
        for a in f[0]:
            for s in f[1]:
                _set_reward(m, a, s, f[2], f[3], value)
        return
    if len(f) == 3:
        row = _numbers(toks, n_obs, "a row of rewards (one per observation)")
        for a in f[0]:
            for s in f[1]:
                for t in f[2]:
                    for o, v in enumerate(row):
                        m.R.set(a, s, t, o, v, S)
        return
    matrix = _numbers(toks, S * n_obs, "a matrix of rewards (next states x observations)")
    for a in f[0]:
        for s in f[1]:
            for t in range(S):
                for o in range(n_obs):
                    m.R.set(a, s, t, o, matrix[t * n_obs + o], S)


def _set_reward(m: _Model, a: int, s: int, s2: list[int], o: list[int], value: float) -> None:
    assert m.R is not None
    S, n_obs = m.S.n, m.obs.n
    s2_all, o_all = len(s2) == S, len(o) == n_obs
    if s2_all and o_all:
        m.R.set(a, s, None, None, value, S)
    elif s2_all:
        for x in o:
            m.R.set(a, s, None, x, value, S)
    else:
        for t in s2:
            if o_all:
                m.R.set(a, s, t, None, value, S)
            else:
                for x in o:
                    m.R.set(a, s, t, x, value, S)


def _build(m: _Model, where: str) -> FinitePOMDP:
    assert m.Z is not None and m.R is not None
    from bellkit.mdp.builders import DENSE_LIMIT

    if m.gamma is None:
        raise ValueError(f"{where}: the preamble has no 'discount:'")
    S, A = m.S.n, m.A.n
    normalised = 0
    rows, cols, vals = [], [], []
    for a in range(A):
        for s in range(S):
            row = m.T.get((a, s), {})
            total = math.fsum(row.values())
            if abs(total - 1.0) > FILE_TOLERANCE:
                line = m.T_line.get((a, s))
                at = f" (last set on line {line})" if line else " (never set)"
                raise ValueError(
                    f"{where}: T row for action {_name(m.A, a)}, state {_name(m.S, s)} sums to "
                    f"{total!r}{at}; it must sum to 1"
                )
            scale = 1.0 if abs(total - 1.0) <= _EXACT else total
            normalised += scale != 1.0
            for t, p in row.items():
                if p == 0.0:  # an entry set to 0 (after a wildcard's, say) is not stored
                    continue
                rows.append(s * A + a)
                cols.append(t)
                vals.append(p / scale)
    Z = m.Z
    sums = Z.sum(axis=2)
    bad = np.argwhere(np.abs(sums - 1.0) > FILE_TOLERANCE)
    if bad.size:
        a, t = (int(i) for i in bad[0])
        line = m.Z_line.get((a, t))
        at = f" (last set on line {line})" if line else " (never set)"
        raise ValueError(
            f"{where}: O row for action {_name(m.A, a)}, next state {_name(m.S, t)} sums to "
            f"{float(sums[a, t])!r}{at}; it must sum to 1"
        )
    off = np.abs(sums - 1.0) > _EXACT
    normalised += int(np.count_nonzero(off))
    Z = Z / np.where(off, sums, 1.0)[:, :, None]
    start = m.start if m.start is not None else np.full(S, 1.0 / S)
    total = float(start.sum())
    if abs(total - 1.0) > FILE_TOLERANCE:
        raise ValueError(f"{where}: start sums to {total!r}; it must sum to 1")
    if abs(total - 1.0) > _EXACT:
        normalised += 1
        start = start / total
    if normalised:
        warnings.warn(
            f"{where}: {normalised} rows sum to 1 only within {FILE_TOLERANCE:g} (pomdp-solve's "
            "tolerance) and were normalised",
            UserWarning,
            stacklevel=3,
        )
    T_csr = sp.csr_array((vals, (rows, cols)), shape=(S * A, S))
    T: Any = T_csr.toarray().reshape(S, A, S) if S * A * S <= DENSE_LIMIT else T_csr
    R = m.R.expectation(m.T, Z)
    return FinitePOMDP(
        T, Z, -R if m.cost else R, m.gamma, start,
        states=m.S.names, actions=m.A.names, observations=m.obs.names,
    )  # fmt: skip


def _name(space: _Space, i: int) -> str:
    return space.names[i] if space.names is not None else str(i)


def write_pomdp(pomdp: FinitePOMDP, path: str | Path) -> None:
    """Write ``pomdp`` as a ``.pomdp`` file (atomically); :func:`read_pomdp` reads the same model back.

    Labels that are names in the format's sense are written as names, others as counts; numbers
    are written with every digit (``repr``), rewards as their expectation ``R(s, a)``.
    """
    from bellkit._files import atomic_output

    with atomic_output(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        fh.write(pomdp_text(pomdp))


def pomdp_text(pomdp: FinitePOMDP) -> str:
    """The text :func:`write_pomdp` writes."""
    S, A, n_obs = pomdp.n_states, pomdp.n_actions, pomdp.n_observations

    def labels(values: tuple[Any, ...], n: int) -> tuple[str, list[str]]:
        names = [str(x) for x in values]
        ok = all(_NAME.match(x) and x not in _RESERVED for x in names) and len(set(names)) == n
        return (" ".join(names), names) if ok else (str(n), [str(i) for i in range(n)])

    (s_head, sn), (a_head, an), (o_head, _) = (
        labels(pomdp.states, S), labels(pomdp.actions, A), labels(pomdp.observations, n_obs)
    )  # fmt: skip
    num = repr
    lines = [
        "# written by bellkit",
        f"discount: {num(pomdp.gamma)}",
        "values: reward",
        f"states: {s_head}",
        f"actions: {a_head}",
        f"observations: {o_head}",
        "start:",
        " ".join(num(float(x)) for x in pomdp.initial),
        "",
    ]
    for a in range(A):
        Ta = pomdp.transition(a)
        if sp.issparse(Ta):
            Ta = sp.csr_array(Ta, copy=True)  # a copy: the model's own arrays are never changed
            Ta.eliminate_zeros()  # an unset entry is 0: only the others are written
            for s in range(S):
                for k in range(Ta.indptr[s], Ta.indptr[s + 1]):
                    lines.append(f"T: {an[a]} : {sn[s]} : {sn[Ta.indices[k]]} {num(float(Ta.data[k]))}")
        else:
            lines.append(f"T: {an[a]}")
            lines.extend(" ".join(num(float(x)) for x in row) for row in np.asarray(Ta))
        lines.append(f"O: {an[a]}")
        lines.extend(" ".join(num(float(x)) for x in row) for row in pomdp.Z[a])
    for s in range(S):
        for a in range(A):
            r = float(pomdp.R[s, a])
            if r != 0.0:
                lines.append(f"R: {an[a]} : {sn[s]} : * : * {num(r)}")
    return "\n".join(lines) + "\n"
