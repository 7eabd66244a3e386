"""Ctrl-C is seen at once, even while compiled code runs.

Python delivers SIGINT only between bytecodes of the main thread, so a long numba kernel or XLA
computation called from the main thread holds Ctrl-C until it returns, minutes later. The compiled
drivers call :func:`interruptible` instead: the work runs in a helper thread (the kernels release
the GIL) while the main thread waits in short joins, where ``KeyboardInterrupt`` is raised at once.
The abandoned helper keeps running until the process exits; :func:`abandoned` says whether one is
still alive, and the command line then ends with ``os._exit`` (after flushing its output) instead of
waiting for it or tearing down XLA under it.

A ``KeyboardInterrupt`` raised inside a callback that swallows it (JAX's garbage-collection hook
prints "Exception ignored" and goes on) would lose the Ctrl-C. :func:`install` (the command line
calls it) records every SIGINT as well, so the next wait in :func:`interruptible`, and the command
line when the work returns, still stop: :func:`requested` says so.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["abandoned", "handled", "install", "interruptible", "keep", "kept", "requested"]

T = TypeVar("T")

_PREFIX = "bellkit-compiled:"
#: Seconds between the main thread's looks at the signal flag while it waits.
POLL_S = 0.05
_requested = threading.Event()
_running: set[threading.Event] = set()  # one per helper thread still working
_kept: dict[str, str] = {}  # what an interrupted command leaves behind, by who left it


def _on_sigint(signum: int, frame: object) -> None:
    _requested.set()
    raise KeyboardInterrupt


def _quiet_swallowed(hook: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def unraisable(info: Any) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt) and _requested.is_set():
            return  # a callback swallowed a Ctrl-C (JAX's gc hook): recorded, no traceback on stderr
        hook(info)

    return unraisable


def install() -> None:
    """Record every Ctrl-C (then raise ``KeyboardInterrupt`` as Python does); main thread only.

    A Ctrl-C that a callback swallows is then neither lost nor printed as "Exception ignored".
    """
    in_main = threading.current_thread() is threading.main_thread()
    if in_main and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = _quiet_swallowed(sys.unraisablehook)


def handled() -> None:
    """Say that the Ctrl-C so far was the command's own way to stop (``bellkit view``), not an interrupt.

    What earlier work :func:`keep` recorded is forgotten too: each command starts with nothing kept.
    """
    _requested.clear()
    _kept.clear()


def keep(key: str, note: str) -> None:
    """Record what is safe on disk should the run be interrupted now (the latest note per ``key``).

    The command line prints the notes after "interrupted": a sweep's committed runs, a DQN
    checkpoint's step, each with how to go on from it.
    """
    _kept[key] = note


def kept() -> list[str]:
    """The notes :func:`keep` recorded since the command began."""
    return list(_kept.values())


def requested() -> bool:
    """Whether a Ctrl-C came since :func:`install` (even one that a library swallowed)."""
    return _requested.is_set()


def interruptible(what: str, work: Callable[..., T], *args: Any) -> T:
    """``work(*args)``, run so that Ctrl-C interrupts the wait for it at once.

    Off the main thread (a worker, a test's thread) it is called directly: only the main thread
    receives signals.

    Args:
        what: What runs, for the helper thread's name.
        work: The compiled call (a numba kernel; a jitted JAX function with its results fetched).
        *args: Its arguments.

    Raises:
        KeyboardInterrupt: On Ctrl-C while ``work`` runs (``work`` is abandoned, not stopped).
        BaseException: Whatever ``work`` raised.
    """
    if threading.current_thread() is not threading.main_thread():
        return work(*args)
    box: dict[str, object] = {}
    done = threading.Event()  # not Thread.is_alive: a join interrupted by Ctrl-C marks it stopped

    def target() -> None:
        try:
            box["value"] = work(*args)
        except BaseException as exc:  # handed to the waiting thread
            box["error"] = exc
        finally:
            done.set()
            _running.discard(done)

    _running.add(done)
    threading.Thread(target=target, name=_PREFIX + what, daemon=True).start()
    while not done.wait(POLL_S):
        if _requested.is_set():
            raise KeyboardInterrupt  # a Ctrl-C that something swallowed on its way
    if "error" in box:
        raise box["error"]  # type: ignore[misc]
    return box["value"]  # type: ignore[return-value]


def abandoned() -> bool:
    """Whether compiled work abandoned by Ctrl-C is still running in a helper thread."""
    return bool(_running)
