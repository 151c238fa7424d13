"""Atomic file writes: a temporary file in the same folder, then a rename.

A crash or a Ctrl-C never leaves a half-written file under the final name,
and an existing file is only replaced once its successor is complete.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "write_bytes_atomic", "write_text_atomic"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success rename it onto `path`.

    The caller writes the whole file to the yielded path (with any library:
    h5py, numpy, open()). On an exception the temporary file is removed and
    `path` is left as it was.

    Parameters
    ----------
    path : str or os.PathLike
        Final path of the file; its folder is created if missing and the
        temporary file (``.<name>.<random>.part``) is made in it.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".part", dir=final.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp_path, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Final path of the file (replaced only once `data` is all written).
    data : bytes
        The whole content of the file.
    """
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Final path of the file (replaced only once `text` is all written).
    text : str
        The whole content of the file, encoded as UTF-8.
    """
    write_bytes_atomic(path, text.encode("utf-8"))
