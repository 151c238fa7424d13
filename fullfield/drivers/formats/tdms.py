"""NI TDMS DAQ files (npTDMS): a source is ``"group/channel"``.

The rate comes from a channel's ``wf_increment`` (or the map), its unit is checked against its
``unit_string``; ``wf_start_offset``, ``wf_trigger_offset`` and the like are not used (their
meaning varies between writers). The metadata is read first: each channel's length and the
memory they need are checked before any samples are read.

npTDMS logs what it finds wrong (a truncated segment, a wrong version, an unknown scaling) and
reads on, partly; here nothing is printed, and a file it warned about is refused, its first
warning quoted.
"""
from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from fullfield.drivers.errors import ConfigError, FormatError
from fullfield.drivers.formats.channel_map import ChannelMap, check_unit
from fullfield.drivers.formats.daq_common import (
    RATE_LIMIT, RawChannel, check_length, check_record_fits, finite_number, one_line_reason, short_listing,
)
from fullfield.drivers.limits import MAX_SAMPLE_RATE_HZ

__all__ = ["is_tdms", "read_tdms"]

_WARNING_CHARS = 200  # of a library's warning quoted in an error


def is_tdms(head: bytes, suffix: str) -> bool:
    """Whether a file is a TDMS file: its lead-in tag ``TDSm``, or else its suffix ``.tdms``.

    Parameters
    ----------
    head : bytes
        The file's first bytes (512, or fewer in a shorter file).
    suffix : str
        Its suffix, lower case (``".tdms"``).

    Returns
    -------
    bool
    """
    return head.startswith(b"TDSm") or suffix == ".tdms"


def read_tdms(path: Path, channel_map: ChannelMap, allow_external: bool = False) -> list[RawChannel]:
    """Read the channels of a TDMS file that the map names, as the file holds them.

    Parameters
    ----------
    path : Path
        The TDMS file.
    channel_map : ChannelMap
        Each channel's source (``"group/channel"``) and unit.
    allow_external : bool
        Unused (a TDMS file names no other files); taken so that every reader is called alike.

    Returns
    -------
    list of RawChannel
        One per entry of the map, in its order; the rate from ``wf_increment``, else None.

    Raises
    ------
    FormatError
        On a damaged file (npTDMS's first warning quoted), one holding no channels, a
        ``wf_increment`` that is not a positive number or is over the rate limit, samples other
        than real numbers, a channel over `drivers.limits.MAX_SAMPLES` or a record that would
        not fit in memory.
    ConfigError
        On a source that is not a channel of the file (the error lists them), or a
        ``unit_string`` that contradicts the map's unit.
    OSError
        When reading fails halfway (`daq_files.read_daq_file` words it as a FormatError).
    """
    from nptdms import TdmsFile  # loaded only for TDMS files, as the other vendor libraries

    # npTDMS logs what it finds wrong (a truncated segment, a bad version...) on its own stderr
    # handler and reads on, partly: caught here, and a file it warned about is refused.
    with _nptdms_warnings() as warned:
        try:
            tdms = TdmsFile.open(path)  # the metadata only: lengths and properties before samples
        except OSError:
            raise
        except Exception as exc:  # npTDMS reports a damaged file with ValueError, struct.error, KeyError...
            raise FormatError(f"{path}: damaged TDMS file ({one_line_reason(exc)}"
                              f"{_first_warning(warned, '; ')})") from exc
        with tdms:
            _refuse_warned(path, warned)
            channels = {f"{g.name}/{c.name}": c for g in tdms.groups() for c in g.channels()}
            if not channels:  # npTDMS stops quietly at a lead-in cut short
                raise FormatError(f"{path}: the TDMS file holds no channels: it is empty or damaged")
            picked = []
            for spec in channel_map.channels:
                channel = channels.get(spec.source)
                if channel is None:
                    raise ConfigError(f"{path}: no channel {spec.source!r} (channels: "
                                      f"{short_listing(list(channels))}); the source of channel {spec.name!r} "
                                      "in the channel map")
                props = channel.properties
                check_unit(path, spec, props.get("unit_string"), "unit_string")
                rate = None
                if "wf_increment" in props:
                    increment = finite_number(props["wf_increment"])
                    if increment is None or not increment > 0:
                        raise FormatError(f"{path}: channel {spec.source!r} has wf_increment "
                                          f"{props['wf_increment']!r}; it must be a positive number of s")
                    if increment < 1.0 / MAX_SAMPLE_RATE_HZ:
                        raise FormatError(f"{path}: channel {spec.source!r} has wf_increment {increment:g} s, a "
                                          f"sample rate over {RATE_LIMIT}")
                    rate = 1.0 / increment
                # wf_start_offset, wf_trigger_offset...: their meaning varies between writers; not used.
                check_length(f"{path}: channel {spec.source!r} (channel {spec.name!r})", len(channel))
                picked.append((spec, channel, rate))
            check_record_fits(path, [len(channel) for _, channel, _ in picked])
            out = []
            for spec, channel, rate in picked:
                try:
                    data = np.asarray(channel[:])
                except Exception as exc:  # as above: npTDMS's own errors on a damaged segment
                    raise FormatError(f"{path}: channel {spec.source!r} cannot be read ({one_line_reason(exc)}"
                                      f"{_first_warning(warned, '; ')})") from exc
                _refuse_warned(path, warned)
                if data.ndim != 1 or data.dtype.kind not in "iuf":
                    raise FormatError(f"{path}: channel {spec.source!r} holds {data.dtype} values, not real numbers")
                out.append(RawChannel(data.astype(float), rate, f"property wf_increment of {spec.source!r}"))
    return out


@contextmanager
def _nptdms_warnings() -> Iterator[list[str]]:
    """Catch what npTDMS logs while the block runs: nothing is printed; its warnings are listed.

    npTDMS logs through `logging`, to loggers named ``nptdms.<module>`` that each carry their
    own stderr handler, so a handler added above them would not stop the printing: a filter on
    each of those loggers drops their records (after noting the warnings).
    """
    caught: list[str] = []

    class _Catch(logging.Filter):
        def filter(self, record: logging.LogRecord) -> bool:
            if record.levelno >= logging.WARNING:
                try:
                    caught.append(record.getMessage())
                except Exception:  # a malformed log call: its template is still a clue
                    caught.append(str(record.msg))
            return False

    catch = _Catch()
    names = [name for name in list(logging.root.manager.loggerDict)
             if name == "nptdms" or name.startswith("nptdms.")]
    loggers = [logging.getLogger(name) for name in names]
    for logger in loggers:
        logger.addFilter(catch)
    try:
        yield caught
    finally:
        for logger in loggers:
            logger.removeFilter(catch)


def _first_warning(warned: list[str], lead: str = "") -> str:
    """The first of `warned`, on one line and cut to `_WARNING_CHARS`, after `lead`; "" when none."""
    if not warned:
        return ""
    text = " ".join(warned[0].split())
    if len(text) > _WARNING_CHARS:
        text = text[:_WARNING_CHARS - 3] + "..."
    return f"{lead}npTDMS: {text}"


def _refuse_warned(path: Path, warned: list[str]) -> None:
    # A warning is npTDMS reading past damage (a truncated segment, a wrong version, an unknown
    # scaling): what it returns would be partial or wrong, so the file is refused.
    if warned:
        raise FormatError(f"{path}: damaged TDMS file ({_first_warning(warned)})")
