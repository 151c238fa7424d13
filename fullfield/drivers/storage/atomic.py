"""Atomic file writes: a temporary file in the same folder, then a rename.

A crash or a Ctrl-C never leaves a half-written file under the final name,
and an existing file is only replaced once its successor is complete.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from fullfield.drivers.errors import FullfieldError, StorageError

__all__ = ["abandoned_files", "atomic_path", "check_new_file", "check_writable", "finish_file", "process_running",
           "remove_stale_parts", "same_file", "temporary_beside", "write_bytes_atomic", "write_text_atomic"]


def _umask() -> int:
    """The process's umask (read from /proc where it can be, without changing it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def remove_stale_parts(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that writers killed before their rename left in `folder`.

    Only files named as `atomic_path` names them (``.<name>.<pid>.<random>.part``) whose
    writing process no longer runs are removed; a file being written now is left alone.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder (not searched below it); a missing folder has none.

    Returns
    -------
    list of Path
        The files removed.
    """
    removed = []
    for part in abandoned_files(folder, ".*.part", lambda name: name[:-len(".part")].rsplit(".", 2)[1:2]):
        try:
            part.unlink()
            removed.append(part)
        except OSError:
            pass  # another run's cleanup got there first, or no permission: leave it
    return removed


def abandoned_files(folder: str | os.PathLike, pattern: str,
                    writer_of: Callable[[str], list[str]]) -> list[Path]:
    """The files in `folder` matching `pattern` whose writing process no longer runs.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder (not searched below it); a missing folder has none.
    pattern : str
        A glob pattern of the names (``".*.part"``).
    writer_of : callable
        ``writer_of(name)`` -> ``[pid]`` as text, the writer's process id the name records,
        or ``[]`` when the name records none (such files are never listed).

    Returns
    -------
    list of pathlib.Path
        The abandoned files, sorted by path; empty when `folder` is not a folder.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = []
    for path in sorted(folder.glob(pattern)):
        pid = writer_of(path.name)
        if pid and pid[0].isdigit() and not process_running(int(pid[0])):
            found.append(path)
    return found


def process_running(pid: int) -> bool:
    """Whether a process of that id runs (a reused id counts as running: nothing is removed).

    Parameters
    ----------
    pid : int
        A process id, as a temporary file's or journal's name records it.

    Returns
    -------
    bool
        False only when no process has that id; True too when it runs as another user.
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def check_writable(folder: str | os.PathLike) -> Path:
    """Check, before long work, that files can be created in `folder`; nothing is left behind.

    A folder that does not exist yet is checked where it would be made: its nearest existing
    parent must be a folder that can be written to.

    Parameters
    ----------
    folder : str or os.PathLike
        The output folder.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    StorageError
        When it cannot be written to or made (read-only, no permission, a file in the way).
    """
    folder = Path(folder)
    probe_in = folder
    while not probe_in.exists() and probe_in.parent != probe_in:
        probe_in = probe_in.parent
    try:
        if not probe_in.is_dir():
            raise NotADirectoryError(20, "Not a directory")
        fd, probe = tempfile.mkstemp(prefix=".write-check.", suffix=".part", dir=probe_in)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise StorageError.of(exc, folder, "write into this folder") from exc
    return folder


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether the paths `a` and `b` name one file (the same path, a link to it, or a hard link).

    Parameters
    ----------
    a, b : str or os.PathLike
        Two paths; either may not exist.

    Returns
    -------
    bool
        True when both exist and are the same file, or when neither need exist and they resolve
        to the same path.
    """
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def check_new_file(out: str | os.PathLike, inputs: dict[str, str | os.PathLike | None], *, overwrite: bool = False,
                   option: str = "--out") -> Path:
    """Refuse, before any work, to write `out` over an existing file or over one of the inputs.

    Parameters
    ----------
    out : str or os.PathLike
        The file a command will write.
    inputs : dict of str to path or None
        What the command reads, by what it is (``{"the DAQ file": "daq.h5"}``); None entries
        are skipped. `out` may never be one of them, not even with `overwrite`.
    overwrite : bool
        Whether an existing `out` (an old output) may be replaced.
    option : str
        The option that named `out`, for the message.

    Returns
    -------
    Path
        `out`.

    Raises
    ------
    StorageError
        One line naming the file: it is one of the inputs, a folder, or exists without
        `overwrite`.
    """
    final = Path(out)
    for what, path in inputs.items():
        if path is not None and same_file(final, path):
            raise StorageError(f"{option} {final}: that is {what}, an input of this command; it is never written over: "
                               "choose another name")
    if final.is_dir():
        raise StorageError(f"{option} {final}: that is a folder; give the name of the file to write")
    if (final.exists() or final.is_symlink()) and not overwrite:
        raise StorageError(f"{option} {final}: the file exists; choose another name, or give --overwrite to replace it "
                           "(an old output)")
    if final.exists() and not final.is_file():
        raise StorageError(f"{option} {final}: that is not a regular file; it is not written over")
    return final


def temporary_beside(final: str | os.PathLike) -> Path:
    """Make an empty temporary file beside `final`, named ``.<name>.<pid>.<random>.part``.

    The writer's pid in the name lets the next run tell a file a killed writer left from one
    being written now (`remove_stale_parts`). The folder is made if missing.

    Parameters
    ----------
    final : str or os.PathLike
        The name the file will have once complete.

    Returns
    -------
    Path
        The temporary file (empty, mode 0600 until `finish_file`).

    Raises
    ------
    StorageError
        When the folder cannot be made or written to.
    """
    final = Path(final)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.{os.getpid()}.", suffix=".part", dir=final.parent)
    except OSError as exc:
        raise StorageError.of(exc, final, "create the file") from exc
    os.close(fd)
    return Path(tmp)


def finish_file(path: str | os.PathLike) -> None:
    """Flush a written temporary file to the disk and give it the umask's permissions.

    Parameters
    ----------
    path : str or os.PathLike
        A file made by `temporary_beside` and written whole.

    Raises
    ------
    OSError
        When the disk refuses (the callers turn it into a `StorageError` naming the final file).
    """
    with open(path, "rb+") as fh:
        os.fsync(fh.fileno())
    # mkstemp makes 0600 files; colleagues sharing the folder read what the umask allows.
    os.chmod(path, 0o666 & ~_umask())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, rename: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success rename it onto `path`.

    The caller writes the whole file to the yielded path (with any library:
    h5py, numpy, open()). On an exception the temporary file is removed and
    `path` is left as it was.

    Parameters
    ----------
    path : str or os.PathLike
        Final path of the file; its folder is created if missing and the
        temporary file (``.<name>.<pid>.<random>.part``) is made in it. The file gets
        the permissions a plain ``open`` would give it (0666 less the umask).
    rename : bool
        False: the finished temporary file is left where it is, for the caller to put in
        place (`drivers.storage.fileset.FileSet` publishes several together).

    Yields
    ------
    pathlib.Path
        The temporary file's path in `path`'s folder (not created yet: the caller writes it).

    Raises
    ------
    StorageError
        On an `OSError` while making, writing or renaming the file (disk full, no
        permission, a read-only folder); the final file is then untouched.
    """
    final = Path(path)
    tmp_path = temporary_beside(final)
    try:
        yield tmp_path
        finish_file(tmp_path)
        if rename:
            os.replace(tmp_path, final)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, FullfieldError):
            raise StorageError.of(exc, final, "write the file") from exc
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes | bytearray | memoryview) -> None:
    """Write `data` to `path` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Final path of the file (replaced only once `data` is all written).
    data : bytes, bytearray or memoryview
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
