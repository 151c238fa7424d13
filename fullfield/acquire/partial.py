"""A test that stops half way: save what was recorded, lose nothing already on disk.

When Ctrl-C or a device failure ends a test after the devices were armed,
`acquire.run` keeps whatever records it already has (the trigger event, the
DAQ block, the hits of a roving test), closes the devices and writes those
records to a session file marked incomplete. That file goes under the final
name only if nothing is there, else beside it as
``<stem>.incomplete-<UTC time><suffix>``; the placement is a hard link of a
finished temporary file, which fails instead of replacing anything, so an
existing session or recording is never overwritten or deleted.

When the session's own folder cannot take the file (the disk filled up, the folder became
read-only), the records go to the rescue folder instead (`rescue_folder`:
``$FULLFIELD_RESCUE_DIR``, else ``fullfield-rescue`` in the system's temporary folder); the
same happens when the session file of a test that finished cannot be written.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from fullfield.drivers.storage.atomic import temporary_beside
from fullfield.drivers.errors import FullfieldError, StorageError

__all__ = [
    "AcquisitionAborted", "EXIT_DEVICE_FAILURE", "EXIT_INTERRUPTED", "RESCUE_ENV", "free_video_path",
    "incomplete_name", "rescue_folder", "save_without_overwrite",
]

#: Exit status of a test stopped by Ctrl-C (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130
#: Exit status of a test stopped by a device failure (as any other error).
EXIT_DEVICE_FAILURE = 2
#: The environment variable naming the folder records go to when their own folder refuses them.
RESCUE_ENV = "FULLFIELD_RESCUE_DIR"


def rescue_folder() -> Path:
    """Where a test's records go when the session's folder cannot take them.

    ``$FULLFIELD_RESCUE_DIR`` when set, else ``fullfield-rescue`` in the system's temporary
    folder (``/tmp`` on Linux), usually on another disk than a lab's data folder.

    Returns
    -------
    pathlib.Path
        The folder (not created here).
    """
    given = os.environ.get(RESCUE_ENV)
    return Path(given) if given else Path(tempfile.gettempdir()) / "fullfield-rescue"


class AcquisitionAborted(FullfieldError):
    """A test ended early; what was recorded is saved (or nothing was).

    Attributes
    ----------
    interrupted : bool
        True for Ctrl-C, False for a device failure.
    saved : Path or None
        The incomplete session file, or None when nothing had been recorded.
    exit_code : int
        `EXIT_INTERRUPTED` or `EXIT_DEVICE_FAILURE`.
    """

    def __init__(self, message: str, *, interrupted: bool, saved: Path | None) -> None:
        super().__init__(message)
        self.interrupted = interrupted
        self.saved = saved
        self.exit_code = EXIT_INTERRUPTED if interrupted else EXIT_DEVICE_FAILURE


def incomplete_name(final: Path, when: _dt.datetime | None = None) -> Path:
    """The name beside `final` for an incomplete session: ``<stem>.incomplete-<YYYYmmddTHHMMSSZ><suffix>``.

    Parameters
    ----------
    final : pathlib.Path
        The session file's intended name (``test.h5``).
    when : datetime.datetime, optional
        Time in the name, written as is (give it in UTC); by default now, UTC.

    Returns
    -------
    pathlib.Path
        ``<stem>.incomplete-<YYYYmmddTHHMMSSZ><suffix>`` in `final`'s folder.
    """
    when = when or _dt.datetime.now(_dt.timezone.utc)
    return final.with_name(f"{final.stem}.incomplete-{when:%Y%m%dT%H%M%SZ}{final.suffix}")


def free_video_path(session: Path) -> Path:
    """Where a test's camera may write ``<stem>.cihx`` + ``.mraw`` without replacing a recording.

    ``<stem>.cihx`` beside the session file when neither it nor its ``.mraw``
    exists, else ``<stem>-<UTC time>.cihx`` (numbered if that is taken too),
    so a recording an earlier session links to is never replaced.

    Parameters
    ----------
    session : pathlib.Path
        The session file the video belongs to; the video takes its stem and
        folder.

    Returns
    -------
    pathlib.Path
        The free ``.cihx`` path (its ``.mraw`` is free too).

    Raises
    ------
    FullfieldError
        When 1000 numbered names are all taken.
    """
    base = session.with_suffix(".cihx")
    if not (base.exists() or base.with_suffix(".mraw").exists()):
        return base
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    for n in range(1000):
        tag = stamp if n == 0 else f"{stamp}-{n}"
        candidate = session.with_name(f"{session.stem}-{tag}.cihx")
        if not (candidate.exists() or candidate.with_suffix(".mraw").exists()):
            return candidate
    raise FullfieldError(f"{session.parent}: no free name for the video of {session.name}; clean up the folder")


def save_without_overwrite(final: str | os.PathLike, write: Callable[[Path], object],
                           fallbacks: tuple[Path, ...] = ()) -> Path:
    """Write a file with `write(path)` and put it at `final`, or beside it if `final` exists.

    Parameters
    ----------
    final : path-like
        The name the file should have.
    write : callable
        ``write(path)`` writes the whole file to `path` (which exists, empty).
    fallbacks : tuple of Path
        Folders tried in turn, under `final`'s file name, when `final`'s own folder cannot
        take the file (a `StorageError` or `OSError`: disk full, read-only, no permission).

    Returns
    -------
    Path
        Where the file is: `final`, or `incomplete_name(final)` (numbered
        when that is taken too), in `final`'s folder or the first fallback that took it.

    Raises
    ------
    StorageError
        When no folder could take it; the message names every folder tried and why.
    """
    final = Path(final)
    refusals = []
    for target in (final, *(Path(folder) / final.name for folder in fallbacks)):
        try:
            return _save_in(target, write)
        except StorageError as exc:
            refusals.append(str(exc))
        except OSError as exc:
            refusals.append(str(StorageError.of(exc, target.parent, "write the records")))
    raise StorageError("; ".join(refusals))


def _save_in(final: Path, write: Callable[[Path], object]) -> Path:
    """`save_without_overwrite` in one folder."""
    tmp = temporary_beside(final)
    try:
        write(tmp)
        base = incomplete_name(final)
        candidates = [final, base] + [base.with_name(f"{base.stem}-{n}{base.suffix}") for n in range(1, 100)]
        for candidate in candidates:
            if _link_no_clobber(tmp, candidate):
                return candidate
        raise FullfieldError(f"{final.parent}: no free name for the incomplete session beside {final.name}")
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _link_no_clobber(source: Path, target: Path) -> bool:
    """Give `source` the name `target` unless something has it; True when done."""
    try:
        os.link(source, target)  # fails if `target` exists: nothing is replaced, even in a race
        return True
    except FileExistsError:
        return False
    except OSError:
        # A file system without hard links: check, then rename (not race-free, still never over a file seen).
        if target.exists():
            return False
        os.replace(source, target)
        return True
