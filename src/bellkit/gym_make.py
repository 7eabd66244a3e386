"""``gymnasium.make`` for ids and options a user typed: every failure is a ``ValueError`` that names it.

Unknown ids, options the env does not take, a non-boolean given for a boolean option
(``is_slippery=maybe``) and the env's own refusals (``map_name=9x9``) are reported with the id and
the option, instead of Gymnasium's ``NameNotFound`` or a bare ``KeyError: '9x9'``.
"""

from __future__ import annotations

import difflib
import inspect
from typing import Any

__all__ = ["check_env_id", "make_env"]


def check_env_id(env_id: str) -> Any:
    """The registered ``EnvSpec`` of ``env_id``.

    Raises:
        ValueError: For an id Gymnasium does not know, with the closest registered ids.
    """
    import gymnasium as gym

    if not isinstance(env_id, str) or env_id not in gym.registry:
        close = difflib.get_close_matches(str(env_id), list(gym.registry), n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ValueError(f"unknown Gymnasium env id {env_id!r}{hint}")
    return gym.spec(env_id)


def _signature_defaults(spec: Any) -> tuple[dict[str, Any], bool] | None:
    """The keyword defaults of the env's constructor, and whether it takes ``**kwargs``."""
    entry = spec.entry_point
    try:
        if isinstance(entry, str):
            from gymnasium.envs.registration import load_env_creator

            entry = load_env_creator(entry)
        target = entry.__init__ if inspect.isclass(entry) else entry
        params = inspect.signature(target).parameters
    except (ImportError, AttributeError, ValueError, TypeError):  # pragma: no cover - exotic entry points
        return None
    any_kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    defaults = {
        name: p.default
        for name, p in params.items()
        if name != "self" and p.kind not in (inspect.Parameter.VAR_KEYWORD, inspect.Parameter.VAR_POSITIONAL)
    }
    return {**defaults, **dict(spec.kwargs)}, any_kw


def check_env_kwargs(env_id: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Check options against the env's constructor: known names, strict booleans (``1``/``0`` allowed).

    Returns:
        The options, with ``1``/``0`` turned into ``True``/``False`` for boolean options.

    Raises:
        ValueError: Naming the env, the option and what it accepts.
    """
    spec = check_env_id(env_id)
    found = _signature_defaults(spec)
    if found is None:
        return dict(kwargs)
    defaults, any_kw = found
    out = dict(kwargs)
    for key, value in kwargs.items():
        if key not in defaults and key not in ("render_mode", "max_episode_steps", "disable_env_checker"):
            if not any_kw:
                known = ", ".join(sorted(k for k in defaults if not k.startswith("_"))) or "none"
                raise ValueError(f"{env_id} has no option {key!r}; its options: {known}")
            continue
        if isinstance(defaults.get(key), bool) and not isinstance(value, bool):
            if value in (0, 1) and not isinstance(value, float):
                out[key] = bool(value)
            else:
                raise ValueError(f"{env_id} option {key}={value!r}: expected a boolean (true, false, 1 or 0)")
    return out


def make_env(env_id: str, **kwargs: Any) -> Any:
    """``gymnasium.make(env_id, **kwargs)`` with its failures as ``ValueError`` naming id and options.

    Raises:
        ValueError: For an unknown id, an unknown option, a bad boolean, or an option the env rejects.
    """
    import gymnasium as gym

    kwargs = check_env_kwargs(env_id, kwargs)
    try:
        return gym.make(env_id, **kwargs)
    except (gym.error.Error, KeyError, ValueError, TypeError, AssertionError, IndexError) as exc:
        given = ", ".join(f"{k}={v!r}" for k, v in kwargs.items())
        reason = f"{type(exc).__name__}: {exc}" if not isinstance(exc, ValueError) else str(exc)
        raise ValueError(
            f"Gymnasium cannot make {env_id!r}" + (f" with {given}" if given else "") + f" ({reason})"
        ) from None
