"""Issue 28's cases, run as a user runs them: each must be refused in one line, exit 2, within 10 s.

Every case of the issue (data lost, silent wrong answers, tracebacks, hangs, files followed
outside, rough edges) is made in a fresh folder and given to the real ``acquire`` or
``analyze`` console script (a subprocess, as a user starts it). Per case: the exit status,
whether stderr was one line naming the file, key or option, the seconds it took, and whether
every input file is byte-identical afterwards. Beside them, in this process, the YAML alias
bomb of the issue read by plain PyYAML and quoted with ``repr`` (what the loader did before)
against our refusal of it: the ratio of the two times.

    python benchmarks/hostile_inputs.py            # prints one JSON line
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
VIDEO = REPO / "tests" / "data" / "photron" / "beam.cihx"
BIN = Path(sys.executable).parent
LIMIT_S = 10.0
MODEL = "length: 0.5\nheight: 0.015\nwidth: 0.010\nE: 180e9\ndensity: 7400\nsupports: free-free\n"
CHANNELS = ("channels:\n  - {source: /force, name: force, kind: force, unit: N, position: 0.1, direction: +y}\n"
            "  - {source: /acc, name: acc1, kind: acceleration, unit: m/s^2, position: 0.2, direction: +y}\n")


def _alias_bomb(levels: int) -> str:
    lines = ["sample_rate: [&a0 [1, 2, 3, 4, 5, 6, 7, 8, 9]"]
    lines += [f"  , &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "]\n"


def _daq(path: Path, rate: float = 51200.0, n: int = 4096, external: Path | None = None) -> Path:
    with h5py.File(path, "w") as h5:
        h5.attrs["sample_rate"] = rate
        if external is None:
            h5["force"] = np.zeros(n)
            h5["acc"] = np.zeros(n)
        else:
            external.write_bytes(bytes(8 * n))
            h5.create_dataset("force", shape=(n,), dtype="<f8", external=[(str(external), 0, 8 * n)])
            h5["acc"] = np.zeros(n)
    return path


def _declared(path: Path, n: int) -> Path:
    with h5py.File(path, "w") as h5:
        h5.attrs["sample_rate"] = 51200.0
        h5.create_dataset("force", shape=(n,), dtype="f8", chunks=(1 << 16,))
        h5.create_dataset("acc", shape=(n,), dtype="f8", chunks=(1 << 16,))
    return path


def _session_linking_outside(folder: Path) -> Path:
    from fullfield.drivers.records import ChannelInfo, DaqRecord
    from fullfield.drivers.session import write_session

    outside = folder / "elsewhere"
    outside.mkdir()
    record = DaqRecord(np.zeros((1, 64)), 51200.0, (ChannelInfo("force", "force", "N", 0.0023, 0.1),))
    session = write_session(folder / "s" / "test.h5", daq=record, video=None, trigger=None,
                            structure={"length": 0.5})
    with h5py.File(outside / "data.h5", "w") as h5:
        h5["data"] = np.zeros((1, 64))
    with h5py.File(session, "a") as h5:
        del h5["daq/data"]
        h5["daq/data"] = h5py.ExternalLink(str(outside / "data.h5"), "/data")
    return session


def _damaged_tdms(path: Path) -> Path:
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(path) as writer:
        writer.write_segment([ChannelObject("g", "force", np.zeros(4096), properties={"wf_increment": 1 / 51200})])
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 5000])
    return path


@contextlib.contextmanager
def _not_dask() -> str:
    """A local TCP server that answers like a web server (Dask would allocate 3 EiB reading it)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    server.settimeout(0.2)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            with conn, contextlib.suppress(OSError):
                conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello")

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(2)
        server.close()


@contextlib.contextmanager
def _empty_cluster() -> str:
    import logging

    import distributed

    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None, silence_logs=logging.CRITICAL) as cluster:
        yield cluster.scheduler_address


def _offline(folder: Path, *, model: str | Path | None = None, channels: str | Path | None = None,
             daq: Path | None = None) -> list[str]:
    """``analyze`` of the real beam video with a model, channel map and DAQ file made in `folder`."""
    def written(value, name, text):
        if isinstance(value, Path):
            return value
        path = folder / name
        path.write_text(text if value is None else value)
        return path

    return ["analyze", str(VIDEO), "--daq", str(daq or _daq(folder / "daq.h5")), "--model",
            str(written(model, "model.yaml", MODEL)), "--channels", str(written(channels, "channels.yaml", CHANNELS)),
            "--trigger-sample", "0", "--trigger-frame", "0", "--scale", "0.5 mm/px", "--out", str(folder / "r"),
            "--quiet"]


def _import(folder: Path, out: Path, *extra: str) -> list[str]:
    video = folder / "rec.cihx"
    for name in ("rec.cihx", "rec.mraw"):
        (folder / name).write_bytes((REPO / "tests/data/photron" / name.replace("rec", "beam")).read_bytes())
    (folder / "model.yaml").write_text(MODEL)
    (folder / "channels.yaml").write_text(CHANNELS)
    _daq(folder / "daq.h5")
    return ["acquire", "import", str(video), "--daq", str(folder / "daq.h5"), "--model", str(folder / "model.yaml"),
            "--channels", str(folder / "channels.yaml"), "--trigger-sample", "0", "--out", str(out), *extra]


def _cases() -> dict:
    """Name -> (make(folder) -> (argv, context manager or None, words stderr must hold))."""
    nested = "[" * 5000 + "]" * 5000
    fifo = lambda folder, name: (os.mkfifo(folder / name), folder / name)[1]  # noqa: E731
    return {
        "import --out an unrelated file": lambda f: (_import(f, (f / "notes.h5", (f / "notes.h5").write_text("x"))[0]),
                                                     None, "the file exists"),
        "import --out the model YAML": lambda f: (_import(f, f / "model.yaml", "--overwrite"), None, "that is the model"),
        "import --out the DAQ file": lambda f: (_import(f, f / "daq.h5", "--overwrite"), None, "that is the DAQ file"),
        "import --out the video's .cihx": lambda f: (_import(f, f / "rec.cihx", "--overwrite"), None,
                                                     "that is the video"),
        "model with E twice": lambda f: (_offline(f, model=MODEL + "E: 1.0e5\n"), None,
                                         "the key 'E' is given twice"),
        "channel with direction twice": lambda f: (_offline(f, channels=CHANNELS.replace(
            "direction: +y}\n", "direction: +y, direction: -y}\n")), None, "the key 'direction' is given twice"),
        "channel map nested 5 000 deep": lambda f: (_offline(f, channels=f"channels: {nested}\n"), None,
                                                     "nested more than 64 levels"),
        "--config nested 5 000 deep": lambda f: (["analyze", str(f / "s.h5"), "--out", str(f / "r"), "--config",
                                                  str((f / "a.yaml", (f / "a.yaml").write_text(
                                                      f"dic: {{subset: {nested}}}\n"))[0])], None, "nested more than"),
        "--set nested 5 000 deep": lambda f: (["analyze", str(f / "s.h5"), "--out", str(f / "r"), "--set",
                                               f"dic.subset={nested}"], None, "nested more than"),
        "DAQ sample rate 1e300": lambda f: (_offline(f, daq=_daq(f / "d.h5", rate=1e300)), None, "1e+09 Hz"),
        "dataset declaring 1e12 samples": lambda f: (_offline(f, daq=_declared(f / "d.h5", 10 ** 12)), None,
                                                     "MAX_SAMPLES"),
        "model n_elements 1 000 000": lambda f: (_offline(f, model=MODEL + "n_elements: 1000000\n"), None,
                                                 "n_elements must be an integer from 2 to 10000"),
        "model n_elements 100 000 000": lambda f: (_offline(f, model=MODEL + "n_elements: 100000000\n"), None,
                                                   "n_elements must be an integer from 2 to 10000"),
        "--scheduler foo://bar:1": lambda f: (["analyze", str(f / "s.h5"), "--out", str(f / "r"), "--scheduler",
                                               "foo://bar:1"], None, "unknown scheme 'foo'"),
        "--scheduler at a web server": lambda f: (["analyze", str(f / "s.h5"), "--out", str(f / "r"), "--scheduler"],
                                                  _not_dask(), "is not a Dask scheduler"),
        "--scheduler with no workers": lambda f: (["analyze", str(f / "s.h5"), "--out", str(f / "r"), "--scheduler"],
                                                  _empty_cluster(), "has no workers"),
        "alias bomb, 6 levels": lambda f: (_offline(f, channels=CHANNELS + _alias_bomb(6)), None,
                                           "aliases expand to more than"),
        "alias bomb, 9 levels": lambda f: (_offline(f, channels=CHANNELS + _alias_bomb(9)), None,
                                           "aliases expand to more than"),
        "FIFO as the channel map": lambda f: (_offline(f, channels=fifo(f, "channels.yaml")), None, "FIFO"),
        "FIFO as the model": lambda f: (_offline(f, model=fifo(f, "model.yaml")), None, "FIFO"),
        "session's /daq/data linked outside": lambda f: (["analyze", str(_session_linking_outside(f)), "--out",
                                                          str(f / "r")], None, "outside the session file's folder"),
        "DAQ file with external storage": lambda f: (_offline(f, daq=_daq(f / "d.h5", external=f / "raw.bin")), None,
                                                     "--allow-external"),
        "YAML syntax error": lambda f: (_offline(f, model="length: [0.5\n"), None, "line 2, column 1"),
        "a !!python tag": lambda f: (_offline(f, model="E: !!python/object/apply:os.system [ls]\n"), None,
                                     "the tag '!!python/object/apply:os.system' is not allowed"),
        "damaged TDMS file": lambda f: (_offline(f, daq=_damaged_tdms(f / "d.tdms")), None, "d.tdms"),
    }


def _digest(folder: Path) -> dict[str, str]:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def run_case(name: str, make) -> dict:
    """Make the case's files in a fresh folder, run its command, and judge what happened."""
    with tempfile.TemporaryDirectory(prefix="hostile-") as tmp:
        folder = Path(tmp)
        argv, context, said = make(folder)
        before = _digest(folder)
        with context or contextlib.nullcontext() as address:
            command = [str(BIN / argv[0]), *argv[1:], *([address] if address else [])]
            start = time.perf_counter()
            try:
                proc = subprocess.run(command, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
                status, err = proc.returncode, proc.stderr.strip()
            except subprocess.TimeoutExpired:
                status, err = None, "timed out after 60 s"
            seconds = time.perf_counter() - start
        after = {k: v for k, v in _digest(folder).items() if k in before}
        one_line = err.count("\n") == 0 and err.startswith(("analyze: error:", "acquire: error:"))
        return {"case": name, "exit": status, "one_line": one_line, "named": said in err,
                "seconds": round(seconds, 2), "inputs_unchanged": after == before,
                "ok": status == 2 and one_line and said in err and seconds < LIMIT_S and after == before,
                **({} if said in err and one_line else {"stderr": err[:300]})}


def alias_bomb_ratio(levels: int = 8) -> dict:
    """Plain PyYAML reading the bomb and quoting it (the loader before) against our refusal."""
    from fullfield.drivers.config import YamlError, safe_load

    text = _alias_bomb(levels)
    start = time.perf_counter()
    quoted = len(repr(yaml.safe_load(text)))
    plain = time.perf_counter() - start
    start = time.perf_counter()
    try:
        safe_load(text)
    except YamlError:
        pass
    ours = time.perf_counter() - start
    return {"levels": levels, "pyyaml_then_repr_s": round(plain, 3), "pyyaml_repr_chars": quoted,
            "ours_refused_s": round(ours, 5), "speedup": round(plain / ours, 1)}


def main() -> None:
    rows = [run_case(name, make) for name, make in _cases().items()]
    failed = [r for r in rows if not r["ok"]]
    print(json.dumps({
        "benchmark": "hostile_inputs", "cases": len(rows), "refused_in_one_line_exit_2_within_10s": len(rows) - len(failed),
        "failed": failed, "slowest_s": max(r["seconds"] for r in rows),
        "slowest_case": max(rows, key=lambda r: r["seconds"])["case"],
        "all_inputs_unchanged": all(r["inputs_unchanged"] for r in rows),
        "alias_bomb": alias_bomb_ratio(), "cpus": os.cpu_count(), "load_avg_1min": round(os.getloadavg()[0], 2),
        "per_case_s": {r["case"]: r["seconds"] for r in rows},
    }))


if __name__ == "__main__":
    main()
