"""Files published as one set: every file written complete first, then all put in place together.

A run's outputs (results, exports, a report and its figures) belong together: a report beside
results of another run misleads whoever opens the folder. `FileSet` writes each file to a
temporary name beside its final one (as `drivers.atomic.atomic_path` does); nothing is
visible until `FileSet.publish`, which

1. writes a journal ``.publish.<pid>.json`` in the folder listing every rename and every
   file of the previous set the new one does not have (they are removed),
2. does the renames and removals, and the manifest ``.fileset.json`` naming the new set,
3. removes the journal.

If the run is killed before step 1, the folder holds the previous set unchanged (the
temporary files are removed by the next run, `drivers.atomic.remove_stale_parts`); killed
during step 2, the next run into the folder finds the journal of a process that no longer
runs and finishes it (`recover`), since every file it names was already complete. A run that
fails before publishing leaves the previous set as it was. Only files a set published are
ever removed: other files in the folder are not touched.
"""
from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path

from drivers.atomic import abandoned_files, atomic_path, remove_stale_parts, write_text_atomic
from drivers.errors import FullfieldError, StorageError

__all__ = ["FileSet", "MANIFEST", "published_files", "recover", "tidy"]

#: The file naming the published set's files, relative to the folder.
MANIFEST = ".fileset.json"


class FileSet:
    """The files of one run, written beside their final names and published together.

    Parameters
    ----------
    folder : str or os.PathLike
        The output folder; files are named relative to it (``figures/mac.png``).

    Examples
    --------
    >>> outputs = FileSet(out)                                  # doctest: +SKIP
    >>> outputs.write_text("report.html", html)                 # doctest: +SKIP
    >>> outputs.publish()                                       # doctest: +SKIP
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self._staged: dict[str, Path] = {}

    @contextlib.contextmanager
    def file(self, relative: str) -> Iterator[Path]:
        """Yield a temporary path for the file `relative`; written whole, it joins the set.

        Parameters
        ----------
        relative : str
            The file's name relative to the folder, with ``/`` between parts.

        Raises
        ------
        StorageError
            On an `OSError` while writing (the temporary file is removed).
        """
        with atomic_path(self._final(relative), rename=False) as tmp:
            yield tmp
        if relative in self._staged:
            with contextlib.suppress(OSError):
                self._staged[relative].unlink()
        self._staged[relative] = tmp

    def write_bytes(self, relative: str, data: bytes) -> None:
        """Add the file `relative` with content `data` to the set.

        Parameters
        ----------
        relative : str
            The file's name relative to the folder.
        data : bytes
            Its whole content.
        """
        with self.file(relative) as tmp:
            tmp.write_bytes(data)

    def write_text(self, relative: str, text: str) -> None:
        """Add the file `relative` with content `text` (UTF-8) to the set.

        Parameters
        ----------
        relative : str
            The file's name relative to the folder.
        text : str
            Its whole content.
        """
        self.write_bytes(relative, text.encode("utf-8"))

    def publish(self) -> list[Path]:
        """Put every written file in place and remove the previous set's files the new one lacks.

        Returns
        -------
        list of Path
            The published files, in the order written.

        Raises
        ------
        StorageError
            When the journal cannot be written (nothing has changed then) or a rename fails
            (the next run into the folder finishes the journal).
        """
        names = [name for name in self._staged if name != MANIFEST]
        self.write_text(MANIFEST, json.dumps({"files": names}, indent=1))  # placed last: it names the set
        place = [[self._temporary_name(name), name] for name in [*names, MANIFEST]]
        previous = set(published_files(self.folder))
        journal = {"place": place, "remove": sorted(previous - set(names))}
        journal_path = self.folder / f".publish.{os.getpid()}.json"
        write_text_atomic(journal_path, json.dumps(journal, indent=1))
        self._staged.clear()  # the journal owns them now: a failure below must not remove them
        try:
            _apply(self.folder, journal)
            journal_path.unlink()
        except OSError as exc:
            raise StorageError.of(exc, self.folder, "publish the results (the next run finishes it)") from exc
        return [self.folder / name for name in names]

    def discard(self) -> None:
        """Remove the written files that were not published (the previous set stays)."""
        for tmp in self._staged.values():
            with contextlib.suppress(OSError):
                tmp.unlink()
        self._staged.clear()

    def __enter__(self) -> "FileSet":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.discard()

    def _final(self, relative: str) -> Path:
        parts = Path(relative).parts
        if not parts or Path(relative).is_absolute() or ".." in parts:
            raise FullfieldError(f"{relative!r}: a file of the set must be named inside {self.folder}")
        return self.folder / relative

    def _temporary_name(self, relative: str) -> str:
        """Where the file `relative` waits, relative to the folder."""
        return (Path(relative).parent / self._staged[relative].name).as_posix()


def published_files(folder: str | os.PathLike) -> list[str]:
    """The files of the set last published in `folder`, relative to it (none: an empty list).

    Parameters
    ----------
    folder : str or os.PathLike
        An output folder.
    """
    try:
        files = json.loads((Path(folder) / MANIFEST).read_text()).get("files", [])
    except (OSError, ValueError, AttributeError):
        return []
    return [name for name in files if isinstance(name, str) and ".." not in Path(name).parts
            and not Path(name).is_absolute()]


def recover(folder: str | os.PathLike) -> list[Path]:
    """Finish the publications that runs killed while publishing left in `folder`.

    Parameters
    ----------
    folder : str or os.PathLike
        An output folder; journals of processes that still run are left alone.

    Returns
    -------
    list of Path
        The journals finished.
    """
    finished = []
    folder = Path(folder)
    for journal_path in abandoned_files(folder, ".publish.*.json", lambda name: name.split(".")[2:3]):
        try:
            journal = json.loads(journal_path.read_text())
            _apply(folder, journal)
            journal_path.unlink()
        except (OSError, ValueError, TypeError, KeyError):
            continue  # unreadable or unfinishable: left for a person to look at, nothing removed
        finished.append(journal_path)
    return finished


def tidy(folder: str | os.PathLike, subfolders: tuple[str, ...] = ()) -> list[str]:
    """Recover killed publications, then remove killed writers' temporary files; notes of each.

    Parameters
    ----------
    folder : str or os.PathLike
        An output folder.
    subfolders : tuple of str
        Its sub-folders that hold files of a set (``("figures",)``).

    Returns
    -------
    list of str
        One line per thing done, for the user.
    """
    folder = Path(folder)
    notes = [f"finished publishing the results a killed run left half placed ({journal.name})"
             for journal in recover(folder)]
    for where in (folder, *(folder / sub for sub in subfolders)):
        notes += [f"removed {part}, left by a run killed while writing it" for part in remove_stale_parts(where)]
    return notes


def _apply(folder: Path, journal: dict) -> None:
    """Do a journal's renames (those already done are skipped) and removals."""
    for tmp, final in journal["place"]:
        source = folder / tmp
        if source.exists():
            os.replace(source, folder / final)
    placed = {final for _, final in journal["place"]}
    for name in journal["remove"]:
        if name not in placed and ".." not in Path(name).parts:
            with contextlib.suppress(FileNotFoundError):
                (folder / name).unlink()
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)

