"""The optional extras: which extra brings which module, and the one error for a missing one.

``pip install bellkit`` brings the core (numpy, scipy, numba, Gymnasium, rich, matplotlib). The
rest comes in extras (``pyproject.toml``). Code that needs an extra calls :func:`require` (or
:func:`import_extra`); a missing module then raises :class:`MissingExtraError`, whose message names the
extra and the command that installs it. The command line prints that message as its one-line user
error (exit 2), and turns any other ``ModuleNotFoundError`` for a module listed in :data:`EXTRA_OF`
into the same message with :func:`missing_extra`.
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: The extra that installs each optional top-level module (as ``pyproject.toml`` declares them).
EXTRA_OF: dict[str, str] = {
    "jax": "deep",
    "jaxlib": "deep",
    "optax": "deep",
    "equinox": "deep",
    "safetensors": "deep",
    "tensorboardX": "deep",
    "starlette": "view",
    "uvicorn": "view",
    "ray": "ray",
    "sklearn": "datasets",
    "pyarrow": "parquet",
    "pandas": "parquet",
    "minari": "offline",
    "jupytext": "notebooks",
    "nbclient": "notebooks",
    "nbformat": "notebooks",
    "ipykernel": "notebooks",
}


class MissingExtraError(ImportError):
    """An optional extra is not installed; the message says which one and how to install it.

    Attributes:
        extra: The extra's name (``"deep"``).
        what: What needed it (``"bellkit dqn"``, ``"Parquet files"``).
    """

    def __init__(self, extra: str, what: str, missing: str | None = None) -> None:
        self.extra = extra
        self.what = what
        detail = f" ({missing} is not installed)" if missing else ""
        super().__init__(
            f"{what} needs the '{extra}' extra{detail}: pip install 'bellkit[{extra}]'", name=missing
        )


def _root(name: str | None) -> str:
    return (name or "").split(".")[0]


def missing_extra(exc: BaseException, what: str = "this") -> MissingExtraError | None:
    """The :class:`MissingExtraError` that ``exc`` stands for, or ``None`` when it is no missing extra.

    Args:
        exc: Any exception; a ``MissingExtraError`` is returned as it is, a ``ModuleNotFoundError`` for a
            module of :data:`EXTRA_OF` becomes one.
        what: What needed the module, for the message.
    """
    if isinstance(exc, MissingExtraError):
        return exc
    if isinstance(exc, ModuleNotFoundError) and _root(exc.name) in EXTRA_OF:
        name = _root(exc.name)
        return MissingExtraError(EXTRA_OF[name], what, name)
    return None


def import_extra(module: str, what: str) -> ModuleType:
    """Import ``module`` (which an extra brings), or raise :class:`MissingExtraError` naming that extra.

    Args:
        module: A module name whose top-level package is a key of :data:`EXTRA_OF`.
        what: What needs it, for the message (``"Parquet files"``).

    Raises:
        MissingExtraError: When the module, or a module it needs from the same extra, is not installed.
        KeyError: When ``module`` belongs to no extra (a bug in the caller).
    """
    extra = EXTRA_OF[_root(module)]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if _root(exc.name) in EXTRA_OF or _root(exc.name) == _root(module):
            raise MissingExtraError(extra, what, _root(exc.name)) from exc
        raise


def require(what: str, *modules: str) -> None:
    """Import each of ``modules`` (see :func:`import_extra`); the first one missing raises."""
    for module in modules:
        import_extra(module, what)
