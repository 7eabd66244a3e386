"""One grammar for every text spec: ``NAME`` or ``NAME:ARG:ARG...``, ``K=V,...`` and typed options.

The command line, sweep files and the API's text arguments all go through this module:

- :class:`Registry` maps a spec's name to a :class:`Form` (its typed parameters and a constructor),
  e.g. ``linear:1:0.05:50000``, ``count:0.6``, ``ucb:2``, ``random:100x4x10``. Unknown names, extra
  or missing arguments and values of the wrong type raise ``ValueError`` naming the spec and the
  allowed form; the constructor's own range checks (the same ones the API applies to objects and
  numbers) are reported the same way.
- :func:`parse_kwargs` reads ``map_name=8x8,is_slippery=false`` with strict booleans.
- :func:`check_options` checks a mapping of options (a sweep's ``[fixed]`` and ``[grid]`` values)
  against a table of :class:`Param`.

Numbers are checked by :func:`check_number`, which every constructor uses too, so that a value out of
range gives the same message whether it came from text, a sweep file or Python.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Form",
    "Param",
    "Registry",
    "check_count",
    "check_number",
    "check_options",
    "parse_bool",
    "parse_kwargs",
    "parse_value",
]

_MISSING: Any = object()


def check_number(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
    finite: bool = False,
    allowed: str | None = None,
) -> Any:
    """Check that ``value`` is a (finite unless a bound is infinite) number in the given range.

    The one number check: configs, entry points, the spec grammar, the CLI and the explorer call
    it (or :func:`check_count`, its integer case), so ``True`` is never a step count and ``nan``
    never a probability anywhere.

    Args:
        name: What the value is, for the message (``epsilon``, ``UCB c``).
        value: The value.
        low: Lower bound, or ``None``.
        high: Upper bound, or ``None``.
        low_open: Whether ``low`` itself is excluded.
        high_open: Whether ``high`` itself is excluded.
        integer: Whether the value must be an integer (``bool`` is never accepted).
        finite: Whether infinities are refused.
        allowed: The allowed form as the message states it (default: from the range, ``>= 1``).

    Returns:
        The value as ``int`` (``integer=True``) or ``float``.

    Raises:
        ValueError: Naming the value and the allowed range, for NaN, a wrong type or a value out of range.
    """
    import numpy as np

    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        kind = allowed or ("an integer" if integer else "a number")
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    if integer:
        if isinstance(value, (float, np.floating)) and not float(value).is_integer():
            raise ValueError(f"{name} must be {allowed or 'an integer'}, got {value!r}")
        out: Any = int(value)
    else:
        out = float(value)
        if math.isnan(out):
            raise ValueError(f"{name} must be {allowed or 'a number'}, got nan")
        if finite and not math.isfinite(out):
            raise ValueError(f"{name} must be {allowed or 'a finite number'}, got {value!r}")
    bad_low = low is not None and (out <= low if low_open else out < low)
    bad_high = high is not None and (out >= high if high_open else out > high)
    if bad_low or bad_high:
        raise ValueError(
            f"{name} must be {allowed or _range_text(low, high, low_open, high_open)}, got {value!r}"
        )
    return out


#: The largest count the compiled drivers and numpy's int64 hold.
_MAX_COUNT = 2**63 - 1


def check_count(name: str, value: Any, low: int = 1, none: bool = False) -> Any:
    """:func:`check_number` for a count: an integer ``>= low`` (``None`` too when ``none``).

    The message names the form: "a positive integer" (``low = 1``), "a non-negative integer"
    (``low = 0``), else "an integer >= low"; "... or None" when ``none``.

    Returns:
        The value as ``int`` (or ``None``).

    Raises:
        ValueError: For a bool, a non-integral number, another type, a value below ``low`` or
            one above ``2**63 - 1``.
    """
    form = {1: "a positive integer", 0: "a non-negative integer"}.get(low, f"an integer >= {low}")
    if none:
        if value is None:
            return None
        form += " or None"
    count = check_number(name, value, low=low, integer=True, allowed=form)
    if count > _MAX_COUNT:
        raise ValueError(f"{name} must be at most 2**63 - 1 (a 64-bit count), got {value!r}")
    return count


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    def num(x: float) -> str:
        return f"{x:g}"

    low = None if low is not None and low == -math.inf else low
    high = None if high is not None and high == math.inf else high

    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{num(low)}, {num(high)}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {num(low)}"
    if high is not None:
        return f"{'<' if high_open else '<='} {num(high)}"
    return "a number"


def parse_bool(text: str) -> bool:
    """``true``/``false``/``1``/``0`` (any case) to a bool.

    Raises:
        ValueError: For anything else (``maybe``, ``yes``).
    """
    lowered = text.strip().lower()
    if lowered in ("true", "1"):
        return True
    if lowered in ("false", "0"):
        return False
    raise ValueError(f"expected a boolean (true, false, 1 or 0), got {text!r}")


def _to_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a number, got {text!r}") from None
    if math.isnan(value):
        raise ValueError(f"expected a number, got {text!r}")
    return value


def _to_int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"expected an integer, got {text!r}") from None


_CONVERTERS: dict[str, Callable[[str], Any]] = {
    "float": _to_float,
    "int": _to_int,
    "bool": parse_bool,
    "str": str,
}


@dataclass(frozen=True)
class Param:
    """One typed parameter of a spec form or an option table.

    Attributes:
        name: Its name, shown in the allowed form (``START``, ``omega``, ``steps``).
        kind: ``"float"``, ``"int"``, ``"bool"``, ``"str"`` or a converter ``str -> value`` (which
            raises ``ValueError`` with its own message).
        default: The value when the argument is omitted; no default means required.
        low: Lower bound for numbers.
        high: Upper bound for numbers.
        low_open: Whether ``low`` is excluded.
        high_open: Whether ``high`` is excluded.
        choices: The allowed values (for strings).
        rest: Takes the rest of the spec, colons included (for nested specs such as ``softmax:linear:..``).
        finite: Whether infinities are refused (the default: a parameter is a finite number unless
            it says otherwise; a converter handles ``inf`` itself).
    """

    name: str
    kind: str | Callable[[str], Any] = "float"
    default: Any = _MISSING
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[Any, ...] | None = None
    rest: bool = False
    finite: bool = True

    @property
    def required(self) -> bool:
        """Whether the argument must be given."""
        return self.default is _MISSING

    def convert(self, value: Any) -> Any:
        """Convert a text argument (or check a typed one, from TOML or Python) and check its range.

        Raises:
            ValueError: With the reason (the caller adds which spec it was).
        """
        kind = self.kind
        if isinstance(value, str) and not (kind == "str" and self.choices is None):
            converter = _CONVERTERS[kind] if isinstance(kind, str) else kind
            try:
                value = converter(value)
            except ValueError as exc:
                if not isinstance(kind, str):
                    raise  # a nested spec says what is wrong itself
                raise ValueError(f"{self.name}: {exc}") from None
        if kind in ("float", "int"):
            value = check_number(
                self.name,
                value,
                low=self.low,
                high=self.high,
                low_open=self.low_open,
                high_open=self.high_open,
                integer=kind == "int",
                finite=self.finite,
            )
        elif kind == "bool" and not isinstance(value, bool):
            raise ValueError(f"{self.name} must be a boolean (true, false, 1 or 0), got {value!r}")
        if self.choices is not None and value not in self.choices:
            allowed = ", ".join(map(str, self.choices))
            raise ValueError(f"{self.name} must be one of {allowed}, got {value!r}")
        return value

    def usage(self) -> str:
        """How the parameter reads in a form (``START``, ``[OMEGA]``)."""
        text = self.name.upper() if self.choices is None else "|".join(map(str, self.choices))
        return text if self.required else f"[{text}]"


@dataclass(frozen=True)
class Form:
    """One named form of a spec: ``name:P1:P2`` with a constructor ``build(*values)``.

    Attributes:
        name: The head of the spec (``linear``); ``""`` is the bare-number form (``0.1``).
        params: The parameters, in order.
        build: Called with the converted values; its ``ValueError`` is reported with the spec.
        aliases: Other heads for the same form (``exponential`` for ``exp``).
        note: A short condition shown after the form (``0 <= E <= 1``).
    """

    name: str
    params: tuple[Param, ...]
    build: Callable[..., Any]
    aliases: tuple[str, ...] = ()
    note: str = ""

    def usage(self) -> str:
        """The form as the user writes it (``linear:START:END:STEPS``)."""
        parts = [p.usage() for p in self.params]
        head = [self.name] if self.name else []
        text = ":".join(head + parts)
        return f"{text} ({self.note})" if self.note else text


@dataclass(frozen=True)
class Registry:
    """The forms of one kind of spec (``schedule``, ``bandit policy``, ...), parsed by :meth:`parse`.

    Attributes:
        what: What a spec of this registry describes, for messages.
        forms: The forms; at most one with an empty name (a bare number or value).
    """

    what: str
    forms: tuple[Form, ...] = field(default_factory=tuple)

    def allowed(self) -> str:
        """Every form, for messages and ``--help``."""
        return ", ".join(f.usage() for f in self.forms)

    def _find(self, head: str) -> Form | None:
        for form in self.forms:
            if form.name and (head == form.name or head in form.aliases):
                return form
        return None

    def parse(self, text: Any) -> Any:
        """The object a spec describes.

        Raises:
            ValueError: Naming the spec and the allowed forms, for an unknown name, an extra or missing
                argument, a wrong type or a value out of range.
        """
        if not isinstance(text, str):
            raise ValueError(f"a {self.what} spec must be text, got {text!r}; use {self.allowed()}")
        spec = text.strip()
        head, *args = spec.split(":")
        form = self._find(head)
        if form is None:
            bare = next((f for f in self.forms if not f.name), None)
            if bare is None or not spec:
                raise ValueError(f"unknown {self.what} {spec!r}; use {self.allowed()}")
            form = bare
            try:
                values = [bare.params[0].convert(spec)]
            except ValueError as exc:
                nested = not isinstance(bare.params[0].kind, str)
                if nested and not str(exc).startswith("unknown"):
                    raise  # a known form of the nested spec, with its own message
                raise ValueError(f"unknown {self.what} {spec!r}; use {self.allowed()}") from None
        else:
            values = self._arguments(spec, form, args)
        try:
            return form.build(*values)
        except ValueError as exc:
            raise ValueError(f"invalid {self.what} {spec!r}: {exc}; use {form.usage()}") from None

    def _arguments(self, spec: str, form: Form, args: list[str]) -> list[Any]:
        params = form.params
        if params and params[-1].rest and len(args) > len(params):
            args = [*args[: len(params) - 1], ":".join(args[len(params) - 1 :])]
        if len(args) > len(params):
            extra = ":".join(args[len(params) :])
            raise ValueError(
                f"invalid {self.what} {spec!r}: unexpected argument {extra!r}; use {form.usage()}"
            )
        values = []
        for i, param in enumerate(params):
            if i >= len(args) or args[i] == "":
                if param.required:
                    raise ValueError(
                        f"invalid {self.what} {spec!r}: missing {param.name.upper()}; use {form.usage()}"
                    )
                values.append(param.default)
                continue
            try:
                values.append(param.convert(args[i]))
            except ValueError as exc:
                raise ValueError(f"invalid {self.what} {spec!r}: {exc}; use {form.usage()}") from None
        return values


def parse_value(text: str) -> Any:
    """A ``K=V`` value: ``true``/``false`` as bools, ``none``, integers, floats, else the text."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered == "none":
        return None
    for kind in (int, float):
        with contextlib.suppress(ValueError):
            return kind(text)
    return text.strip()


def parse_kwargs(text: str, what: str = "option") -> dict[str, Any]:
    """Parse ``"map_name=8x8,is_slippery=false"`` into keyword arguments (bools, ints, floats, str).

    Raises:
        ValueError: For an item without ``=``, an empty key or a key given twice.
    """
    out: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        key, sep, value = (x.strip() for x in item.partition("="))
        if not sep or not key:
            raise ValueError(f"expected KEY=VALUE in {text!r}, got {item!r}")
        if key in out:
            raise ValueError(f"{what} {key!r} given twice in {text!r}")
        out[key] = parse_value(value)
    return out


def check_options(
    options: Mapping[str, Any], table: Mapping[str, Param | Registry], what: str
) -> dict[str, Any]:
    """Check and convert a mapping of options against ``table`` (unknown names are refused).

    A :class:`Param` converts text or checks a typed value (TOML's, Python's); a :class:`Registry`
    parses its value as a spec (numbers are read as their text).

    Returns:
        ``{name: converted value}`` for the options given (defaults are filled in for params).

    Raises:
        ValueError: Naming the option, its value and the allowed form.
    """
    unknown = sorted(set(options) - set(table))
    if unknown:
        raise ValueError(f"unknown {what} option(s) {', '.join(unknown)}; known: {', '.join(sorted(table))}")
    out: dict[str, Any] = {}
    for name, rule in table.items():
        if isinstance(rule, Registry):
            if name in options:
                value = options[name]
                out[name] = rule.parse(value if isinstance(value, str) else _spec_text(value))
            continue
        if name not in options:
            if not rule.required:
                out[name] = rule.default
            continue
        try:
            out[name] = rule.convert(options[name])
        except ValueError as exc:
            raise ValueError(f"{what} option {name}={options[name]!r}: {exc}") from None
    return out


def _spec_text(value: Any) -> str:
    if isinstance(value, (bool, Sequence)):
        raise ValueError(f"expected a number or a spec string, got {value!r}")
    return repr(value) if isinstance(value, float) else str(value)
