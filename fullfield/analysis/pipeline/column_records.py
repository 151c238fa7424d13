"""The DIC stage's record-long outputs written to disk as the tracking goes (flat memory).

`analysis.dic.track_columns` hands each chunk of frames' column means to a sink; `ColumnRecords`
turns them into the beam's deflection and axial motion (m) and writes them into a chunked
HDF5 file in the run's scratch folder, so the stage holds a few chunks, not the recording.
What it returns (`drivers.storage.disk_array.DiskArray`) reads back a block of rows at a time: the
FRF stage, the stage cache and ``results.h5`` take them that way.
"""
from __future__ import annotations

import uuid
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np

from fullfield.drivers.storage.disk_array import BLOCK_BYTES, DiskArray, record_chunks
from fullfield.drivers.errors import StorageError
from fullfield.drivers.storage.h5write import check_free_space

__all__ = ["ColumnRecords"]

#: Motion (n_cols, m, 2) px -> (deflection, axial) (n_cols, m) m, for one chunk of frames.
BeamMotion = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


class ColumnRecords:
    """A sink for `track_columns` writing each chunk's deflection and axial motion to a scratch file.

    Parameters
    ----------
    folder : str or os.PathLike
        Where the scratch file goes (the run's ``.cache``; made when missing). The file is
        named uniquely (``dic-records-*.h5``) and left for the caller's clean-up.
    n_cols, n_frames : int
        The record's shape.
    motion : callable
        ``motion(means_px)``: a chunk's column means ``(n_cols, m, 2)`` ``(dy, dx)`` px ->
        ``(deflection, axial)`` m, each (n_cols, m).

    Attributes
    ----------
    path : pathlib.Path
        The scratch file.
    finite : ndarray (n_cols,), bool
        The columns whose deflection is finite in every frame written so far.
    """

    def __init__(self, folder, n_cols: int, n_frames: int, motion: BeamMotion) -> None:
        folder = Path(folder)
        self.path = folder / f"dic-records-{uuid.uuid4().hex[:12]}.h5"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            # refused now, not when the disk fills in the middle of the tracking (an HDF5 write that
            # fails in place can take the process down)
            check_free_space(self.path, 2 * 8 * int(n_cols) * int(n_frames))
            self._open(int(n_cols), int(n_frames))
        except OSError as exc:
            raise StorageError.of(exc, self.path, "write the DIC's displacement records") from None
        self._motion = motion
        self.finite = np.ones(int(n_cols), dtype=bool)

    def _open(self, n_cols: int, n_frames: int) -> None:
        shape = (n_cols, n_frames)
        chunks = record_chunks(shape)
        # the chunk cache holds a whole band of frames across every column: the chunks of
        # frames being written stay in memory until the tracking moves past them
        band = -(-shape[0] // chunks[0]) * chunks[0] * chunks[1] * 8
        self._file = h5py.File(self.path, "w", rdcc_nbytes=2 * band + (1 << 20), rdcc_nslots=10007)
        self._sets = {name: self._file.create_dataset(name, shape=shape, dtype="f8", chunks=chunks)
                      for name in ("deflection", "axial")}

    def __call__(self, start: int, stop: int, means_px: np.ndarray) -> None:
        """Write frames ``start .. stop - 1`` from their column means (n_cols, stop - start, 2) px."""
        deflection, axial = self._motion(means_px)
        try:
            self._sets["deflection"][:, start:stop] = deflection
            self._sets["axial"][:, start:stop] = axial
        except OSError as exc:
            raise StorageError.of(exc, self.path, "write the DIC's displacement records") from None
        self.finite &= np.all(np.isfinite(deflection), axis=1)

    def finish(self, keep: np.ndarray) -> tuple[DiskArray, DiskArray]:
        """Close the file; the kept rows' deflection and axial motion as `DiskArray` records.

        Parameters
        ----------
        keep : ndarray (n_cols,), bool
            The columns to keep (the others are dropped a block at a time into new datasets).

        Returns
        -------
        deflection, axial : DiskArray
            The kept columns' deflection and axial motion, m, shape (n_kept,
            n_frames), read back from the scratch file by blocks.
        """
        try:
            return self._finish(np.asarray(keep, dtype=bool))
        except OSError as exc:
            raise StorageError.of(exc, self.path, "write the DIC's displacement records") from None

    def _finish(self, keep: np.ndarray) -> tuple[DiskArray, DiskArray]:
        names = ("deflection", "axial")
        if not keep.all():
            for name in names:
                source = self._sets[name]
                kept = self._file.create_dataset(f"{name}_kept", shape=(int(keep.sum()), source.shape[1]),
                                                 dtype="f8", chunks=record_chunks((max(int(keep.sum()), 1),
                                                                                   source.shape[1])))
                row, step = 0, max(1, BLOCK_BYTES // (8 * source.shape[1]))
                for first in range(0, source.shape[0], step):
                    block = source[first:first + step][keep[first:first + step]]
                    kept[row:row + len(block)] = block
                    row += len(block)
            names = ("deflection_kept", "axial_kept")
        self._file.close()
        return DiskArray(self.path, names[0]), DiskArray(self.path, names[1])

    def discard(self) -> None:
        """Close and remove the scratch file (the stage failed)."""
        try:
            self._file.close()
            self.path.unlink(missing_ok=True)
        except OSError:
            pass  # already failing: the first error is the one to say

