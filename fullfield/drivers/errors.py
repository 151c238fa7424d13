"""The exception family of fullfield.

Every error the package raises on bad input derives from `FullfieldError`, so
the command-line tools can print its one-line message and exit non-zero.
Each message says what was wrong, where (file, key, channel) and what to do.

- `ArgumentError`: a function's argument cannot be used (also a `ValueError`);
- `FormatError`: a file is damaged or of an unknown format;
- `ConfigError`: a configuration key or value is invalid;
- `DriverError`: a device failed, timed out or is missing;
- `StorageError`: a file or folder cannot be written or read (disk full, no permission, a
  missing or read-only folder; also an `OSError`);
- ``analysis.AnalysisError``: an analysis cannot give a trustworthy answer on its data.
"""
from __future__ import annotations

__all__ = ["ArgumentError", "ConfigError", "DriverError", "FormatError", "FullfieldError", "StorageError", "one_line"]

#: Most characters of an error the command-line tools print.
MESSAGE_LIMIT = 2000


def one_line(exc: BaseException, limit: int = MESSAGE_LIMIT) -> str:
    """The message of `exc` as the CLIs print it: one line, at most `limit` characters.

    A message built from a file's contents may hold line breaks or a long value (a library's
    own text, a value no check cut short); the user still gets one line.

    Parameters
    ----------
    exc : BaseException
        The error.
    limit : int
        Most characters kept; a longer message ends in `` ...``.

    Returns
    -------
    str
        The message, its runs of white space (line breaks included) made single spaces.
    """
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit - 4] + " ..."


class FullfieldError(Exception):
    """Base of every error fullfield raises on purpose."""


class ArgumentError(FullfieldError, ValueError):
    """A function was called with an argument it cannot take: a wrong shape, type or range.

    It is also a `ValueError` (as numpy's ``AxisError`` is), so ``except ValueError`` catches
    it as users of numerical libraries expect. Raised before any long work starts.
    """


class FormatError(FullfieldError):
    """A file is damaged, inconsistent or of an unknown format."""


class ConfigError(FullfieldError):
    """A configuration is invalid: an unknown key, a wrong type, an impossible value."""


class DriverError(FullfieldError):
    """A device failed, timed out, was used out of order or is not installed."""


class StorageError(FullfieldError, OSError):
    """A file or folder cannot be written or read: the disk is full, permission is denied, a
    folder is missing or read-only. Also an `OSError`, so ``except OSError`` still catches it.
    """

    def __str__(self) -> str:
        # OSError would print "[Errno n] ..." once errno is set; the message says it all.
        return str(self.args[0]) if self.args else super().__str__()

    @classmethod
    def of(cls, exc: OSError, path: object, doing: str) -> "StorageError":
        """A one-line error naming what was being done, the path and what to do about it.

        Parameters
        ----------
        exc : OSError
            The operating system's error.
        path : path-like or str
            The file or folder concerned.
        doing : str
            What was being done, e.g. ``"write the results"``.

        Returns
        -------
        StorageError
        """
        import errno

        reason = exc.strerror or str(exc)
        hints: dict[int | None, str] = {  # exc.errno is None when the error carries no code
            errno.ENOSPC: "free some space or write elsewhere",
            errno.EDQUOT: "free some space or write elsewhere",
            errno.EACCES: "choose a folder you may write to",
            errno.EPERM: "choose a folder you may write to",
            errno.EROFS: "the file system is read-only: choose another folder",
            errno.ENOENT: "check the path"}
        hint = hints.get(exc.errno, "check the path and the disk")
        error = cls(f"{path}: cannot {doing} ({reason}); {hint}")
        error.errno, error.strerror, error.filename = exc.errno, exc.strerror, str(path)
        return error
