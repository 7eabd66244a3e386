"""Writing a file never destroys what was there: devices, FIFOs, symlinks, modes, SIGTERM mid-save."""

from __future__ import annotations

import os
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from bellkit._files import atomic_output, check_output
from bellkit.cli.main import main

NULL, FULL = os.makedev(1, 3), os.makedev(1, 7)  # Linux's /dev/null and /dev/full


def _device(folder: Path, name: str, number: int) -> Path:
    """A real character device node in ``folder`` (mknod needs root; else the system's own node)."""
    node = folder / name
    try:
        os.mknod(node, 0o666 | stat.S_IFCHR, number)
    except PermissionError:
        return Path("/dev/null" if number == NULL else "/dev/full")
    return node


def _solve(out: Path, capsys) -> tuple[int, str]:
    code = main(["solve", "robot-line", "--out", str(out)])
    return code, capsys.readouterr().err


def test_a_character_device_is_written_through_never_replaced(tmp_path, capsys):
    null = _device(tmp_path, "null", NULL)
    code, _ = _solve(null, capsys)
    assert code == 0 and stat.S_ISCHR(null.stat().st_mode) and null.stat().st_rdev == NULL
    full = _device(tmp_path, "full", FULL)
    code, err = _solve(full, capsys)
    assert code == 2 and "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert stat.S_ISCHR(full.stat().st_mode) and full.stat().st_rdev == FULL
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({"null", "full"} & {null.name, full.name})


def test_a_fifo_is_written_through_to_its_reader_and_refused_without_one(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    code, err = _solve(fifo, capsys)
    assert code == 2 and "FIFO that no process is reading" in err
    got: list[bytes] = []

    def read() -> None:
        with open(fifo, "rb") as f:  # blocks in open until the writer comes; it counts as a reader
            got.append(f.read())

    reader = threading.Thread(target=read)
    reader.start()
    time.sleep(0.5)
    code, _ = _solve(fifo, capsys)
    reader.join(10)
    data = b"".join(got)
    assert code == 0 and data[:2] == b"PK" and len(data) > 100  # the whole .npz came through
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["pipe"]  # no temporary file left


def test_a_symlink_is_followed_and_stays_a_link(tmp_path, capsys):
    target = tmp_path / "real" / "solution.npz"
    target.parent.mkdir()
    target.write_bytes(b"old")
    link = tmp_path / "link.npz"
    link.symlink_to(target)
    code, _ = _solve(link, capsys)
    assert code == 0 and link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes()[:2] == b"PK"
    dangling = tmp_path / "dangling.npz"
    dangling.symlink_to(tmp_path / "real" / "new.npz")
    code, _ = _solve(dangling, capsys)
    assert code == 0 and dangling.is_symlink() and (tmp_path / "real" / "new.npz").read_bytes()[:2] == b"PK"
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == ["new.npz", "solution.npz"]


def test_other_special_files_are_refused_naming_what_they_are(tmp_path, capsys):
    sock_path = tmp_path / "s.sock"
    server = socket.socket(socket.AF_UNIX)
    server.bind(str(sock_path))
    try:
        code, err = _solve(sock_path, capsys)
        assert code == 2 and "is a socket; outputs are regular files, character devices or FIFOs" in err
        assert stat.S_ISSOCK(sock_path.stat().st_mode)
        with pytest.raises(ValueError, match="is a socket"):
            atomic_output(sock_path).__enter__()  # refused before a temporary file exists
    finally:
        server.close()
    with pytest.raises(ValueError, match="is a directory"):
        check_output(str(tmp_path), "--out")


def _mode_after_write(path: Path, umask: int) -> int:
    script = textwrap.dedent(
        f"""
        import os
        os.umask({umask})
        from bellkit._files import atomic_output
        with atomic_output({str(path)!r}) as tmp:
            tmp.write_text("new")
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True)
    return stat.S_IMODE(path.stat().st_mode)


def test_new_files_respect_the_umask_and_overwritten_files_keep_their_mode(tmp_path):
    assert _mode_after_write(tmp_path / "a.txt", 0o022) == 0o644
    assert _mode_after_write(tmp_path / "b.txt", 0o077) == 0o600
    kept = tmp_path / "c.txt"
    kept.write_text("old")
    kept.chmod(0o640)
    assert _mode_after_write(kept, 0o022) == 0o640 and kept.read_text() == "new"


def test_sigterm_during_a_save_leaves_the_old_file_and_no_temporary_file(tmp_path):
    out = tmp_path / "out.npz"
    out.write_bytes(b"previous")
    script = textwrap.dedent(
        f"""
        import sys, time
        from bellkit._files import atomic_output
        with atomic_output({str(out)!r}) as tmp:
            tmp.write_bytes(b"half")
            print("saving", flush=True)
            time.sleep(60)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "saving"
    assert len(list(tmp_path.iterdir())) == 2  # the temporary file exists while saving
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(20) == 128 + signal.SIGTERM
    assert [p.name for p in tmp_path.iterdir()] == ["out.npz"] and out.read_bytes() == b"previous"


def test_a_killed_collect_leaves_no_temporary_file(tmp_path):
    """A real command: SIGTERM while ``bellkit collect`` runs (collecting or saving) leaves nothing behind."""
    out = tmp_path / "t.npz"
    for delay in (1.0, 2.5):
        proc = subprocess.Popen(
            [sys.executable, "-m", "bellkit", "collect", "robot-line", "--steps", "200000", "--out", str(out)],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
        assert [p.name for p in tmp_path.iterdir() if p.name != "t.npz"] == []


def test_dev_stdout_reaches_the_pipe_it_names():
    """``/dev/stdout`` links to ``/proc/self/fd/1``, whose target (``pipe:[N]``) is no path: it is opened, not resolved."""
    script = "from bellkit._files import atomic_output\nwith atomic_output('/dev/stdout') as tmp:\n    tmp.write_bytes(b'hello')\n"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60)
    assert out.returncode == 0 and out.stdout == b"hello", out.stderr
