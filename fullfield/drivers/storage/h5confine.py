"""HDF5 files that name other files, confined: a file from elsewhere opens only what the reader allows.

An HDF5 file can make its reader open other files without a word: an external link (a group or
dataset in another file), external raw storage (a dataset's bytes in a plain file) and a virtual
dataset (slices of datasets in other files). A session file received from elsewhere, or another
lab's DAQ file, must not make fullfield read whatever paths it names. `check_confined` lists
every link of a file without following any, works out the file HDF5 itself would open for each
(its own search order: the prefix variables, the linking file's folder, the current folder) and
refuses, before any data is read, a target outside the allowed folder (a session's own folder),
or any target at all where no folder is allowed (a DAQ file), unless the caller trusts the file.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fullfield.drivers.errors import FormatError

__all__ = ["ALLOW_EXTERNAL_HINT", "check_confined", "inside_folder"]

#: How a caller says that a file from elsewhere is trusted to name other files (in refusals).
ALLOW_EXTERNAL_HINT = "--allow-external (allow_external=True)"


def check_confined(h5: h5py.File, folder: str | os.PathLike[str] | None, allow: bool,
                   where: str | os.PathLike[str]) -> None:
    """Refuse an HDF5 file that would make its reader open files it should not, before any data is read.

    HDF5 follows, without being asked, an *external link* (an object of another file), *external
    raw storage* (a dataset whose samples lie in a plain file) and a *virtual dataset*'s source
    files. Every link of `h5` is walked (external links are not followed by the walk itself),
    and each file those name is resolved the way HDF5 resolves it: with `folder` given, a target
    in `folder` or below it is followed (and its own file checked the same way: its links, its
    storage, and that the object named exists, since HDF5 reads a missing virtual source as
    fill values); one outside it, one found nowhere, or one that is not a regular file (a FIFO
    would block the reader) is refused. With `folder` None every such object is refused (a
    foreign file is not trusted to name any file). Soft links inside the file, and virtual
    sources in the file itself, are fine.

    Parameters
    ----------
    h5 : h5py.File
        The open file.
    folder : str, path-like or None
        The folder the file may reach into (a session file's own folder), or None for none.
    allow : bool
        The caller trusts the file: nothing is checked.
    where : str or path-like
        The file's name, as the errors name it.

    Raises
    ------
    FormatError
        One line naming `where`, the object's path inside the file, the file it names and the
        option that allows it (`ALLOW_EXTERNAL_HINT`).
    """
    if allow:
        return
    try:
        _Confinement(None if folder is None else Path(folder), str(where)).check(h5)
    except (KeyError, ValueError, TypeError, OSError) as exc:  # h5py's words for a damaged object header
        raise FormatError(f"{where}: damaged HDF5 file: its objects cannot be listed ({_first_line(exc)})") from exc


class _Confinement:
    """One run of `check_confined`: the root file and the files its links are followed into."""

    def __init__(self, folder: Path | None, where: str) -> None:
        self.folder = folder
        self.where = where
        self.walked: set[Path] = set()
        self.opened: list[h5py.File] = []
        # (object path, file, what, what is missing): checked once every file is walked, since a
        # path inside a file may itself run through a link that the walk has yet to refuse.
        self.wanted: list[tuple[str, h5py.File, str, str]] = []

    def check(self, h5: h5py.File) -> None:
        try:
            self._walk(h5, root=True)
            for obj_path, file, what, missing in self.wanted:
                if not isinstance(file.get(obj_path), (h5py.Dataset, h5py.Group)):
                    raise FormatError(f"{self.where}: {what} {missing}: the file is damaged or the link points "
                                      "at another file")
        finally:
            for file in self.opened:
                file.close()

    def _walk(self, h5: h5py.File, root: bool = False) -> None:
        here = Path(h5.filename).resolve()
        if here in self.walked:
            return  # files that link each other: each is walked once
        self.walked.add(here)
        for obj_path, link, obj in _walk_links(h5):
            name = obj_path if root else f"{obj_path} of {here}"
            if isinstance(link, h5py.SoftLink):
                continue  # a path in this file: what it reaches is walked in its own right
            if isinstance(link, h5py.ExternalLink):
                what = f"{name} is an external link to {link.path} in"
                other = self._follow(h5, _text(link.filename), "HDF5_EXT_PREFIX", what)
                self.wanted.append((link.path, other, what, f"{other.filename}, which does not hold {link.path}"))
            elif not isinstance(link, h5py.HardLink):
                raise FormatError(f"{self.where}: {name} is a link of a kind fullfield does not follow; the file "
                                  "is damaged or was written by a program with its own link classes")
            elif isinstance(obj, h5py.Dataset):
                self._external_storage(h5, obj, name)
                self._virtual_sources(h5, obj, name)

    def _follow(self, h5: h5py.File, file_name: str, env: str, what: str) -> h5py.File:
        """The HDF5 file that `h5` names, open and walked, once it is allowed."""
        if self.folder is None:
            self._refuse(what, file_name)
        target = _hdf5_search(file_name, Path(h5.filename), env)
        if target is None:
            raise FormatError(f"{self.where}: {what} {file_name!r}, which is found nowhere HDF5 looks (beside the "
                              "file, in the current folder): the file it names is missing")
        self._confine(what, target)
        if not target.is_file():
            raise FormatError(f"{self.where}: {what} {target}, which is not a regular file")
        try:
            other = h5py.File(target, "r")
        except OSError as exc:
            raise FormatError(f"{self.where}: {what} {target}, which is not a readable HDF5 file "
                              f"({_first_line(exc)})") from exc
        self.opened.append(other)
        self._walk(other)
        return other

    def _external_storage(self, h5: h5py.File, dataset: h5py.Dataset, name: str) -> None:
        slots = dataset.external
        if not slots:
            return
        what = f"{name} stores its samples in the external file"
        # HDF5 reads past the end of an external file as zeros: the slots must hold the dataset.
        remaining = int(np.prod(dataset.shape, dtype=float)) * dataset.dtype.itemsize
        for slot_name, offset, size in slots:
            slot_name = _text(slot_name)
            if self.folder is None:
                self._refuse(what, slot_name)
            target = _efile_path(slot_name, Path(h5.filename))
            if not Path(slot_name).is_absolute():
                # Unlike a link's, a relative external file is HDF5's to take from the current folder.
                what = f"{name} stores its samples in the external file {slot_name!r}, taken from the current " \
                       "folder (as HDF5 does), that is"
            self._confine(what, target)
            if not target.is_file():
                raise FormatError(f"{self.where}: {what} {target}, which is "
                                  f"{'not a regular file' if target.exists() else 'not found'}")
            used = min(int(size), remaining)
            held = target.stat().st_size
            if held < int(offset) + used:
                raise FormatError(f"{self.where}: {what} {target}, which holds {held} bytes; the dataset needs "
                                  f"{used} from byte {int(offset)}: the external file is truncated")
            remaining -= used

    def _virtual_sources(self, h5: h5py.File, dataset: h5py.Dataset, name: str) -> None:
        if not dataset.is_virtual:
            return
        for source in dataset.virtual_sources():
            what = f"{name} is a virtual dataset reading {source.dset_name} of"
            file_name = _text(source.file_name)
            if file_name == ".":  # a source in this same file, walked with it
                self.wanted.append((source.dset_name, h5, what, "its own file, which does not hold it"))
                continue
            other = self._follow(h5, file_name, "HDF5_VDS_PREFIX", what)
            self.wanted.append((source.dset_name, other, what, f"{other.filename}, which does not hold it"))

    def _confine(self, what: str, target: Path) -> None:
        if self.folder is not None and not inside_folder(target, self.folder):
            self._refuse(what, str(target))

    def _refuse(self, what: str, target: str) -> None:
        if self.folder is None:
            raise FormatError(f"{self.where}: {what} {target}; an HDF5 file from elsewhere is not trusted to name "
                              f"other files: pass {ALLOW_EXTERNAL_HINT} if you trust it")
        raise FormatError(f"{self.where}: {what} {target}, outside the session file's folder; a session file only "
                          f"reads files beside or below it: move the file there, or pass {ALLOW_EXTERNAL_HINT} if "
                          "you trust the session file")


def _walk_links(h5: h5py.File):
    """``(path, link, object)`` for every link of `h5` reached through hard links; object None unless hard.

    Iterating a group lists its links without traversing them, so no external file is opened
    (h5py's ``visititems`` would follow nothing external either, but ``visititems_links`` needs
    h5py 3.11 and both recurse in C, where a cycle of hard links is the library's to catch).
    """
    seen = {h5.id}
    stack: list[tuple[str, h5py.Group]] = [("", h5)]
    while stack:
        prefix, group = stack.pop()
        for name in group:
            path = f"{prefix}/{name}"
            try:
                link = group.get(name, getlink=True)
            except (TypeError, KeyError, OSError):  # a user-defined link class h5py cannot tell
                link = None
            if not isinstance(link, h5py.HardLink):
                yield path, link, None
                continue
            obj = group.get(name)
            yield path, link, obj
            if isinstance(obj, h5py.Group) and obj.id not in seen:
                seen.add(obj.id)
                stack.append((path, obj))


def _prefixes(env: str, origin: Path) -> list[Path]:
    """The folders listed in the environment variable `env` (``${ORIGIN}``: `origin`)."""
    text = os.environ.get(env, "")
    return [Path(p.replace("${ORIGIN}", str(origin))) for p in text.split(os.pathsep) if p]


def _hdf5_search(file_name: str, parent: Path, env: str) -> Path | None:
    """The file HDF5 opens for an external link or virtual source `file_name` of the file `parent`.

    HDF5's order (``H5F_prefix_open_file``): an absolute name as it is, then (by its last
    component when that failed) each folder of `env`, the parent file's folder, the current
    folder and the parent's resolved folder; the first that opens as HDF5 wins. A candidate that
    exists but is not a regular file is returned as it is: HDF5 would try to open it (and
    block on a FIFO), so the caller refuses it.
    """
    name = Path(file_name)
    folder = parent.absolute().parent
    candidates = []
    if name.is_absolute():
        candidates.append(name)
        name = Path(name.name)
    candidates += [prefix / name for prefix in _prefixes(env, folder)]
    candidates += [folder / name, Path.cwd() / name, parent.resolve().parent / name]
    for candidate in candidates:
        if not candidate.exists():
            continue
        if not candidate.is_file():
            return candidate
        try:
            if h5py.is_hdf5(candidate):
                return candidate
        except OSError:
            continue
    return None


def _efile_path(file_name: str, parent: Path) -> Path:
    """The plain file HDF5 reads for external raw storage named `file_name` in the file `parent`.

    Unlike an external link, a relative name is taken from the *current* folder (or from
    ``HDF5_EXTFILE_PREFIX``, ``${ORIGIN}`` being the file's folder), as HDF5 does by default.
    """
    name = Path(file_name)
    if name.is_absolute():
        return name
    prefix = os.environ.get("HDF5_EXTFILE_PREFIX", "")  # one folder, not a list
    if prefix:
        return Path(prefix.replace("${ORIGIN}", str(parent.absolute().parent))) / name
    return Path.cwd() / name


# -- trees of plain values ---------------------------------------------------


def inside_folder(path: Path, folder: Path) -> bool:
    """Whether `path`, links and ``..`` resolved, lies in `folder` or below it.

    Parameters
    ----------
    path : Path
        A file a reader would open.
    folder : Path
        The folder it must lie in.

    Returns
    -------
    bool
        True when it lies in `folder` or a folder below it.
    """
    try:
        path.resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True


def _text(value: Any) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__
