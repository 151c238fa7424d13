"""What every reader of a foreign DAQ file shares: the channel as read, the limits, the error text.

A format's reader (`tdms`, `hdf5`, `uff58`, the next one) returns one `RawChannel` per entry of
the channel map: its samples in the map's unit, with the rate the file gives (if any). Before it
reads any samples it checks what the file declares against `drivers.limits`: each channel's
length (`check_length`), the memory the whole record needs (`check_record_fits`) and the sample
rate (`check_rate`, `RATE_LIMIT` in the messages). `read_daq_file` (`daq_files`) then assembles
the channels into a `DaqRecord`.

The small helpers (`is_number`, `is_int`, `finite_number`, `short_listing`, `one_line_reason`)
keep the values a map or a file gives, and the messages about them, the same in every format.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.drivers.errors import FormatError
from fullfield.drivers.limits import MAX_SAMPLE_RATE_HZ, MAX_SAMPLES, check_fits_memory

__all__ = [
    "RATE_LIMIT", "RawChannel", "check_length", "check_rate", "check_record_fits", "finite_number", "is_int",
    "is_number", "one_line_reason", "short_listing",
]

#: The sample-rate limit as the messages name it.
RATE_LIMIT = f"fullfield's limit of {MAX_SAMPLE_RATE_HZ:g} Hz (MAX_SAMPLE_RATE_HZ in drivers/limits.py)"
_LIST_MAX = 20  # names listed in an error before "..."


@dataclass
class RawChannel:
    """One channel as the file holds it: samples in the map's unit, the file's rate if it gives one.

    Parameters
    ----------
    samples : ndarray, shape (n_samples,)
        The samples as stored (float), in the unit the channel map states; not yet in SI units
        nor turned to +y.
    rate : float or None
        The sample rate the file gives, Hz; None where it gives none.
    rate_where : str
        Where the rate was looked for, named in the error when nobody gives one.
    rate_rel_tol : float
        How precisely the file states its rate (relative), for the comparison with the map's.
    """

    samples: np.ndarray
    rate: float | None
    rate_where: str
    rate_rel_tol: float = 1e-9


def check_length(where: str, n_samples: int) -> None:
    """Refuse a channel declaring more samples than `MAX_SAMPLES`, before they are read.

    Parameters
    ----------
    where : str
        The channel, as the message names it (``"lab.h5: dataset '/force' (channel 'force')"``).
    n_samples : int
        The number of samples the file declares for it.

    Raises
    ------
    FormatError
        When `n_samples` is over `drivers.limits.MAX_SAMPLES`.
    """
    if n_samples > MAX_SAMPLES:
        raise FormatError(f"{where} declares {n_samples} samples, over fullfield's limit of {MAX_SAMPLES} "
                          "(MAX_SAMPLES in drivers/limits.py)")


def check_record_fits(path: Path, lengths: list[int], per_sample: float = 8.0) -> None:
    """Refuse a record whose channels would not fit in memory, before any is read.

    Each sample is held three times at the peak, as float64: the channel read, its row in SI
    units and the assembled record; `per_sample` adds what the reader holds for it besides.

    Parameters
    ----------
    path : Path
        The file, named in the message.
    lengths : list of int
        The declared length of each channel to read.
    per_sample : float
        Bytes the reader holds per sample while reading it (8: the float64 read).

    Raises
    ------
    FormatError
        When the record would not fit (`drivers.limits.check_fits_memory`).
    """
    total = float(sum(lengths))
    check_fits_memory(total * (3 * 8.0 + per_sample - 8.0),
                      f"{path}: {len(lengths)} channel(s) of up to {max(lengths, default=0)} samples",
                      hint="map fewer channels, or read the file on a machine with more memory")


def check_rate(rate: float, what: str) -> float:
    """`rate` (Hz), or a FormatError naming `what` when it is over `MAX_SAMPLE_RATE_HZ`.

    Parameters
    ----------
    rate : float
        A sample rate the file gives, Hz.
    what : str
        Where it comes from, as the message names it.

    Returns
    -------
    float
        `rate`, unchanged.

    Raises
    ------
    FormatError
        When `rate` is over `drivers.limits.MAX_SAMPLE_RATE_HZ`.
    """
    if rate > MAX_SAMPLE_RATE_HZ:
        raise FormatError(f"{what}: a sample rate of {rate:g} Hz, over {RATE_LIMIT}")
    return rate


def is_number(value: Any) -> bool:
    """Whether `value` is a real number (Python or NumPy), a bool not counting as one.

    Parameters
    ----------
    value : object
        A value from a map or a file.

    Returns
    -------
    bool
    """
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def is_int(value: Any) -> bool:
    """Whether `value` is an integer (Python or NumPy), a bool not counting as one.

    Parameters
    ----------
    value : object
        A value from a map, a file or a caller.

    Returns
    -------
    bool
    """
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def finite_number(value: Any) -> float | None:
    """`value` as a finite float, or None where it is not one (text, NaN, infinite, None).

    Parameters
    ----------
    value : object
        A value a file states (a property, a header field).

    Returns
    -------
    float or None
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def short_listing(names: list[str]) -> str:
    """`names` joined by commas, cut after 20 with the count; ``"none"`` when empty.

    Parameters
    ----------
    names : list of str
        What the file holds (its datasets, channels or records), for an error.

    Returns
    -------
    str
    """
    if not names:
        return "none"
    shown = ", ".join(names[:_LIST_MAX])
    return shown + (f", ... ({len(names)} in all)" if len(names) > _LIST_MAX else "")


def one_line_reason(exc: BaseException) -> str:
    """The first line of `exc`'s message (its type's name when it has none).

    Some libraries put the whole traceback-like story in the message.

    Parameters
    ----------
    exc : BaseException
        The error a library raised.

    Returns
    -------
    str
    """
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
