"""The sizes and rates fullfield accepts, checked before anything is allocated.

A file from elsewhere (or a typo) can declare a sample rate of 1e300 Hz, a dataset of 10^12
samples or a model of 10^8 elements; read as they are, these end in an overflow deep in a
stage, a `MemoryError` for terabytes, or a run that never ends. Each limit here is far beyond
any real test (docs/reliability.md lists them) and is checked where the value is first read,
the refusal naming the limit. A value within the limits that would still not fit in this
machine's memory is refused by `check_fits_memory` with an estimate, before the allocation.
"""
from __future__ import annotations

import os

from fullfield.drivers.errors import FormatError

__all__ = ["MAX_CHANNELS", "MAX_ELEMENTS", "MAX_FRAMES", "MAX_SAMPLES", "MAX_SAMPLE_RATE_HZ", "MAX_YAML_BYTES",
           "MAX_YAML_DEPTH", "MAX_YAML_NODES", "MEMORY_SHARE", "available_memory", "check_fits_memory",
           "describe_bytes"]

#: Highest DAQ sample rate, Hz (the fastest digitisers sample at a few GHz; a DAQ at 1 GHz is
#: already an oscilloscope, not a modal-test front end).
MAX_SAMPLE_RATE_HZ = 1e9
#: Most samples per DAQ channel (about 5.8 hours at 51.2 kHz).
MAX_SAMPLES = 1_000_000_000
#: Most DAQ channels in one record.
MAX_CHANNELS = 10_000
#: Most frames of a video (a Photron's memory holds at most a few million).
MAX_FRAMES = 100_000_000
#: Most elements of a beam model (the paper's model has 999; the update's dense matrices grow
#: with the square of this).
MAX_ELEMENTS = 10_000
#: Largest YAML file read (a model, channel map or config is a few kB).
MAX_YAML_BYTES = 4 * 1024 * 1024
#: Deepest nesting of mappings and lists in a YAML file.
MAX_YAML_DEPTH = 64
#: Most values in a YAML document once its aliases are expanded.
MAX_YAML_NODES = 200_000
#: The share of the memory available now that one allocation may take.
MEMORY_SHARE = 0.8


def available_memory() -> int | None:
    """The memory this process can still take, in bytes (None where it cannot be told).

    The smaller of the system's available memory (``MemAvailable`` of /proc/meminfo) and a
    cgroup limit less its usage, when one is set.

    Returns
    -------
    int or None
        Bytes, or None on a system that reports neither.
    """
    figures = []
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    figures.append(int(line.split()[1]) * 1024)
                    break
    except (OSError, ValueError, IndexError):
        pass
    for limit_file, usage_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                   ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                    "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            with open(limit_file, encoding="ascii") as fh:
                limit = fh.read().strip()
            with open(usage_file, encoding="ascii") as fh:
                usage = int(fh.read().strip())
        except (OSError, ValueError):
            continue
        if limit.isdigit() and int(limit) < 1 << 60:
            figures.append(max(int(limit) - usage, 0))
        break
    if not figures and hasattr(os, "sysconf"):
        try:
            figures.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (OSError, ValueError):
            pass
    return min(figures) if figures else None


def describe_bytes(n_bytes: float) -> str:
    """A byte count in words (``"7.3 TiB"``).

    Parameters
    ----------
    n_bytes : float
        A size in bytes.

    Returns
    -------
    str
        The size with a binary unit, three significant figures.
    """
    size = float(n_bytes)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(size) < 1024 or unit == "PiB":
            return f"{size:.3g} {unit}"
        size /= 1024
    return f"{size:.3g} PiB"  # pragma: no cover - the loop returns


def check_fits_memory(n_bytes: float, what: str, hint: str = "", error: type[Exception] = FormatError) -> None:
    """Refuse, before allocating it, an array that would not fit in the memory available now.

    Parameters
    ----------
    n_bytes : float
        The size the allocation would take, bytes.
    what : str
        What would be allocated, named in the message (``"data.h5: dataset '/acc' (3e12 samples)"``).
    hint : str
        What to do about it, appended to the message.
    error : exception type
        The error to raise (a `FormatError` for a file's contents, `ConfigError` for a setting).

    Raises
    ------
    FullfieldError
        Of type `error`: ``"<what> needs 7.3 TiB of memory; one allocation may take at most
        18.4 GiB here (80 % of the 23 GiB available)"``.
    """
    available = available_memory()
    if available is None or n_bytes <= MEMORY_SHARE * available:
        return
    raise error(f"{what} needs {describe_bytes(n_bytes)} of memory; one allocation may take at most "
                f"{describe_bytes(MEMORY_SHARE * available)} here ({100 * MEMORY_SHARE:.0f} % of the "
                f"{describe_bytes(available)} available)" + (f"; {hint}" if hint else ""))
