"""Record-long arrays kept on disk: a 2-D HDF5 dataset read by blocks, never whole unless asked.

A recording of 100 000 frames gives displacement records of 100 000 values per location:
hundreds of MB that the analysis needs only a block of rows at a time (an FRF per location,
a copy into the results file). `DiskArray` stands for such a dataset in a stage's outputs:
it has the shape and dtype of the array, gives rows by slicing, and becomes a numpy array
only where something asks for all of it (``np.asarray``). Its file handle stays open for as
long as the object lives, so a file replaced by name (a results file published anew) does
not change what it reads.
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np

__all__ = ["BLOCK_BYTES", "LAZY_BYTES", "DiskArray", "copy_dataset", "record_chunks", "row_blocks"]

#: About how many bytes a block of rows holds when one is copied or processed: a fixed cap, so
#: that the memory used does not grow with the recording (4 MB: 16 rows of 32 000 frames).
BLOCK_BYTES = 4 << 20


#: A kept record larger than this is read back as a `DiskArray` (by blocks), not loaded: a run
#: resumed from kept stages needs no more memory than a fresh one.
LAZY_BYTES = 64 << 20


def row_blocks(values, bytes_per_block: int = BLOCK_BYTES) -> Iterator[tuple[slice, np.ndarray]]:
    """``(rows, block)`` pairs of a 2-D record: a `DiskArray` a block of rows at a time, an array whole.

    Parameters
    ----------
    values : DiskArray or array_like (rows, columns)
        The record.
    bytes_per_block : int
        About how many bytes a `DiskArray`'s block holds.

    Yields
    ------
    rows : slice
        The block's rows (``slice(None)``, all of them, for an array).
    block : ndarray, shape (n_rows, columns)
        Those rows' values.
    """
    if isinstance(values, DiskArray):
        yield from values.blocks(bytes_per_block)
    else:
        yield slice(None), np.asarray(values)


def record_chunks(shape: tuple[int, int]) -> tuple[int, int]:
    """HDF5 chunk shape for a (rows, frames) record: up to 16 rows by up to 1024 frames (128 KB of float64).

    Small enough that a writer's chunk cache over every row (a band of 1024 frames) and a
    reader's block of rows (`BLOCK_BYTES`: 16 rows of 32 000 frames) stay a fixed size.

    Parameters
    ----------
    shape : (int, int)
        The dataset's shape.

    Returns
    -------
    (int, int)
        ``(min(rows, 16), min(frames, 1024))``, each at least 1.
    """
    rows, cols = shape
    return max(1, min(rows, 16)), max(1, min(cols, 1024))


class DiskArray:
    """A read-only 2-D dataset of an HDF5 file, standing in for the array it holds.

    Parameters
    ----------
    path : str or os.PathLike
        The HDF5 file (opened read-only here and kept open).
    name : str
        The dataset's path in it.

    Attributes
    ----------
    shape : (int, int)
    dtype : numpy.dtype
    path : pathlib.Path
    name : str
    """

    def __init__(self, path, name: str) -> None:
        self.path = Path(path)
        self.name = name
        self._file = h5py.File(self.path, "r")
        dataset = self._file[name]
        if dataset.ndim != 2:
            raise ValueError(f"DiskArray: {self.path}:{name} is {dataset.ndim}-D; records are 2-D")
        self._dataset = dataset
        n_rows, n_columns = dataset.shape  # 2-D, checked above
        self.shape: tuple[int, int] = (int(n_rows), int(n_columns))
        self.dtype = dataset.dtype

    @property
    def ndim(self) -> int:
        """2."""
        return 2

    @property
    def nbytes(self) -> int:
        """Bytes of the whole array in memory."""
        return int(np.prod(self.shape)) * self.dtype.itemsize

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key) -> np.ndarray:
        return self._dataset[key]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        whole = self._dataset[()]
        return whole if dtype is None else whole.astype(dtype, copy=False)

    def block_rows(self, bytes_per_block: int = BLOCK_BYTES) -> int:
        """Rows per block of about `bytes_per_block` (at least one).

        Parameters
        ----------
        bytes_per_block : int
            The block's size in memory, bytes.

        Returns
        -------
        int
            ``bytes_per_block // (bytes per row)``, at least 1.
        """
        row = max(1, self.shape[1] * self.dtype.itemsize)
        return max(1, int(bytes_per_block // row))

    def blocks(self, bytes_per_block: int = BLOCK_BYTES) -> Iterator[tuple[slice, np.ndarray]]:
        """The rows in order, a block at a time: ``(rows, values)`` pairs.

        Parameters
        ----------
        bytes_per_block : int
            About how many bytes each block holds.

        Yields
        ------
        rows : slice
            The block's rows, consecutive from 0 to ``shape[0]``.
        values : ndarray, shape (n_rows, shape[1])
            Those rows read from the file, in the dataset's dtype.
        """
        step = self.block_rows(bytes_per_block)
        for start in range(0, self.shape[0], step):
            rows = slice(start, min(start + step, self.shape[0]))
            yield rows, self._dataset[rows]

    def close(self) -> None:
        """Close the file (the object can no longer be read)."""
        self._file.close()

    def __repr__(self) -> str:
        return f"DiskArray({str(self.path)!r}, {self.name!r}, shape={self.shape}, dtype={self.dtype})"


def copy_dataset(group: h5py.Group, key: str, source: DiskArray) -> h5py.Dataset:
    """Copy `source` into a new chunked, compressed dataset ``group[key]``, a block of rows at a time.

    Parameters
    ----------
    group : h5py.Group
        Open, writable group.
    key : str
        The new dataset's name.
    source : DiskArray
        What to copy.

    Returns
    -------
    h5py.Dataset
        The new dataset, of `source`'s shape and dtype (lzf-compressed and chunked by
        `record_chunks` unless empty).
    """
    empty = 0 in source.shape
    dataset = group.create_dataset(key, shape=source.shape, dtype=source.dtype,
                                   chunks=None if empty else record_chunks(source.shape),
                                   compression=None if empty else "lzf", shuffle=not empty)
    for rows, values in source.blocks():
        dataset[rows] = values
    return dataset
