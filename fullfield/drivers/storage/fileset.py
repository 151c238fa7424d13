"""Files published as one set: every file written complete first, then all put in place together.

A run's outputs (results, exports, a report and its figures) belong together: a report beside
results of another run misleads whoever opens the folder. `FileSet` writes each file to a
temporary name beside its final one (as `drivers.storage.atomic.atomic_path` does); nothing is
visible until `FileSet.publish`, which

0. finishes the publications of earlier runs that ended half-way (`recover`: a journal left
   behind must never be finished later, over this set), and checks that no final name is a
   folder (a rename onto a folder fails: a journal written then could never be finished);
1. writes a journal ``.publish.<pid>.json`` in the folder listing every rename and every
   file of the previous set the new one does not have (they are removed),
2. does the renames and removals, and the manifest ``.fileset.json`` naming the new set,
3. removes the journal.

If the run is killed before step 1, the folder holds the previous set unchanged (the
temporary files are removed by the next run, `drivers.storage.atomic.remove_stale_parts`); killed
during step 2, the next run into the folder finds the journal of a process that no longer
runs and finishes it (`recover`, from `tidy`, before anything else), since every file it
names was already complete. A run that fails before publishing leaves the previous set as it
was. Only files a set published are ever removed (never a folder): other files in the
folder are not touched.

An abandoned journal is dealt with in one of three ways (`recover`):

- its temporary files (some or all) are still there: they are put in place, the removals
  done (also of the files of the set in place now that it lacks), the journal removed;
  several journals are finished oldest first, so the newest set ends in place, whole;
- none is left (all placed by a run killed just before removing its journal, or removed by
  hand): the journal is removed, with the removals only if the manifest in the folder names
  its set (the publication had reached its end);
- it cannot be finished (a folder now stands where one of its files goes, the journal is
  unreadable, the disk refuses): nothing is changed, its files are kept, and a one-line
  `StorageError` (`FormatError` for an unreadable journal) says what is in the way and what
  to do, so that no newer set is published beside it.
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from fullfield.drivers.storage.atomic import abandoned_files, atomic_path, remove_stale_parts, write_text_atomic
from fullfield.drivers.errors import FormatError, FullfieldError, StorageError

__all__ = ["FileSet", "MANIFEST", "check_places", "published_files", "recover", "tidy"]

#: The file naming the published set's files, relative to the folder.
MANIFEST = ".fileset.json"

#: The note `tidy` gives for a journal it finished.
_FINISHED = "finished publishing the results a killed run left half placed ({})"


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

        Yields
        ------
        pathlib.Path
            The temporary file to write, beside the final one; staged (replacing an earlier
            staged version of `relative`) once the block ends without an exception.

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
            Before anything changes: when an earlier run's unfinished publication cannot be
            finished (`recover`), a folder stands where a file of the set goes, or the journal
            cannot be written. After: when a rename fails (the journal is kept, and the next
            run into the folder finishes it once the cause is fixed).
        FormatError
            When an earlier run's journal cannot be read (`recover`).
        """
        names = [name for name in self._staged if name != MANIFEST]
        # An older journal finished later would put its files over this set: finish it first.
        recover(self.folder)
        # A rename onto a folder fails; checked before the journal, so none is left unfinishable.
        check_places(self.folder, [*names, MANIFEST])
        self.write_text(MANIFEST, json.dumps({"files": names}, indent=1))  # placed last: it names the set
        place = [[self._temporary_name(name), name] for name in [*names, MANIFEST]]
        previous = set(published_files(self.folder))
        journal = {"place": place, "remove": sorted(previous - set(names))}
        journal_path = self.folder / f".publish.{os.getpid()}.json"
        write_text_atomic(journal_path, json.dumps(journal, indent=1))
        self._staged.clear()  # the journal owns them now: a failure below must not remove them
        try:
            _apply(self.folder, journal, journal_path)
            journal_path.unlink()
        except StorageError:
            raise
        except OSError as exc:
            raise StorageError.of(exc, self.folder, f"put the results in place (half done: its journal "
                                  f"{journal_path.name} is kept, and the next run into the folder finishes "
                                  "it once this is fixed)") from exc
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
        if not _inside(relative):
            raise FullfieldError(f"{relative!r}: a file of the set must be named inside {self.folder}")
        return self.folder / relative

    def _temporary_name(self, relative: str) -> str:
        """Where the file `relative` waits, relative to the folder."""
        return (Path(relative).parent / self._staged[relative].name).as_posix()


def check_places(folder: str | os.PathLike, names: Iterable[str]) -> None:
    """Check that no file of a set would go where a folder is (nothing is written).

    Parameters
    ----------
    folder : str or os.PathLike
        The output folder.
    names : iterable of str
        The set's files, relative to it.

    Raises
    ------
    StorageError
        For the first name that is a folder (on a case-insensitive file system, also one
        spelled with other cases), saying to move it.
    """
    for name in names:
        target = Path(folder) / name
        if _is_folder(target):
            raise _in_the_way(target, f"the file {name} this run publishes",
                              "then run again (nothing was published: the previous results are as they were)")


def published_files(folder: str | os.PathLike) -> list[str]:
    """The files of the set last published in `folder`, relative to it (none: an empty list).

    Parameters
    ----------
    folder : str or os.PathLike
        An output folder.

    Returns
    -------
    list of str
        The manifest's file names, ``/``-separated and relative to `folder`, in its order
        (names reaching outside the folder left out); empty without a readable manifest.
    """
    try:
        files = json.loads((Path(folder) / MANIFEST).read_text()).get("files", [])
    except (OSError, ValueError, AttributeError):
        return []
    return [name for name in files if isinstance(name, str) and _inside(name)]


def recover(folder: str | os.PathLike) -> list[Path]:
    """Finish the publications that runs killed while publishing left in `folder`.

    Parameters
    ----------
    folder : str or os.PathLike
        An output folder; journals of processes that still run are left alone.

    Returns
    -------
    list of Path
        The journals finished (or removed: their files were gone), now no longer there.

    Raises
    ------
    StorageError
        When a journal cannot be finished: a folder stands where one of its files goes (the
        message names it), or the disk refuses. Nothing of that journal is changed, so the
        next run finishes it once the cause is gone.
    FormatError
        When a journal cannot be read (written whole by the run, so a person edited it).
    """
    return [journal for journal, _ in _recover(Path(folder))]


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

    Raises
    ------
    StorageError, FormatError
        As `recover`: a journal that cannot be finished stops the run before any work (its
        temporary files are kept for when it can).
    """
    folder = Path(folder)
    notes = [note for _, note in _recover(folder)]
    for where in (folder, *(folder / sub for sub in subfolders)):
        notes += [f"removed {part}, left by a run killed while writing it" for part in remove_stale_parts(where)]
    return notes


def _recover(folder: Path) -> list[tuple[Path, str]]:
    """Each abandoned journal of `folder` dealt with (`recover`), and the note for it."""
    done = []
    journals = abandoned_files(folder, ".publish.*.json", lambda name: name.split(".")[2:3])
    # Oldest first, so that of several left (each run's rename failed), the newest set ends in place.
    for journal_path in sorted(journals, key=_written_at):
        journal = _read_journal(journal_path)
        waiting = [(tmp, final) for tmp, final in journal["place"] if (folder / tmp).exists()]
        if waiting:
            note = _FINISHED.format(journal_path.name)
            # The set in place now goes too: after an older journal finished here, it is not the
            # set this journal's removals were listed against.
            names = {final for _, final in journal["place"]}
            if MANIFEST in names:
                journal["remove"] = sorted(set(journal["remove"]) | (set(published_files(folder)) - names))
            for _, final in waiting:  # all checked first: a journal is finished whole or not touched
                if _is_folder(folder / final):
                    raise _in_the_way(folder / final, f"{final}, a file an earlier run left half published "
                                      f"(journal {journal_path.name})",
                                      "then run again, which finishes that publication first")
        else:
            # Nothing left to place. Its removals are due only if its manifest is the one in place
            # (killed just before removing the journal); otherwise its files were removed unplaced.
            placed = [final for _, final in journal["place"] if final != MANIFEST]
            complete = (any(final == MANIFEST for _, final in journal["place"])
                        and published_files(folder) == placed)
            if not complete:
                journal = {"place": [], "remove": []}
                note = f"removed {journal_path.name}, the journal of a publication whose files are gone"
            else:
                note = _FINISHED.format(journal_path.name)
        try:
            _apply(folder, journal, journal_path)
            journal_path.unlink()
        except StorageError:
            raise
        except OSError as exc:
            raise StorageError.of(exc, journal_path, "finish the publication an earlier run left half done "
                                  "(nothing more was changed)") from exc
        done.append((journal_path, note))
    return done


def _written_at(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return 0.0


def _read_journal(path: Path) -> dict:
    """A journal's renames and removals, checked: names inside the folder only."""
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise StorageError.of(exc, path, "read the journal of an unfinished publication") from exc
    except ValueError:
        data = None
    place = data.get("place") if isinstance(data, dict) else None
    remove = data.get("remove") if isinstance(data, dict) else None
    if (isinstance(place, list) and isinstance(remove, list)
            and all(isinstance(p, list) and len(p) == 2 and all(isinstance(n, str) and _inside(n) for n in p)
                    for p in place)
            and all(isinstance(n, str) for n in remove)):
        return {"place": place, "remove": [n for n in remove if _inside(n)]}
    raise FormatError(f"{path}: the journal of an unfinished publication cannot be read (it was not written "
                      "so); the folder may hold files of two runs: check them, remove the journal, then run again")


def _apply(folder: Path, journal: dict, journal_path: Path) -> None:
    """Do a journal's renames (those already done are skipped) and removals."""
    for tmp, final in journal["place"]:
        source = folder / tmp
        if source.exists():
            try:
                os.replace(source, folder / final)
            except OSError as exc:
                # A folder made there after the checks (or one the system calls so otherwise).
                if exc.errno in (errno.EISDIR, errno.ENOTEMPTY, errno.EEXIST) or _is_folder(folder / final):
                    raise _in_the_way(folder / final, f"{final}, a file of a publication left half done "
                                      f"(journal {journal_path.name})",
                                      "then run again, which finishes that publication") from exc
                raise
    placed = {final for _, final in journal["place"]}
    for name in journal["remove"]:
        target = folder / name
        if name in placed or _is_folder(target):
            continue  # a folder is never a file a set published: not ours to remove
        with contextlib.suppress(FileNotFoundError, NotADirectoryError):
            target.unlink()
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def _inside(name: str) -> bool:
    """Whether `name` names a file inside the folder (relative, no ``..``, not the folder itself)."""
    path = Path(name)
    return bool(path.parts) and not path.is_absolute() and ".." not in path.parts


def _is_folder(path: Path) -> bool:
    # A link is replaced by a rename (whatever it points to), so only a real folder is in the way.
    return path.is_dir() and not path.is_symlink()


def _in_the_way(target: Path, what: str, then: str) -> StorageError:
    """The one-line error for a folder standing where a file goes."""
    error = StorageError(f"{target}: a folder is in the way of {what}; move or rename that folder, {then}")
    error.errno, error.strerror, error.filename = errno.EISDIR, os.strerror(errno.EISDIR), str(target)
    return error
