"""Foreign DAQ files: each written by its own library (h5py, npTDMS, pyuff, our session writer),
read back through a channel map into SI units in the structure frame."""
from __future__ import annotations

import h5py
import numpy as np
import pytest
import pyuff
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

from fullfield.drivers.formats.channel_map import ChannelMap, ChannelSpec, load_channel_map, parse_channel_map
from fullfield.drivers.formats.daq_files import ForeignDaq, read_daq_file
from fullfield.drivers.errors import ArgumentError, ConfigError, FormatError
from fullfield.drivers.records import ChannelInfo, DaqRecord
from fullfield.drivers.session import write_session

FS = 5120.0
N = 2048
G = 9.80665


def _signals(seed: int = 7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A hammer's half-sine pulse (N) and two decaying sines (m/s^2, +y), fixed seed."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / FS
    force = np.where((t >= 0.02) & (t < 0.021), 150.0 * np.sin(np.pi * (t - 0.02) / 0.001), 0.0)
    force += rng.normal(scale=0.05, size=N)
    decay = np.exp(-30.0 * np.clip(t - 0.02, 0.0, None)) * (t >= 0.02)
    acc1 = 40.0 * decay * np.sin(2 * np.pi * 320.0 * (t - 0.02)) + rng.normal(scale=0.01, size=N)
    acc2 = -25.0 * decay * np.sin(2 * np.pi * 880.0 * (t - 0.02)) + rng.normal(scale=0.01, size=N)
    return force, acc1, acc2


FORCE, ACC1, ACC2 = _signals()
SENS = 0.00102  # V per m/s^2 (10 mV/g)


def _entry(**kw) -> dict:
    base = {"source": "/force", "name": "force", "kind": "force", "unit": "N", "position": 0.1,
            "direction": "+y"}
    return {**base, **kw}


def _three(sources: tuple[str, str, str], **top) -> ChannelMap:
    """Force stored in kN; acc1 in g, mounted down (-y); acc2 in volts."""
    return parse_channel_map({**top, "channels": [
        _entry(source=sources[0], unit="kN"),
        _entry(source=sources[1], name="acc1", kind="acceleration", unit="g", direction="-y"),
        _entry(source=sources[2], name="acc2", kind="acceleration", unit="V", sensitivity=SENS, position=0.3),
    ]})


def _stored() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three signals as a foreign DAQ stores them: kN, g of a down-pointing sensor, V."""
    return FORCE / 1e3, -ACC1 / G, ACC2 * SENS


def _check_three(daq: ForeignDaq) -> None:
    rec = daq.record
    assert rec.data.shape == (3, N)
    np.testing.assert_allclose(rec.channel("force"), FORCE, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rec.channel("acc1"), ACC1, rtol=1e-9, atol=1e-9)  # negated back to +y
    np.testing.assert_allclose(rec.channel("acc2"), ACC2, rtol=1e-9, atol=1e-9)
    assert rec.sample_rate == pytest.approx(FS, rel=1e-12)
    assert [c.unit for c in rec.channels] == ["N", "m/s^2", "m/s^2"]
    assert [c.position for c in rec.channels] == [0.1, 0.1, 0.3]
    assert [c.direction for c in rec.channels] == ["+y", "-y", "+y"]
    assert rec.channels[2].sensitivity == SENS and rec.channels[0].sensitivity == 1.0


# -- HDF5 ----------------------------------------------------------------------
def _h5_per_channel(path, lengths=(N, N, N), rates=(FS, FS, FS)):
    f, a1, a2 = _stored()
    with h5py.File(path, "w") as h5:
        for name, data, n, rate in zip(("force", "acc1", "acc2"), (f, a1, a2), lengths, rates):
            h5.create_dataset(name, data=data[:n]).attrs["sample_rate"] = rate
    return path


def test_hdf5_one_dataset_per_channel(tmp_path):
    daq = read_daq_file(_h5_per_channel(tmp_path / "lab.h5"), _three(("/force", "/acc1", "/acc2")))
    assert daq.format == "hdf5" and daq.source == str(tmp_path / "lab.h5")
    _check_three(daq)
    assert daq.trigger_source is None and daq.record.trigger_index == 0  # nobody said: never guessed


def test_hdf5_2d_columns_rate_in_map_and_trigger_stated(tmp_path):
    path = tmp_path / "matrix.mat73"  # content decides, not the suffix
    with h5py.File(path, "w") as h5:
        h5.create_dataset("data", data=np.column_stack(_stored()))  # (n_samples, 3)
    channel_map = _three(("/data", "/data", "/data"), sample_rate=FS, trigger_sample=102)
    channel_map = ChannelMap(tuple(ChannelSpec(**{**vars(s), "column": i}) for i, s in enumerate(channel_map.channels)),
                             sample_rate=FS, trigger_sample=102)
    daq = read_daq_file(path, channel_map)
    _check_three(daq)
    assert daq.trigger_source == "stated" and daq.record.trigger_index == 102
    later = read_daq_file(path, channel_map, trigger_sample=300)  # the argument wins over the map
    assert later.trigger_source == "stated" and later.record.trigger_index == 300


def test_hdf5_rows_as_channels_and_dt_on_the_root(tmp_path):
    path = tmp_path / "rows.h5"
    with h5py.File(path, "w") as h5:
        h5.attrs["dt"] = 1.0 / FS
        h5.create_dataset("/raw/y", data=np.vstack(_stored()))  # (3, n_samples): the longer axis is samples
    specs = _three(("/raw/y",) * 3).channels
    daq = read_daq_file(path, ChannelMap(tuple(ChannelSpec(**{**vars(s), "column": i}) for i, s in enumerate(specs))))
    _check_three(daq)


def test_hdf5_errors_name_the_source_and_what_exists(tmp_path):
    path = _h5_per_channel(tmp_path / "lab.h5")
    with pytest.raises(ConfigError, match=r"no dataset '/Force' \(channel 'force'; datasets: /acc1, /acc2, /force\)"):
        read_daq_file(path, _three(("/Force", "/acc1", "/acc2")))
    with pytest.raises(ConfigError, match=r"lab\.h5: a hdf5 DAQ file needs a channel map .*channels: source, name"):
        read_daq_file(path)
    with pytest.raises(ConfigError, match=r"is 2-D|1-D; column is only"):
        read_daq_file(path, ChannelMap((ChannelSpec("/force", "force", "force", "N", 0.1, "+y", column=0),)))


def test_hdf5_mismatched_lengths_and_rates(tmp_path):
    short = _h5_per_channel(tmp_path / "short.h5", lengths=(N, N - 5, N))
    with pytest.raises(FormatError, match=rf"differ in length: force {N} samples, acc1 {N - 5} samples"):
        read_daq_file(short, _three(("/force", "/acc1", "/acc2")))
    mixed = _h5_per_channel(tmp_path / "mixed.h5", rates=(FS, FS, 2 * FS))
    with pytest.raises(FormatError, match=r"differ in sample rate: force 5120 Hz, acc1 5120 Hz, acc2 10240 Hz"):
        read_daq_file(mixed, _three(("/force", "/acc1", "/acc2")))
    with pytest.raises(ConfigError, match=r"sampled at 5120 Hz by the file .* channel map says sample_rate 5000 Hz"):
        read_daq_file(_h5_per_channel(tmp_path / "lab.h5"), _three(("/force", "/acc1", "/acc2"), sample_rate=5000.0))


def test_hdf5_without_a_rate_says_where_it_looked(tmp_path):
    path = tmp_path / "bare.h5"
    with h5py.File(path, "w") as h5:
        h5["force"] = FORCE
    channel_map = parse_channel_map({"channels": [_entry()]})
    with pytest.raises(ConfigError, match=r"no sample rate for channel 'force' \(looked for attributes "
                                          r"sample_rate, fs, sampling_rate, dt on '/force' and on the file root\)"):
        read_daq_file(path, channel_map)
    assert read_daq_file(path, ChannelMap(channel_map.channels, sample_rate=FS)).record.sample_rate == FS


def test_nan_samples_name_the_channel(tmp_path):
    path = tmp_path / "nan.h5"
    bad = FORCE.copy()
    bad[17] = np.nan
    with h5py.File(path, "w") as h5:
        h5.attrs["fs"] = FS
        h5["f"] = bad
    with pytest.raises(FormatError, match=r"channel 'force' \(source '/f'\) holds 1 NaN or infinite samples, "
                                          r"the first at sample 17"):
        read_daq_file(path, parse_channel_map({"channels": [_entry(source="/f")]}))


def test_out_of_range_trigger(tmp_path):
    path = _h5_per_channel(tmp_path / "lab.h5")
    with pytest.raises(ArgumentError, match=rf"trigger_sample={N} is outside the record's {N} samples"):
        read_daq_file(path, _three(("/force", "/acc1", "/acc2")), trigger_sample=N)
    with pytest.raises(ArgumentError, match=r"the channel map's trigger_sample 99999 is outside"):
        read_daq_file(path, _three(("/force", "/acc1", "/acc2"), trigger_sample=99999))
    with pytest.raises(ArgumentError, match=r"integer >= 0"):
        read_daq_file(path, _three(("/force", "/acc1", "/acc2")), trigger_sample=-1)


# -- TDMS ----------------------------------------------------------------------
MAP_YAML = """\
sample_rate: 5.12e3       # YAML 1.2 float: a number, and the same as the file's
channels:
  - {source: Untitled/Kraft, name: force, kind: force, unit: kN, position: 0.1, direction: "+y"}
  - {source: Untitled/Beschl1, name: acc1, kind: acceleration, unit: g, position: 0.1, direction: -y}
  - source: Untitled/Beschl2
    name: acc2
    kind: acceleration
    unit: V
    sensitivity: 0.00102
    position: 0.3
    direction: +y
"""


def _tdms(path, force_unit="kN"):
    f, a1, a2 = _stored()
    props = {"wf_increment": 1.0 / FS, "wf_start_offset": -0.02, "wf_trigger_offset": 0.02}
    with TdmsWriter(path) as writer:
        writer.write_segment([
            RootObject(properties={"name": "Schlagversuch"}),
            GroupObject("Untitled"),
            ChannelObject("Untitled", "Kraft", f, properties={**props, "unit_string": force_unit}),
            ChannelObject("Untitled", "Beschl1", a1, properties={**props, "unit_string": "g"}),
            ChannelObject("Untitled", "Beschl2", a2, properties={**props, "unit_string": "Volts"}),
        ])
    return path


def test_tdms_through_a_yaml_map(tmp_path):
    (tmp_path / "map.yaml").write_text(MAP_YAML)
    channel_map = load_channel_map(tmp_path / "map.yaml")
    assert channel_map.sample_rate == 5120.0
    daq = read_daq_file(_tdms(tmp_path / "daq.tdms"), channel_map)
    assert daq.format == "tdms"
    _check_three(daq)
    assert daq.trigger_source is None  # wf_trigger_offset is in the file, but its meaning is not ours to guess
    stated = read_daq_file(tmp_path / "daq.tdms", channel_map, trigger_sample=102)
    assert stated.trigger_source == "stated" and stated.record.trigger_index == 102


def test_tdms_by_content_whatever_its_name(tmp_path):
    _tdms(tmp_path / "daq.tdms")
    (tmp_path / "daq.dat").write_bytes((tmp_path / "daq.tdms").read_bytes())
    (tmp_path / "map.yaml").write_text(MAP_YAML)
    assert read_daq_file(tmp_path / "daq.dat", load_channel_map(tmp_path / "map.yaml")).format == "tdms"


def test_tdms_missing_channel_and_contradicting_unit(tmp_path):
    path = _tdms(tmp_path / "daq.tdms")
    (tmp_path / "map.yaml").write_text(MAP_YAML.replace("Untitled/Kraft", "Untitled/Force"))
    with pytest.raises(ConfigError, match=r"daq\.tdms: no channel 'Untitled/Force' \(channels: Untitled/Kraft, "
                                          r"Untitled/Beschl1, Untitled/Beschl2\)"):
        read_daq_file(path, load_channel_map(tmp_path / "map.yaml"))
    (tmp_path / "map.yaml").write_text(MAP_YAML.replace("unit: kN", "unit: N"))
    with pytest.raises(ConfigError, match=r"'Untitled/Kraft' \('force'\) is in 'kN' by the file's unit_string, "
                                          r"but the channel map says 'N'"):
        read_daq_file(path, load_channel_map(tmp_path / "map.yaml"))
    with pytest.raises(ConfigError, match=r"daq\.tdms: a tdms DAQ file needs a channel map"):
        read_daq_file(path)


# -- UFF -----------------------------------------------------------------------
def _uff(path):
    f, a1, a2 = _stored()
    t = np.arange(N) / FS
    nodes = pyuff.prepare_15(node_nums=[1, 2], def_cs=[0, 0], disp_cs=[0, 0], color=[1, 1],
                             x=[0.1, 0.3], y=[0.0, 0.0], z=[0.0, 0.0])
    sets = [nodes]
    for id1, data, unit in (("Hammer", f, "kN"), ("Acc 1", a1, "g"), ("Acc 2", a2, "NONE")):
        sets.append(pyuff.prepare_58(
            binary=0, id1=id1, func_type=1, rsp_node=1, rsp_dir=2, ref_node=1, ref_dir=2, data=data, x=t,
            abscissa_spacing=1, abscissa_spec_data_type=17, ordinate_spec_data_type=0,
            orddenom_spec_data_type=0, ordinate_axis_units_lab=unit))
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    return path


def test_uff_records_by_index_and_by_id_line(tmp_path):
    path = _uff(tmp_path / "hit.uff")
    channel_map = parse_channel_map({"channels": [
        _entry(source=1, unit="kN"),  # record 0 is the nodes (dataset 15): indices count every record
        _entry(source="Acc 1", name="acc1", kind="acceleration", unit="g", direction="-y"),
        _entry(source="3", name="acc2", kind="acceleration", unit="V", sensitivity=SENS, position=0.3),
    ]})
    daq = read_daq_file(path, channel_map)
    assert daq.format == "uff"
    _check_three(daq)
    assert daq.trigger_source is None


def test_uff_by_content_and_missing_records(tmp_path):
    path = _uff(tmp_path / "hit.uff")
    renamed = tmp_path / "hit.txt"
    renamed.write_bytes(path.read_bytes())
    one = {"channels": [_entry(source="Hammer", unit="kN")]}
    assert read_daq_file(renamed, parse_channel_map(one)).format == "uff"
    with pytest.raises(ConfigError, match=r"no UFF record 'Hamer' \(channel 'force'\); dataset 58 records "
                                          r"\(index and ID line 1\): 1 \('Hammer'\), 2 \('Acc 1'\), 3 \('Acc 2'\)"):
        read_daq_file(path, parse_channel_map({"channels": [_entry(source="Hamer", unit="kN")]}))
    with pytest.raises(ConfigError, match=r"UFF record 0 \(channel 'force'\) is a dataset 15, not a dataset 58"):
        read_daq_file(path, parse_channel_map({"channels": [_entry(source=0, unit="kN")]}))
    with pytest.raises(ConfigError, match=r"is in 'kN' by the file's ordinate units label, but the channel map says 'N'"):
        read_daq_file(path, parse_channel_map({"channels": [_entry(source="Hammer")]}))


# -- session files ---------------------------------------------------------------
def test_session_file_reads_its_own_channels_and_trigger(tmp_path):
    record = DaqRecord(np.vstack([FORCE, ACC1]), FS, (ChannelInfo("force", "force", "N", 0.0023, 0.1),
                                                      ChannelInfo("acc1", "acceleration", "m/s^2", 0.01, 0.1)),
                       trigger_index=102)
    path = write_session(tmp_path / "test.h5", daq=record, video=None, trigger=None, structure={"length": 0.5})
    daq = read_daq_file(path)
    assert daq.format == "session" and daq.trigger_source == "file" and daq.record.trigger_index == 102
    np.testing.assert_array_equal(daq.record.data, record.data)
    assert daq.record.channels == record.channels and daq.record.sample_rate == FS
    stated = read_daq_file(path, trigger_sample=7)
    assert stated.trigger_source == "stated" and stated.record.trigger_index == 7
    with pytest.raises(ArgumentError, match=r"describes its own channels; call read_daq_file without a channel map"):
        read_daq_file(path, parse_channel_map({"channels": [_entry()]}))


# -- files that are none of these --------------------------------------------------
def test_missing_unknown_and_damaged_files(tmp_path):
    channel_map = parse_channel_map({"channels": [_entry()]})
    with pytest.raises(FormatError, match=r"nowhere\.h5: DAQ file not found"):
        read_daq_file(tmp_path / "nowhere.h5", channel_map)
    (tmp_path / "notes.txt").write_text("force in column 2\n")
    with pytest.raises(FormatError, match=r"notes\.txt: unknown DAQ file format .*session, hdf5, tdms, uff"):
        read_daq_file(tmp_path / "notes.txt", channel_map)
    (tmp_path / "broken.h5").write_bytes(b"\x00" * 64)
    with pytest.raises(FormatError, match=r"broken\.h5: not an HDF5 file"):
        read_daq_file(tmp_path / "broken.h5", channel_map)
    (tmp_path / "empty.uff").write_text("")
    with pytest.raises(FormatError, match=r"empty\.uff: no dataset 58 records .*found: none"):
        read_daq_file(tmp_path / "empty.uff", channel_map)


# -- the channel map ---------------------------------------------------------------
@pytest.mark.parametrize("entry, message", [
    (_entry(positon=0.1), r"unknown key 'positon' in channels\[0\] \('force'\) \(did you mean 'position'\?\)"),
    ({k: v for k, v in _entry().items() if k != "direction"},
     r"channels\[0\] \('force'\) lacks the required key 'direction' \('\+y' or '-y'"),
    (_entry(direction="y"), r"channels\[0\]\.direction must be '\+y' or '-y'.*got 'y'"),
    (_entry(unit="Nm"), r"channels\[0\]\.unit 'Nm' is not a known unit for a force channel; known: N, kN, lbf, V, mV"),
    (_entry(kind="strain"), r"channels\[0\]\.kind 'strain' is unknown; valid kinds: force, acceleration"),
    (_entry(unit="mV"), r"channels\[0\]\.sensitivity is required for a force channel stored in mV \(V per N\)"),
    (_entry(sensitivity=0.002), r"channels\[0\]\.sensitivity applies only to .* stored in V or mV"),
    ({k: v for k, v in _entry().items() if k != "position"}, r"channels\[0\]\.position is required for a force"),
    (_entry(position=-0.1), r"channels\[0\]\.position must be a finite number >= 0"),
])
def test_map_entry_errors(tmp_path, entry, message):
    import yaml

    (tmp_path / "map.yaml").write_text(yaml.safe_dump({"channels": [entry]}))
    with pytest.raises(ConfigError, match=r"map\.yaml: " + message):
        load_channel_map(tmp_path / "map.yaml")


def test_map_top_level_errors():
    with pytest.raises(ConfigError, match=r"<channel map>: unknown key 'channel' in the channel map "
                                          r"\(did you mean 'channels'\?\)"):
        parse_channel_map({"channel": [_entry()]})
    with pytest.raises(ConfigError, match=r"channels\[1\]\.name 'force' is already the name of channels\[0\]"):
        parse_channel_map({"channels": [_entry(), _entry(source="/f2")]})
    with pytest.raises(ConfigError, match=r"lacks the required key 'channels'"):
        parse_channel_map({"sample_rate": FS})
    with pytest.raises(ConfigError, match=r"sample_rate must be a positive number of Hz"):
        parse_channel_map({"channels": [_entry()], "sample_rate": "fast"})
    with pytest.raises(ConfigError, match=r"samples_axis must be 0 or 1"):
        parse_channel_map({"channels": [_entry()], "samples_axis": 2})
    voltage = parse_channel_map({"channels": [_entry(kind="voltage", unit="mV", name="trig", position=None)]})
    assert voltage.channels[0].position is None and voltage.channels[0].sensitivity is None


def test_map_file_problems(tmp_path):
    with pytest.raises(ConfigError, match=r"absent\.yaml: cannot read the channel map"):
        load_channel_map(tmp_path / "absent.yaml")
    (tmp_path / "bad.yaml").write_text("channels: [\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: not valid YAML"):
        load_channel_map(tmp_path / "bad.yaml")


@pytest.mark.parametrize("rate", [5120.0, 51200.0, 12345.6, 44100.0])
def test_uff_rate_survives_the_six_digit_abscissa(tmp_path, rate):
    # UFF stores the increment as E13.5 (1/5120 s -> 1.95313e-04): the rate read is the shortest
    # decimal within that rounding, and a map's rate within it agrees.
    path = tmp_path / "rate.uff"
    t = np.arange(64) / rate
    pyuff.UFF(str(path)).write_sets(pyuff.prepare_58(
        binary=0, id1="Hammer", func_type=1, rsp_node=1, rsp_dir=2, ref_node=1, ref_dir=2, data=np.sin(t),
        x=t, abscissa_spacing=1, abscissa_spec_data_type=17, ordinate_spec_data_type=13,
        orddenom_spec_data_type=0), mode="add")
    one = {"channels": [_entry(source="Hammer")]}
    assert read_daq_file(path, parse_channel_map(one)).record.sample_rate == rate
    assert read_daq_file(path, parse_channel_map({**one, "sample_rate": rate})).record.sample_rate == rate


def test_an_os_error_while_reading_is_one_line_naming_the_file(tmp_path, monkeypatch):
    path = _h5_per_channel(tmp_path / "lab.h5")

    def fail(self, key):
        raise OSError("Can't read data (file read failed)\nlower layers: errno 5")

    monkeypatch.setattr(h5py.Dataset, "__getitem__", fail)
    with pytest.raises(FormatError) as info:
        read_daq_file(path, _three(("/force", "/acc1", "/acc2")))
    assert str(info.value) == f"{path}: cannot read the hdf5 file (Can't read data (file read failed))"
