"""Universal file format dataset 58 time histories (pyuff).

A source in the channel map is a record's 0-based index in the file, or its ID line 1 (an index
wins over an ID line that happens to be digits). The rate comes from the abscissa increment
(uneven abscissae only when they are even after all), to the precision UFF writes it; the unit
is checked against the ordinate's units label. The headers are read first: each record's
declared length, its rate and the memory they need are checked before any samples are parsed.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.drivers.errors import ConfigError, FormatError
from fullfield.drivers.formats.channel_map import ChannelMap, ChannelSpec, check_unit
from fullfield.drivers.formats.daq_common import (
    RATE_LIMIT, RawChannel, check_length, check_record_fits, finite_number, one_line_reason, short_listing,
)
from fullfield.drivers.limits import MAX_SAMPLE_RATE_HZ, check_fits_memory

__all__ = ["is_uff58", "read_uff58"]


def is_uff58(head: bytes, suffix: str) -> bool:
    """Whether a file is a UFF file: its suffix ``.uff`` or ``.unv``, or else its first lines.

    A UFF file opens with a ``-1`` delimiter line, then the dataset number (``58``, ``58b``...).

    Parameters
    ----------
    head : bytes
        The file's first bytes (512, or fewer in a shorter file).
    suffix : str
        Its suffix, lower case (``".uff"``).

    Returns
    -------
    bool
    """
    if suffix in (".uff", ".unv"):
        return True
    lines = [ln.strip() for ln in head.decode("latin-1").splitlines() if ln.strip()]
    return len(lines) >= 2 and lines[0] == "-1" and lines[1].split()[0].rstrip("b").isdigit()


def read_uff58(path: Path, channel_map: ChannelMap, allow_external: bool = False) -> list[RawChannel]:
    """Read the dataset 58 records of a UFF file that the map names, as the file holds them.

    Parameters
    ----------
    path : Path
        The UFF file.
    channel_map : ChannelMap
        Each channel's source (a record's index or ID line 1) and unit.
    allow_external : bool
        Unused (a UFF file names no other files); taken so that every reader is called alike.

    Returns
    -------
    list of RawChannel
        One per entry of the map, in its order; the rate from the record's abscissa, with the
        precision its six significant digits give.

    Raises
    ------
    FormatError
        On a damaged file, one without dataset 58 records, a record that is not a time response,
        declares a length it does not hold or over `drivers.limits.MAX_SAMPLES`, has no usable
        or too high a rate or uneven abscissae, or a file or record that would not fit in memory.
    ConfigError
        On a source that is not a dataset 58 record of the file (the error lists them), an ID
        line shared by several records, or a units label that contradicts the map's unit.
    OSError
        When reading fails halfway (`daq_files.read_daq_file` words it as a FormatError).
    """
    import pyuff  # loaded only for UFF files

    # pyuff reads the whole file, then parses its text into Python floats: a few times its size.
    check_fits_memory(4.0 * path.stat().st_size, f"{path}: reading the UFF file ({path.stat().st_size} bytes)")
    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in np.atleast_1d(uff.get_set_types())]
        # Headers first: the declared length and rate are checked before any record's samples are parsed.
        headers = {i: _one(uff.read_sets(i, header_only=True)) for i, t in enumerate(types) if t == 58}
    except OSError:
        raise
    except Exception as exc:  # pyuff raises bare Exception, ValueError, IndexError on damaged records
        raise FormatError(f"{path}: damaged UFF file ({one_line_reason(exc)})") from exc
    if not headers:
        found = ", ".join(str(t) for t in sorted(set(types))) or "none"
        raise FormatError(f"{path}: no dataset 58 records (time histories) in the UFF file "
                          f"(dataset types found: {found})")
    exists = [f"{i} ({str(r.get('id1', '')).strip()!r})" for i, r in headers.items()]
    picked = []
    for spec in channel_map.channels:
        index = _uff_record(path, spec, types, headers, exists)
        head = headers[index]
        where = f"{path}: UFF record {index} ({str(head.get('id1', '')).strip()!r})"
        if int(head.get("func_type", 0)) not in (0, 1):
            raise FormatError(f"{where} is of function type {head.get('func_type')}, not a time response (1)")
        declared = finite_number(head.get("num_pts"))
        if declared is None or declared < 0 or declared != int(declared):
            raise FormatError(f"{where} declares {head.get('num_pts')!r} samples; a record holds a whole number")
        check_length(where, int(declared))
        if int(head.get("abscissa_spacing", 1)) == 1:
            _uff_rate(where, head)  # refused here, before the samples, when impossible
        picked.append((spec, index, where, int(declared)))
    check_record_fits(path, [n for *_, n in picked])
    out = []
    records: dict[int, dict] = {}
    for spec, index, where, declared in picked:
        if index not in records:
            try:
                records[index] = _one(uff.read_sets(index))
            except OSError:
                raise
            except Exception as exc:
                raise FormatError(f"{path}: damaged UFF file ({one_line_reason(exc)})") from exc
        rec = records[index]
        data = np.asarray(rec["data"])
        if data.ndim != 1 or data.dtype.kind not in "iuf":
            raise FormatError(f"{where} holds {data.dtype} values, not a real time history")
        if data.size != declared:
            raise FormatError(f"{where} declares {declared} samples but holds {data.size}: the record is "
                              "truncated or damaged")
        check_unit(path, spec, rec.get("ordinate_axis_units_lab"), "ordinate units label")
        rate, tol = _uff_rate(where, rec)
        out.append(RawChannel(data.astype(float), rate, f"abscissa of UFF record {index}", tol))
    return out


def _one(sets: Any) -> dict:
    # pyuff returns the dict itself for one set, a list for several.
    return sets[0] if isinstance(sets, list) else sets


def _uff_record(path: Path, spec: ChannelSpec, types: list[int], records: dict[int, dict],
                exists: list[str]) -> int:
    text = spec.source.strip()
    if text.isdigit():  # an index wins over an ID line that happens to be digits
        index = int(text)
        if index in records:
            return index
        if index < len(types):
            raise ConfigError(f"{path}: UFF record {index} (channel {spec.name!r}) is a dataset {types[index]}, "
                              f"not a dataset 58 time history; time histories: {short_listing(exists)}")
    else:
        hits = [i for i, r in records.items() if str(r.get("id1", "")).strip() == text]
        if len(hits) == 1:
            return hits[0]
        if len(hits) > 1:
            raise ConfigError(f"{path}: several UFF records have ID line 1 {text!r} (records "
                              f"{', '.join(map(str, hits))}); name channel {spec.name!r}'s by its index")
    raise ConfigError(f"{path}: no UFF record {spec.source!r} (channel {spec.name!r}); dataset 58 records "
                      f"(index and ID line 1): {short_listing(exists)}")


def _uff_rate(where: str, rec: Mapping) -> tuple[float, float]:
    """The record's sample rate, Hz, and its relative precision.

    UFF writes the abscissa increment (and uneven abscissae) as E13.5, six significant digits:
    1/5120 s is stored as 1.95313e-04, i.e. 5119.987 Hz. Any rate within that rounding agrees
    with the file; the shortest decimal among them is the one a lab sets on its DAQ.
    """
    if int(rec.get("abscissa_spacing", 1)) == 1:
        increment = finite_number(rec.get("abscissa_inc"))
    else:  # uneven spacing: usable only when it is even after all
        x = np.asarray(rec.get("x", []), dtype=float)
        steps = np.diff(x)
        if steps.size == 0 or not np.allclose(steps, steps[0], rtol=1e-4, atol=0):
            raise FormatError(f"{where} has unevenly spaced samples; fullfield needs one sample rate")
        increment = float((x[-1] - x[0]) / steps.size)
    if increment is None or not (math.isfinite(increment) and increment > 0):
        raise FormatError(f"{where} has abscissa increment {rec.get('abscissa_inc')!r}; it must be a "
                          "positive number of s")
    if increment < 1.0 / MAX_SAMPLE_RATE_HZ:
        raise FormatError(f"{where} has abscissa increment {increment:g} s, a sample rate over {RATE_LIMIT}")
    half_digit = 0.5e-5 * 10.0 ** math.floor(math.log10(increment))  # half a unit of the 6th digit
    rel_tol = 1.001 * half_digit / increment
    rate = 1.0 / increment
    for digits in range(1, 18):
        shortest = float(f"{rate:.{digits}g}")
        if abs(shortest - rate) <= rel_tol * rate:
            return shortest, rel_tol
    return rate, rel_tol
