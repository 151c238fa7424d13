"""The default lab's results, kept from before the code moved (issue 29), and equal after every move.

``tests/data/golden/short_lab.json`` is a fingerprint of ``results.h5`` of the shared short
virtual-lab session (`tests.conftest.short_session`) analysed with `FAST_ANALYSIS`: every
attribute of ``/summary`` and of each stage's group, and every dataset of ``/stages`` (its
shape, dtype, and its values where it is small; for a long record its sum, its sum of squares
and a hundred samples spread over it). It was written by the code as it was before the house
was rearranged (`write_golden`), and written anew on purpose once since, when issue 30 changed
the numerics (the band and modes from the data, each shape weighted by its noise, the
covariance read off the residuals, the headline figures); any reorganisation that changes no
numerics must give it back.

The comparison allows 1e-9 relative: a numba kernel compiled afresh and one loaded from its
cache round differently (4e-16 px, README "Scale"), and a fresh clone compiles afresh.

    python -m tests.test_golden SESSION.h5     # write the fingerprint anew (only on purpose)
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from tests.conftest import FAST_ANALYSIS

pytestmark = pytest.mark.slow

GOLDEN = Path(__file__).resolve().parent / "data" / "golden" / "short_lab.json"
#: Datasets up to this many values are kept whole; longer ones by their statistics and samples.
WHOLE = 2000
SAMPLES = 100
#: Attributes that differ between two runs of the same analysis (who, when, which run).
VOLATILE = {"run_id", "input", "settings", "key"}


def _plain(value: Any) -> Any:
    """An attribute's value as JSON holds it."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.dtype.kind in "OSU" else _numbers(value)
    if isinstance(value, (np.generic,)):
        return _plain(value.item())
    if isinstance(value, float) and not np.isfinite(value):
        return repr(value)
    return value


def _numbers(array: np.ndarray) -> Any:
    """Numbers as JSON holds them (NaN and infinities as text)."""
    flat = np.asarray(array)
    if flat.dtype.kind == "c":
        return {"real": _numbers(flat.real), "imag": _numbers(flat.imag)}
    if flat.dtype.kind == "b":
        return flat.tolist()
    values = flat.astype(float).tolist()

    def clean(v):
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v if np.isfinite(v) else repr(v)

    return clean(values)


def fingerprint(results: Path) -> dict[str, Any]:
    """The fingerprint of a ``results.h5``: attributes and datasets of /summary and /stages."""
    out: dict[str, Any] = {}
    with h5py.File(results, "r") as h5:
        def visit(name: str, obj: Any) -> None:
            if isinstance(obj, h5py.Dataset):
                data = obj[()]
                entry: dict[str, Any] = {"shape": list(data.shape) if hasattr(data, "shape") else [],
                                         "dtype": str(obj.dtype)}
                if obj.dtype.kind in "OSU":
                    entry["values"] = _plain(np.asarray(data))
                elif np.size(data) <= WHOLE:
                    entry["values"] = _numbers(data)
                else:
                    finite = np.asarray(data, dtype=complex if obj.dtype.kind == "c" else float).ravel()
                    picks = np.linspace(0, finite.size - 1, SAMPLES).round().astype(int)
                    entry["sum"] = _numbers(np.nansum(finite))
                    entry["sum_squares"] = _numbers(np.nansum(np.abs(finite) ** 2))
                    entry["nan"] = int(np.isnan(finite).sum())
                    entry["samples"] = _numbers(finite[picks])
                out[obj.name] = entry
            attrs = {k: _plain(v) for k, v in obj.attrs.items() if k not in VOLATILE
                     and not (isinstance(obj, h5py.Dataset) and k in ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS",
                                                                        "NAME"))}
            if attrs:
                out[f"{obj.name}@"] = attrs

        for top in ("summary", "stages"):
            if top in h5:
                visit(top, h5[top])
                h5[top].visititems(visit)
    return out


def _close(expected: Any, got: Any, where: str, rtol: float = 1e-9, atol: float = 1e-300) -> list[str]:
    """Where `got` differs from `expected` beyond round-off."""
    if isinstance(expected, dict) and isinstance(got, dict):
        diffs = [f"{where}: keys {sorted(set(expected) ^ set(got))} differ"] if set(expected) != set(got) else []
        return diffs + [d for k in expected if k in got for d in _close(expected[k], got[k], f"{where}/{k}", rtol)]
    if isinstance(expected, list) and isinstance(got, list):
        if len(expected) != len(got):
            return [f"{where}: length {len(got)}, was {len(expected)}"]
        return [d for i, (a, b) in enumerate(zip(expected, got)) for d in _close(a, b, f"{where}[{i}]", rtol)][:5]
    if isinstance(expected, (int, float)) and isinstance(got, (int, float)) and not isinstance(expected, bool):
        if not np.isclose(got, expected, rtol=rtol, atol=atol):
            return [f"{where}: {got!r}, was {expected!r}"]
        return []
    return [] if expected == got else [f"{where}: {got!r}, was {expected!r}"]


def write_golden(session: Path, folder: Path) -> dict[str, Any]:
    """Analyse `session` with the fast settings into `folder` and return its fingerprint."""
    from fullfield.analysis.pipeline.cli import main as analyze_main

    assert analyze_main([str(session), "--out", str(folder), *FAST_ANALYSIS]) == 0
    return fingerprint(folder / "results.h5")


def test_the_default_lab_gives_the_results_it_gave_before_the_move(short_session, tmp_path):
    expected = json.loads(GOLDEN.read_text(encoding="utf-8"))
    got = json.loads(json.dumps(write_golden(short_session, tmp_path / "res")))
    diffs = _close(expected, got, "results.h5")
    assert not diffs, "\n".join(diffs[:20])
    assert len(expected) > 50          # the fingerprint holds every stage, not a handful of values


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(json.dumps(write_golden(Path(sys.argv[1]), Path(tmp) / "res"), indent=0, sort_keys=True),
                          encoding="utf-8")
    print(f"wrote {GOLDEN}")
