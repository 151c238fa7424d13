"""Memory-mapped, lazily decoded ``.mraw`` frames.

`MrawFrames` maps the file and decodes only what an index asks for: a frame,
a slice or list of frames, and (for a tuple index) only the rows and, for a
column slice, only the columns' bytes, 12-bit packed files included.
Opening a video reads no pixels.

Pages of the file that a read touches count in the process's resident set
until unmapped. So that reading a long video frame by frame keeps a flat
memory profile, pages are handed back to the kernel (``madvise(DONTNEED)``;
the data stay in the page cache) after every `RELEASE_BYTES` of reads.
"""
from __future__ import annotations

import mmap
import operator
import os
import stat
import threading
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron.bitpack import unpack12
from fullfield.drivers.formats.photron.meta import PhotronMeta

__all__ = ["MrawFrames", "RELEASE_BYTES"]

#: Bytes read between two hand-backs of mapped pages to the kernel.
RELEASE_BYTES = 64 << 20


class MrawFrames:
    """The frames of an ``.mraw`` file as a read-only, array-like object.

    Parameters
    ----------
    path : path-like
        The ``.mraw`` file.
    meta : PhotronMeta
        Its header's typed fields (size, bits, effective bits and side).

    Attributes
    ----------
    shape : tuple of int
        ``(n_frames, height, width)``.
    dtype : numpy.dtype
        uint8 for 8-bit files, uint16 for 12- and 16-bit files.

    Notes
    -----
    ``frames[f, r, c]`` is ``frames[f][r, c]`` for every kind of `f`, `r`,
    `c` (int, slice, list or array of ints, boolean mask): the frame index is
    applied first, then numpy indexing of each frame. Every result is a new
    array that owns its memory. Higher-side effective bits are shifted down.

    Raises
    ------
    FormatError
        When the file is missing or its size is not the header's
        frames x width x height x bits / 8.
    """

    def __init__(self, path: str | os.PathLike, meta: PhotronMeta) -> None:
        self.path = Path(path)
        self.meta = meta
        self.shape = (meta.n_frames, meta.height, meta.width)
        self.dtype = np.dtype(np.uint8 if meta.bits == 8 else np.uint16)
        self._lock = threading.Lock()
        self._touched = 0
        try:
            if not stat.S_ISREG(self.path.stat().st_mode):
                raise FormatError(f"{self.path}: not a regular file; an .mraw video is a file on disk")
            self._file = open(self.path, "rb")
        except FileNotFoundError:
            raise FormatError(f"{self.path}: .mraw file not found (header {meta.source})") from None
        except OSError as exc:
            raise FormatError(f"{self.path}: cannot open the .mraw file: {exc.strerror or exc}") from exc
        try:
            self._check_size()
            self._mmap: mmap.mmap | None = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        except BaseException:
            self._file.close()
            raise
        self._raw: np.ndarray | None = self._layout(np.frombuffer(self._mmap, dtype=np.uint8))  # None: closed

    # -- array-like -------------------------------------------------------
    @property
    def ndim(self) -> int:
        """Number of axes: 3 (frame, row, column), as an array's ``ndim``."""
        return 3

    @property
    def size(self) -> int:
        """Number of pixels over all frames, ``n_frames * height * width``, as an array's ``size``."""
        return self.shape[0] * self.shape[1] * self.shape[2]

    def __len__(self) -> int:
        return self.shape[0]

    def __iter__(self):
        for i in range(self.shape[0]):
            yield self[i]

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> np.ndarray:
        out = self[:]
        return out if dtype is None else out.astype(dtype, copy=False)

    def __repr__(self) -> str:
        state = "closed" if self.closed else f"{self.meta.bits}-bit"
        return f"MrawFrames({str(self.path)!r}, shape={self.shape}, dtype={self.dtype}, {state})"

    def __reduce__(self):
        # Re-open by path in the receiving process (or thread pool) instead of
        # pickling the mapping.
        return (type(self), (str(self.path), self.meta))

    @property
    def closed(self) -> bool:
        """Whether `close` has unmapped the file (indexing then raises `FormatError`)."""
        return self._raw is None

    def close(self) -> None:
        """Unmap the file; later indexing raises `FormatError`."""
        self._raw = None
        mapping, self._mmap = getattr(self, "_mmap", None), None
        if mapping is not None:
            try:
                mapping.close()
            except BufferError:
                pass  # a view is still alive somewhere; the mapping goes with it
        if not self._file.closed:
            self._file.close()

    # -- indexing ---------------------------------------------------------
    def __getitem__(self, key: Any) -> np.ndarray:
        raw = self._raw
        if raw is None:
            raise FormatError(f"{self.path}: the video is closed; open it again with open_video")
        fkey, rkey, ckey = _split_key(key)
        n, h, w = self.shape
        fsel, f_int = _frame_selection(fkey, n)
        rsel, r_int = _axis_int(rkey, h, "row")
        csel, c_int = _axis_int(ckey, w, "column")
        self._check_size()  # a file cut short under the mapping would crash the process
        if self.meta.bits == 12:
            out = self._decode12(raw, fsel, rsel, csel)
        else:
            selected = raw[fsel][:, rsel, csel]
            self._account(selected.nbytes)
            out = np.array(selected, copy=True)
            if self.meta.shift:
                out >>= self.meta.shift
        if c_int:
            out = out[..., 0]
        if r_int:
            out = out[:, 0]
        if f_int:
            out = out[0]
        return out

    def _decode12(self, raw: np.ndarray, fsel: Any, rsel: Any, csel: Any) -> np.ndarray:
        n, h, w = self.shape
        shift = self.meta.shift
        if raw.ndim == 3:  # odd width: rows do not start on byte boundaries
            block = raw[fsel]
            self._account(block.nbytes)
            frames = unpack12(block, shift).reshape(-1, h, w)
            return frames[:, rsel, csel]
        block = raw[fsel]  # (k, h, w // 2, 3)
        row_rest: Any = slice(None)
        if isinstance(rsel, slice):
            block = block[:, rsel]
        else:
            row_rest = rsel
        col_rest: Any = csel
        if isinstance(csel, slice):
            start, stop, step = csel.indices(w)
            if step > 0:
                if stop <= start:
                    return np.empty(block.shape[:2] + (0,), np.uint16)[:, row_rest]
                first, last = start // 2, (stop - 1) // 2 + 1  # pixel pairs holding the columns
                block = block[:, :, first:last]
                col_rest = slice(start - 2 * first, stop - 2 * first, step)
        self._account(block.nbytes)
        decoded = unpack12(block, shift)  # (k, rows, 2 * pairs)
        return decoded[:, row_rest, col_rest]

    # -- helpers ----------------------------------------------------------
    def _layout(self, flat: np.ndarray) -> np.ndarray:
        n, h, w = self.shape
        if self.meta.bits == 8:
            return flat.reshape(n, h, w)
        if self.meta.bits == 16:
            return flat.view("<u2").reshape(n, h, w)
        if w % 2 == 0:
            return flat.reshape(n, h, w // 2, 3)
        return flat.reshape(n, h * w // 2, 3)

    def _check_size(self) -> None:
        try:
            size = os.fstat(self._file.fileno()).st_size
        except ValueError:  # closed by another thread meanwhile
            raise FormatError(f"{self.path}: the video is closed; open it again with open_video") from None
        expected = self.meta.file_bytes
        if size != expected:
            what = "truncated" if size < expected else "longer than its header says (extra bytes)"
            raise FormatError(
                f"{self.path}: the .mraw file is {size} bytes but its header {self.meta.source} gives "
                f"{self.meta.describe()}: the file is {what}, or belongs to another header"
            )

    def _account(self, nbytes: int) -> None:
        with self._lock:
            self._touched += nbytes
            if self._touched < RELEASE_BYTES or self._mmap is None:
                return
            self._touched = 0
            if hasattr(self._mmap, "madvise") and hasattr(mmap, "MADV_DONTNEED"):
                # Read-only shared file mapping: dropping pages loses nothing,
                # the next touch maps them again from the page cache.
                self._mmap.madvise(mmap.MADV_DONTNEED)


def _split_key(key: Any) -> tuple[Any, Any, Any]:
    """(frame, row, column) keys of a numpy-style index of up to 3 axes."""
    if not isinstance(key, tuple):
        key = (key,)
    if any(k is Ellipsis for k in key):
        at = next(i for i, k in enumerate(key) if k is Ellipsis)
        rest = key[:at] + key[at + 1:]
        if any(k is Ellipsis for k in rest):
            raise IndexError("an index can only have a single ellipsis ('...')")
        key = key[:at] + (slice(None),) * (3 - len(rest)) + key[at + 1:]
    if len(key) > 3:
        raise IndexError(f"too many indices for a video of 3 axes (frame, row, column): {len(key)}")
    if any(k is None for k in key):
        raise IndexError("np.newaxis is not supported in a video index; index, then reshape")
    return tuple(key) + (slice(None),) * (3 - len(key))


def _frame_selection(key: Any, n: int) -> tuple[Any, bool]:
    """A slice or int64 index array over frames, and whether `key` was an int."""
    if isinstance(key, slice):
        return key, False
    try:
        i = operator.index(key)
    except TypeError:
        pass
    else:
        if not -n <= i < n:
            raise IndexError(f"frame index {i} is out of range for a video of {n} frames")
        i %= n
        return slice(i, i + 1), True
    index = np.asarray(key)
    if index.dtype == bool:
        if index.shape != (n,):
            raise IndexError(f"a boolean frame mask must have shape ({n},), got {index.shape}")
        return np.flatnonzero(index), False
    if index.size == 0:
        return np.zeros(0, np.intp), False
    if not np.issubdtype(index.dtype, np.integer) or index.ndim != 1:
        raise IndexError(f"frame index must be an int, a slice or a 1-D list of ints, got {key!r}")
    if index.min() < -n or index.max() >= n:
        raise IndexError(f"frame indices {index.min()}..{index.max()} are out of range for {n} frames")
    return index % n, False


def _axis_int(key: Any, length: int, axis: str) -> tuple[Any, bool]:
    """An int index as a one-element slice (and a flag to drop that axis)."""
    if isinstance(key, slice):
        return key, False
    try:
        i = operator.index(key)
    except TypeError:
        return np.asarray(key), False
    if not -length <= i < length:
        raise IndexError(f"{axis} index {i} is out of range for {length} {axis}s")
    i %= length
    return slice(i, i + 1), True
