"""The stage cache of ``analyze``: each stage's outputs kept as soon as the stage completes.

A run killed or failed at a later stage, or at publishing, loses none of the stages it
finished: ``<out>/.cache/<stage>.h5`` is written atomically the moment a stage ends, and
the next run into the folder takes every stage whose cache key still matches from there,
or from the published ``results.h5``. Once a run's results are published (they hold every
stage), its cache files are removed.
"""
from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import h5py

from fullfield.analysis.pipeline.outputs import StageOutput
from fullfield.analysis.pipeline.results_file import RESULTS_SCHEMA, read_stage
from fullfield.drivers.storage.disk_array import LAZY_BYTES
from fullfield.drivers.storage.h5write import atomic_h5, holds_records, tree_nbytes
from fullfield.drivers.session import read_tree, write_tree

__all__ = ["CACHE_FOLDER", "StageCache"]

#: The cache's folder inside the output folder.
CACHE_FOLDER = ".cache"

#: Below the cache folder: the stages' record-long scratch files (a stage's own cache files are
#: ``.cache/<stage>.h5``, nothing else).
SCRATCH_FOLDER = "records"



class StageCache:
    """Stage outputs of the runs into one output folder, looked up by cache key.

    Parameters
    ----------
    out : str or os.PathLike
        The output folder (``results.h5`` and ``.cache/`` in it).
    """

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.folder = self.out / CACHE_FOLDER

    def lookup(self, name: str, key: str) -> dict[str, Any] | None:
        """The outputs tree of stage `name` computed under `key`, or None when none is kept.

        Parameters
        ----------
        name : str
            Stage name (``"dic"``).
        key : str
            The stage's cache key in this run.

        Returns
        -------
        dict or None
            The tree (`analysis.pipeline.outputs.StageOutput.from_tree` makes the outputs of
            it): from ``.cache/<name>.h5``, else from the published ``results.h5``; None when
            neither holds the stage under `key` (or the cache file is damaged).
        """
        path = self.folder / f"{name}.h5"
        if path.is_file():
            try:
                with h5py.File(path, "r") as h5:
                    if (str(h5.attrs.get("schema_version", "")).split(".")[0] == RESULTS_SCHEMA.split(".")[0]
                            and str(h5.attrs.get("key", "")) == key):
                        return read_tree(h5["outputs"], lazy_bytes=LAZY_BYTES)
            except (OSError, KeyError):
                pass  # a damaged cache file is only a lost shortcut: the stage runs again
        return read_stage(self.out / "results.h5", name, key)

    def store(self, name: str, key: str, outputs: StageOutput) -> None:
        """Keep stage `name`'s outputs under `key` (written atomically).

        Parameters
        ----------
        name : str
            Stage name.
        key : str
            Its cache key.
        outputs : StageOutput
            The stage's outputs (stored as their tree, `StageOutput.to_tree`).

        Raises
        ------
        StorageError
            When the file cannot be written (disk full, no permission).
        """
        tree = outputs.to_tree()
        with atomic_h5(self.folder / f"{name}.h5", tree_nbytes(tree), on_disk=holds_records(tree)) as h5:
            h5.attrs["schema_version"] = RESULTS_SCHEMA
            h5.attrs["key"] = key
            write_tree(h5.create_group("outputs"), tree)

    @property
    def scratch(self) -> Path:
        """The folder for the stages' record-long intermediate files (`Inputs.scratch`), inside the cache's."""
        return self.folder / SCRATCH_FOLDER

    def clear(self) -> None:
        """Remove the cache files and the scratch files (the published results hold their stages)."""
        for path in [*self.folder.glob("*.h5"), *self.scratch.glob("*.h5")]:
            with contextlib.suppress(OSError):
                path.unlink()
        for folder in (self.scratch, self.folder):
            with contextlib.suppress(OSError):
                folder.rmdir()
