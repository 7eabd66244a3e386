"""Safe ``.npz`` reading: no pickle, a clear error for anything malformed."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np


def read_npz(path: str | Path, fmt: str | tuple[str, ...], version: int) -> dict[str, np.ndarray]:
    """Read every array of a bellkit ``.npz`` file, refusing pickled objects.

    Args:
        path: The file.
        fmt: The expected value of the file's ``format`` field (or the accepted values).
        version: The newest format version this reader understands.

    Returns:
        The arrays by name.

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: If it is not an ``.npz`` archive, holds object arrays, or is not of ``fmt``.
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such file: {p}")
    if p.is_dir():
        raise ValueError(f"{p} is a directory, not an .npz file")
    if not zipfile.is_zipfile(p):
        raise ValueError(f"{p}: not a valid .npz file (not a zip archive)")
    try:
        with np.load(p, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"{p}: not a valid .npz file ({exc})") from None
    except ValueError as exc:  # object arrays need pickle, which we refuse
        raise ValueError(
            f"{p}: refused to load ({exc}); bellkit files never contain pickled objects"
        ) from None
    found = str(data["format"]) if "format" in data else None
    wanted = (fmt,) if isinstance(fmt, str) else fmt
    if found not in wanted:
        raise ValueError(f"{p}: not a {' or '.join(wanted)} file (format field is {found!r})")
    file_version = int(data.get("version", np.array(0)))
    if file_version > version:
        raise ValueError(f"{p}: written by a newer bellkit (format version {file_version} > {version})")
    return data
