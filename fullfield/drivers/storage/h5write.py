"""HDF5 files written atomically, and safely when the disk fills up.

HDF5 does not survive a write error well: a full disk while h5py writes or closes a file
has ended in a segmentation fault here (each failed write logged from a finaliser, then the
crash), so the records being saved were lost with the process. `atomic_h5` therefore
builds files up to `IN_MEMORY_LIMIT` in memory and writes their bytes with plain file
I/O, where a full disk is an ordinary `OSError` (a `StorageError`, one line). A larger file
(a session with its frames copied in) is written on the disk after checking that the free
space holds it with a margin; the race with other writers is left, and said.
"""
from __future__ import annotations

import contextlib
import errno
import io
import os
import shutil
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fullfield.drivers.storage.atomic import atomic_path, write_bytes_atomic
from fullfield.drivers.storage.disk_array import DiskArray
from fullfield.drivers.errors import StorageError

__all__ = ["IN_MEMORY_LIMIT", "atomic_h5", "check_free_space", "holds_records", "tree_nbytes"]

#: Files expected below this size (bytes) are built in memory, then written in one go.
IN_MEMORY_LIMIT = 256 << 20
#: Room kept free beyond a large file's expected size when writing it on the disk, bytes.
_MARGIN = 64 << 20


@contextlib.contextmanager
def atomic_h5(path: str | os.PathLike, expected_bytes: int = 0, on_disk: bool = False) -> Iterator[h5py.File]:
    """Yield a new, empty HDF5 file for `path`; once the block ends, it replaces `path` whole.

    Parameters
    ----------
    path : str or os.PathLike
        The final file name; nothing is there until the file is complete.
    expected_bytes : int
        About how large the file will be (its arrays' bytes, `tree_nbytes`): below
        `IN_MEMORY_LIMIT` it is built in memory, else on the disk once the free space is
        checked.
    on_disk : bool
        Build it on the disk whatever its size (a tree holding records kept on disk,
        `holds_records`: they are there not to be held in memory).

    Yields
    ------
    h5py.File
        The new file, open for writing (in memory or a temporary file beside `path`).

    Raises
    ------
    StorageError
        When the disk refuses the file (full, read-only, no permission) or, for a large
        file, holds less free space than it needs; the final file is then untouched.
    """
    final = Path(path)
    if expected_bytes < IN_MEMORY_LIMIT and not on_disk:
        buffer = io.BytesIO()
        with h5py.File(buffer, "w") as h5:
            yield h5
        write_bytes_atomic(final, buffer.getbuffer())
        return
    check_free_space(final, expected_bytes)
    with atomic_path(final) as tmp:
        with h5py.File(tmp, "w") as h5:
            yield h5


def holds_records(tree: Any) -> bool:
    """Whether a tree of mappings holds a `drivers.storage.disk_array.DiskArray` anywhere.

    Parameters
    ----------
    tree : mapping or value
        As `drivers.session.write_tree` stores it.

    Returns
    -------
    bool
        True when `tree` is a `DiskArray` or a nested mapping value is one.
    """
    if isinstance(tree, Mapping):
        return any(holds_records(v) for v in tree.values())
    return isinstance(tree, DiskArray)


def tree_nbytes(tree: Any) -> int:
    """The bytes of the arrays in a tree of mappings, arrays and scalars (what it costs on disk, about).

    Parameters
    ----------
    tree : mapping, array-like or scalar
        As `drivers.session.write_tree` stores it.

    Returns
    -------
    int
        Sum of the arrays' ``nbytes`` (in mappings, lists and tuples), plus 16 per other value.
    """
    if isinstance(tree, Mapping):
        return sum(tree_nbytes(v) for v in tree.values())
    if isinstance(tree, (np.ndarray, DiskArray)):
        return int(tree.nbytes)
    if isinstance(tree, (list, tuple)):
        return sum(tree_nbytes(v) for v in tree)
    return 16


def check_free_space(final: Path, expected_bytes: int) -> None:
    """Refuse, before anything is written, a file of `expected_bytes` that its disk has no room for.

    HDF5 writing in place on a disk that fills can crash the process; this check keeps that
    case to the disk filling from elsewhere meanwhile.

    Parameters
    ----------
    final : pathlib.Path
        The file to be written (its folder, or the nearest existing one above, is probed).
    expected_bytes : int
        About how large it will be.

    Raises
    ------
    StorageError
        With less free space than `expected_bytes` and a margin, or when it cannot be probed.
    """
    folder = final.parent
    probe = folder
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    try:
        free = shutil.disk_usage(probe).free
    except OSError as exc:
        raise StorageError.of(exc, folder, "check the free space") from exc
    if free < expected_bytes + _MARGIN:
        raise StorageError.of(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), final,
                              f"write the file of {expected_bytes / 1e6:.0f} MB ({free / 1e6:.0f} MB free)")
