"""Writing a file without destroying what was there: the one place every bellkit output goes through.

:func:`atomic_output` decides by what the path names now:

- a regular file, or a new name: written to a temporary file in the same folder and renamed onto
  the path only when complete (an overwritten file keeps its mode; a new one gets ``0o666`` less
  the umask, as ``open`` would give it);
- a symlink: followed, so its target is written (by these same rules) and the link stays a link;
- a character device (``/dev/null``, a terminal) or a FIFO: written through, never replaced; a FIFO
  must already have a reader;
- anything else (a directory, a socket, a block device): refused, naming what it is.

While a temporary file exists, SIGTERM (where nothing else handles it) raises :class:`SystemExit`,
so the temporary file is removed before the process ends; a killed save leaves the previous file
intact and nothing beside it.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_output", "check_input", "check_output", "describe", "read_text", "staged_folder"]


def describe(mode: int) -> str:
    """What kind of file ``mode`` (an ``st_mode``) is, in words."""
    kinds = (
        (stat.S_ISREG, "regular file"),
        (stat.S_ISDIR, "directory"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
        (stat.S_ISFIFO, "FIFO"),
        (stat.S_ISSOCK, "socket"),
    )
    return next((name for test, name in kinds if test(mode)), "special file")


def _umask() -> int:
    """The process's umask (read from /proc where possible, which changes nothing)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)  # elsewhere: read it by setting it, and put it back at once
    os.umask(mask)
    return mask


def _resolve(path: Path) -> tuple[Path, os.stat_result | None]:
    """The file ``path`` names after following symlinks, and its status (``None`` if it does not exist).

    A special file is named by ``path`` itself: ``/dev/stdout`` is a link to ``/proc/self/fd/1``,
    whose target (``pipe:[1234]``) is no path, but opening the link reaches the pipe.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    if st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode)):
        return path, st
    real = Path(os.path.realpath(path))
    try:
        return real, os.stat(real)
    except FileNotFoundError:
        return real, None


def check_input(path: str | os.PathLike[str], what: str = "file") -> Path:
    """The one check before bellkit reads a file: ``path`` must name a readable regular file.

    A FIFO or a character device (``/dev/zero``, a terminal) would block or never end, so it is
    refused before it is opened, as are directories, sockets and block devices; symlinks are
    followed. Every loader (models, transitions, bandit logs, policies, Q-tables, checkpoints,
    sweep files) starts here, so each such error names the file.

    Args:
        path: The file to read.
        what: What the file should be, for the messages (``"model file"``, ``"sweep file"``).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        FileNotFoundError: If nothing is there (``"<path>: no such <what>"``).
        ValueError: If it is not a regular file, naming what it is.
        PermissionError: If it cannot be read.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):  # NotADirectoryError: a/b where a is a file
        raise FileNotFoundError(errno.ENOENT, f"no such {what}", str(p)) from None
    if not stat.S_ISREG(st.st_mode):
        kind = describe(st.st_mode)
        raise ValueError(f"{p} is a {kind}, not a {what}; bellkit reads only regular files")
    if not os.access(p, os.R_OK):
        raise PermissionError(errno.EACCES, "not readable (permission denied)", str(p))
    return p


def read_text(path: str | os.PathLike[str], what: str = "file") -> str:
    """The UTF-8 text of ``path`` after :func:`check_input`; undecodable bytes are an error naming it.

    Raises:
        FileNotFoundError, PermissionError: As :func:`check_input`.
        ValueError: If it is not a regular file or not UTF-8 text.
    """
    p = check_input(path, what)
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{p}: not a {what} (not UTF-8 text: byte {exc.object[exc.start]:#04x} at offset {exc.start})"
        ) from None


def check_output(path: str | os.PathLike[str] | None, what: str) -> None:
    """Check, before any work, that ``path`` can be written as an output.

    Raises:
        ValueError: If it names a directory or a kind of file that is never written (a socket, a block
            device), or a new file in a folder that does not exist or is not writable.
    """
    if path is None:
        return
    real, st = _resolve(Path(path))
    if st is not None:
        kind = describe(st.st_mode)
        if stat.S_ISDIR(st.st_mode):
            raise ValueError(f"{what} {str(path)!r} is a directory; give a file name")
        if stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode):
            if not os.access(real, os.W_OK):
                raise ValueError(f"{what} {str(path)!r}: the {kind} {str(real)!r} is not writable")
            return
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(
                f"{what} {str(path)!r} is a {kind}; outputs are regular files, character devices or FIFOs"
            )
    parent = real.parent
    if not parent.is_dir():
        raise ValueError(f"{what} {str(path)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{what} {str(path)!r}: folder {str(parent)!r} is not writable")
    if st is not None and not os.access(real, os.W_OK):
        raise ValueError(f"{what} {str(path)!r}: the file {str(real)!r} is not writable")


@contextlib.contextmanager
def _sigterm_exits() -> Iterator[None]:
    """While the block runs, SIGTERM raises SystemExit(143) (main thread, default handler only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    if previous != signal.SIG_DFL:
        yield  # the program handles SIGTERM itself
        return

    def terminate(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _write_through(tmp: Path, target: Path, kind: str) -> None:
    """Copy ``tmp`` into the existing character device or FIFO ``target``."""
    try:
        fd = os.open(target, os.O_WRONLY | os.O_NONBLOCK)  # a FIFO without a reader fails, never hangs
    except OSError as exc:
        if exc.errno == errno.ENXIO:
            raise ValueError(f"{str(target)!r} is a FIFO that no process is reading") from None
        raise
    os.set_blocking(fd, True)
    try:
        with os.fdopen(fd, "wb") as dst, tmp.open("rb") as src:
            shutil.copyfileobj(src, dst)
    except OSError as exc:  # /dev/full: ENOSPC; a FIFO whose reader left: EPIPE
        raise OSError(exc.errno, f"{exc.strerror} (writing to the {kind})", str(target)) from None


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path to write to (with ``path``'s suffix); put in place of ``path`` if the block succeeds.

    See the module docstring for what happens to each kind of file. On an error (or SIGTERM) the
    temporary file is removed and ``path`` is left as it was.

    Raises:
        ValueError: If ``path`` names a directory, a socket or a block device.
    """
    given = Path(path)
    real, st = _resolve(given)
    through = st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode))
    if st is not None and not through and not stat.S_ISREG(st.st_mode):
        kind = describe(st.st_mode)
        if stat.S_ISDIR(st.st_mode):
            raise ValueError(f"{str(given)!r} is a directory; give a file name")
        raise ValueError(f"{str(given)!r} is a {kind}; outputs are regular files, character devices or FIFOs")
    with _sigterm_exits():
        folder = None if through else (real.parent if str(real.parent) else Path("."))
        fd, tmp_name = tempfile.mkstemp(prefix=f".{real.name}.", suffix=f".tmp{given.suffix}", dir=folder)
        tmp = Path(tmp_name)
        try:
            try:
                if st is not None and not through:  # an overwritten file keeps its mode and owner
                    os.fchmod(fd, stat.S_IMODE(st.st_mode))
                    if os.geteuid() == 0:
                        os.fchown(fd, st.st_uid, st.st_gid)
                else:
                    os.fchmod(fd, 0o666 & ~_umask())
            finally:
                os.close(fd)
            yield tmp
            if through:
                assert st is not None
                _write_through(tmp, real, describe(st.st_mode))
            else:
                with tmp.open("rb") as f:
                    os.fsync(f.fileno())
                os.replace(tmp, real)
        finally:
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def staged_folder(beside: str | os.PathLike[str]) -> Iterator[Path]:
    """A new private folder next to ``beside``, for an output of several files; always removed after.

    The block writes the whole output there and moves it into place (``os.rename``, atomic on one
    file system) as its last step, so a reader never sees half of it. On an error, or SIGTERM, the
    folder and everything in it are removed and nothing is moved.
    """
    target = Path(beside)
    target.parent.mkdir(parents=True, exist_ok=True)
    with _sigterm_exits():
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
        try:
            yield stage
        finally:
            shutil.rmtree(stage, ignore_errors=True)
