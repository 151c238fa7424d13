"""The fuzz suite: settings, models and session files made wrong in every way hypothesis finds.

The promise under test: whatever the bytes or values, reading refuses with an error of the
package's family (`FullfieldError`: one line, naming the key or the file), or gives records
every later stage can trust (finite positive rates and scales, indices inside the records,
sensors on the beam, a valid model). Never another exception, never a silently wrong value.
Counts of examples are in `docs/reliability.md`.
"""
from __future__ import annotations

import itertools
import math
import os
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from fullfield.analysis.pipeline import AnalysisSettings, parse_settings, settings_yaml
from fullfield.analysis.pipeline.inputs import load_session
from fullfield.analysis.pipeline.offline import read_model
from fullfield.drivers.errors import FullfieldError

#: 300 examples per test, the same ones each run (fixed seed); FULLFIELD_FUZZ_EXAMPLES=N draws N new ones.
CAMPAIGN = os.environ.get("FULLFIELD_FUZZ_EXAMPLES")
FUZZ = settings(max_examples=int(CAMPAIGN or 300), derandomize=CAMPAIGN is None, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
                database=None)

# -- values of every kind, the hostile ones over-represented --------------------------
NUMBERS = st.one_of(
    st.sampled_from([0, -1, 1, 2, 10 ** 9, -(10 ** 12), 0.0, -0.0, 0.5, 0.7, 1e-300, 1e300,
                     math.inf, -math.inf, math.nan]),
    st.integers(-10 ** 6, 10 ** 6), st.floats(allow_nan=True, allow_infinity=True),
)
TEXTS = st.one_of(st.sampled_from(["", "auto", "none", "free-free", "glued", "y", "x", "unitary", "1e3", "nan",
                                   "null", "[]", "{}", "-", "\u00e9", "a" * 300]), st.text(max_size=20))
SCALARS = st.one_of(NUMBERS, TEXTS, st.booleans(), st.none())
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4), st.dictionaries(st.text(max_size=5), SCALARS, max_size=2))


def _setting_defaults() -> dict[str, object]:
    tree = yaml.safe_load(settings_yaml(AnalysisSettings()))
    return {f"{section}.{key}": value for section, keys in tree.items() for key, value in keys.items()}


SETTING_DEFAULTS = _setting_defaults()
SETTING_KEYS = list(SETTING_DEFAULTS)


def _near_default(key: str) -> st.SearchStrategy:
    """Values a user would plausibly write for `key`: its default, halved, doubled, one more."""
    value = SETTING_DEFAULTS[key]
    if isinstance(value, bool):
        return st.booleans()
    if isinstance(value, int):
        return st.sampled_from([value, value + 1, max(value - 1, 0), 2 * value])
    if isinstance(value, float):
        return st.sampled_from([value, value / 2, 2 * value, 10 * value])
    return st.just(value)


OVERRIDE = st.one_of(
    st.sampled_from(SETTING_KEYS).flatmap(lambda key: st.tuples(st.just(key), _near_default(key))),
    st.tuples(st.one_of(st.sampled_from(SETTING_KEYS), st.text(max_size=12)), VALUES),
)


@FUZZ
@given(st.lists(OVERRIDE, min_size=1, max_size=3))
def test_settings_overrides_are_parsed_or_refused_in_the_family(overrides):
    pairs = [f"{key}={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"
             for key, value in overrides]
    try:
        parsed = parse_settings("", "<fuzz>", pairs)
    except FullfieldError as exc:
        assert str(exc) and "\n" not in str(exc).strip()
        event("refused")
        return
    event("accepted")
    # What is accepted means what it says: the same settings when written and read back.
    assert parse_settings(settings_yaml(parsed), "<again>") == parsed


MODEL = {"length": 0.5, "height": 0.015, "width": 0.01, "E": 1.9e11, "density": 7400.0, "supports": "free-free"}


@FUZZ
@given(st.one_of(
    st.dictionaries(st.sampled_from([*MODEL, "poisson", "n_elements", "theory", "point_masses", "notch", "colour"]),
                    VALUES, max_size=4).map(lambda changes: {**MODEL, **changes}),
    VALUES,
))
def test_model_files_are_read_or_refused_in_the_family(tmp_path_factory, model):
    path = tmp_path_factory.mktemp("model", numbered=True) / "model.yaml"
    path.write_text(yaml.safe_dump(model))
    try:
        spec = read_model(path)
    except FullfieldError as exc:
        assert str(exc).startswith(str(path)) or str(path) in str(exc)
        event("refused")
        return
    event("accepted")
    assert spec.length > 0 and spec.height > 0 and spec.width > 0 and spec.E > 0 and spec.density > 0
    assert all(math.isfinite(v) for v in (spec.length, spec.height, spec.width, spec.E, spec.density))
    assert 0 <= spec.poisson < 0.5


# -- session files ---------------------------------------------------------------------
#: The attributes a reader trusts (the header, provenance and /truth are descriptive).
SESSION_ATTRS = [
    ("/", "schema_version"), ("/", "complete"),
    ("camera", "fps"), ("camera", "mm_per_px"), ("camera", "trigger_frame"), ("camera", "effective_bits"),
    ("camera", "source"), ("camera", "complete"),
    ("daq", "sample_rate"), ("daq", "trigger_index"), ("daq", "channel_sensitivity"), ("daq", "channel_position"),
    ("daq", "channel_kind"), ("daq", "channel_name"), ("daq", "channel_unit"), ("daq", "channel_direction"),
    ("daq", "complete"),
    ("structure", "length"), ("structure", "height"), ("structure", "width"), ("structure", "E"),
    ("structure", "density"), ("structure", "poisson"), ("structure", "supports"), ("structure", "n_elements"),
    ("structure", "theory"), ("structure", "yaml"),
    ("trigger", "time"), ("trigger", "level"), ("trigger", "source"), ("trigger", "double_hit"),
]
ARRAYS = st.one_of(
    st.lists(NUMBERS, min_size=0, max_size=4).map(lambda v: np.asarray(v, float)),
    st.lists(st.text(max_size=6), min_size=1, max_size=4).map(lambda v: np.asarray(v, dtype=h5py.string_dtype())),
    st.just(np.asarray([1 + 2j])),
)


@pytest.fixture(scope="module")
def fuzz_folder(short_session, tmp_path_factory) -> Path:
    """A folder with the short session's video hard-linked in (copies of the session go beside it)."""
    folder = tmp_path_factory.mktemp("fuzz")
    for suffix in (".cihx", ".mraw"):
        source = short_session.with_suffix(suffix)
        try:
            os.link(source, folder / source.name)
        except OSError:
            shutil.copy2(source, folder / source.name)
    return folder


_copies = itertools.count()


@pytest.mark.slow
@FUZZ
@given(st.lists(st.tuples(st.sampled_from(SESSION_ATTRS), st.one_of(SCALARS, ARRAYS)), min_size=1, max_size=3))
def test_session_files_with_changed_values_are_read_right_or_refused(short_session, fuzz_folder, changes):
    path = fuzz_folder / f"s{next(_copies)}.h5"
    shutil.copyfile(short_session, path)
    with h5py.File(path, "a") as h5:
        for (group, name), value in changes:
            target = h5[group]
            if value is None:
                target.attrs.pop(name, None)
                continue
            try:
                target.attrs[name] = value
            except (TypeError, ValueError):
                assume(False)  # a value HDF5 cannot hold (a NUL in a string): no file to read
    try:
        inputs = load_session(path)
    except FullfieldError as exc:
        assert str(exc)
        event("refused")
        return
    event("accepted")
    with inputs:
        _assert_trustworthy(inputs)
    path.unlink()


def _assert_trustworthy(inputs) -> None:
    video, daq, spec = inputs.video, inputs.daq, inputs.structure
    assert math.isfinite(video.fps) and video.fps > 0
    assert video.mm_per_px is None or (math.isfinite(video.mm_per_px) and video.mm_per_px > 0)
    n_frames = video.frames.shape[0]
    assert isinstance(video.trigger_frame, int) and 0 <= video.trigger_frame <= n_frames
    assert 1 <= video.effective_bits <= 16
    assert math.isfinite(daq.sample_rate) and 0 < daq.sample_rate < 1e9
    assert isinstance(daq.trigger_index, int) and 0 <= daq.trigger_index <= daq.data.shape[1]
    assert np.isrealobj(daq.data) and daq.data.shape[0] == len(daq.channels)
    for c in daq.channels:
        assert math.isfinite(c.sensitivity) and c.sensitivity > 0
        assert c.position is None or 0 <= c.position <= spec.length
        assert c.kind in ("force", "acceleration", "velocity", "displacement", "other"), c.kind
    assert spec.length > 0 and spec.height > 0 and 0 <= spec.poisson < 0.5


@pytest.mark.slow
@FUZZ
@given(st.data())
def test_a_flipped_byte_in_the_recorded_samples_is_always_found(short_session, fuzz_folder, data):
    path = fuzz_folder / f"f{next(_copies)}.h5"
    shutil.copyfile(short_session, path)
    with h5py.File(path, "r") as h5:
        dataset = h5["daq/data"]
        chunks = [dataset.id.get_chunk_info(i) for i in range(dataset.id.get_num_chunks())]
        original = dataset[()]
    chunk = data.draw(st.sampled_from(chunks))
    offset = chunk.byte_offset + data.draw(st.integers(0, chunk.size - 1))
    bit = data.draw(st.integers(0, 7))
    with open(path, "r+b") as fh:
        fh.seek(offset)
        byte = fh.read(1)[0]
        fh.seek(offset)
        fh.write(bytes([byte ^ (1 << bit)]))
    try:
        with load_session(path) as inputs:
            samples = np.asarray(inputs.daq.data)
    except FullfieldError as exc:
        assert "checksum" in str(exc) or "damaged" in str(exc), str(exc)
        event("found")
    else:
        np.testing.assert_array_equal(samples, original)   # never a changed sample read silently
        event("read unchanged")
    path.unlink()
