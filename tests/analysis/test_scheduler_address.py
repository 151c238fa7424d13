"""``dic.scheduler`` / ``--scheduler``: a wrong address, a peer that is no Dask scheduler and a
cluster without workers each end in one line, in seconds (issue 28: nothing hangs).

Only 127.0.0.1 is ever connected to: the other addresses are refused before any connection.
"""
from __future__ import annotations

import contextlib
import logging
import os
import socket
import struct
import threading
import time

import pytest

from fullfield.analysis.dic import distributed as dd
from fullfield.analysis.dic.distributed import validate_address
from fullfield.analysis.errors import AnalysisError
from fullfield.drivers.errors import ConfigError, FullfieldError
from tests.conftest import analyze_fails

BAD = {
    "foo://bar:1": "unknown scheme 'foo'",
    "tcp://host": "no port",
    "tcp://host:0": "out of 1..65535",
    "tcp://host:99999": "out of 1..65535",
    "tcp://:8786": "no host",
    "tcp://a b:1": "blank",
    "tcp://" + "a" * 5000 + ":8786": "host name of 5000 characters",
    "localhost": "no scheme",
    "localhost:8786": "no scheme",
    "tcp://::1:8786": "IPv6 address must be in brackets",
    "tcp://[::1]": "no port",
    "tcp://[nope]:8786": "not an IPv6 address",
    "tcp://user@host:8786": "user info",
    "tcp://host:8786/status": "nothing may follow the port",
    "http://host:8787/status": "dashboard",
    "inproc://10.0.0.1/1/1": "distributed.Client",
    "ucx://host:8786": "UCX",
    "tcp://300.1.1.1:8786": "not an IPv4 address",
    "tcp://-host:8786": "not a host name",
    "tcp://host:+1": "not a number",
    "tcp://host:" + "9" * 3000: "out of 1..65535",
    "tcp://host\n:8786": "blank",
}


def _one_line(message: str) -> None:
    assert "\n" not in message and len(message) < 260, message


@pytest.mark.parametrize("address", list(BAD), ids=lambda a: a[:24])
def test_a_malformed_address_is_refused_in_one_line_before_any_connection(address, monkeypatch):
    def no_connection(*args, **kwargs):
        raise AssertionError("connected although the address was malformed")

    monkeypatch.setattr(socket, "create_connection", no_connection)
    with pytest.raises(ConfigError) as caught:
        validate_address(address)
    message = str(caught.value)
    assert isinstance(caught.value, FullfieldError)
    assert message.startswith("dic.scheduler ") and "is not a scheduler address" in message
    assert BAD[address] in message
    _one_line(message)
    assert "a" * 100 not in message and "9" * 100 not in message     # the long value cut short
    pytest.importorskip("distributed")
    with pytest.raises(ConfigError, match="is not a scheduler address"):
        dd.connect(address)


@pytest.mark.parametrize("address, expected", [
    ("tcp://127.0.0.1:8786", "tcp://127.0.0.1:8786"),
    ("  TCP://Scheduler.Lab:08786 ", "tcp://Scheduler.Lab:8786"),
    ("tcp://[::1]:8786", "tcp://[::1]:8786"),
    ("tls://dask_1.cluster.local.:443", "tls://dask_1.cluster.local.:443"),
])
def test_a_well_formed_address_is_kept(address, expected):
    assert validate_address(address) == expected


def test_the_settings_refuse_a_malformed_scheduler_before_any_work():
    from fullfield.analysis.pipeline import parse_settings

    assert parse_settings(overrides=["dic.scheduler=tcp://127.0.0.1:8786"]).dic.scheduler == "tcp://127.0.0.1:8786"
    with pytest.raises(ConfigError) as caught:
        parse_settings(overrides=["dic.scheduler=tcp://127.0.0.1:0"])
    assert str(caught.value).startswith("analysis.dic.scheduler 'tcp://127.0.0.1:0' is not a scheduler address")


def test_analyze_refuses_a_malformed_scheduler_with_exit_2_in_one_line(tmp_path, capsys):
    # the settings are checked before the session is read: it need not exist
    line = analyze_fails([str(tmp_path / "none.h5"), "--out", str(tmp_path / "out"), "--scheduler", "foo://bar:1"],
                         capsys)
    assert "dic.scheduler 'foo://bar:1' is not a scheduler address: unknown scheme 'foo'" in line
    assert not (tmp_path / "out").exists()


@contextlib.contextmanager
def _fake_server(answer):
    """A TCP server on 127.0.0.1 whose every connection gets ``answer(conn, stop)``; yields its address."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    server.settimeout(0.1)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            with conn:
                with contextlib.suppress(OSError):
                    answer(conn, stop)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        server.close()


def _http_reply(conn, stop):
    conn.recv(1024)                    # an HTTP server waits for the request: it gets Dask's handshake
    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")


FAKES = {
    # Dask would read a frame length from the first 8 bytes and allocate it (3 EiB for "HTTP/1.1")
    "random bytes": (lambda conn, stop: conn.sendall(os.urandom(1 << 20)), "it sent b"),
    "a huge frame header": (lambda conn, stop: conn.sendall(struct.pack("<QQQ", 2 ** 61, 1, 2 ** 61 - 16)),
                            "a handshake length of"),
    "a huge frame": (lambda conn, stop: conn.sendall(struct.pack("<QQQ", 40, 3, 2 ** 62) + bytes(16)),
                     "frame lengths that do not add up"),
    "an HTTP response at once": (lambda conn, stop: conn.sendall(b"HTTP/1.1 200 OK\r\n\r\nhello"), "an HTTP server"),
    "an HTTP server": (_http_reply, "sent nothing in 1 s"),
    "a close without a word": (lambda conn, stop: None, "closed the connection without a word"),
    "silence": (lambda conn, stop: stop.wait(30), "sent nothing in 1 s"),
}


@pytest.mark.parametrize("fake", list(FAKES))
def test_a_peer_that_is_not_a_dask_scheduler_is_refused_in_seconds(fake, monkeypatch):
    pytest.importorskip("distributed")
    answer, said = FAKES[fake]
    monkeypatch.setattr(dd, "PROBE_S", 1.0)
    with _fake_server(answer) as address:
        start = time.monotonic()
        with pytest.raises(AnalysisError) as caught:     # not a MemoryError, not a hang
            dd.connect(address)
        assert time.monotonic() - start < 5
    message = str(caught.value)
    assert message.startswith(f"scheduler '{address}': the peer there is not a Dask scheduler"), message
    assert said in message and message.endswith("check the address and port")
    _one_line(message)


def test_a_port_where_nothing_listens_is_refused_at_once():
    pytest.importorskip("distributed")
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]               # closed again: nothing listens there
    with pytest.raises(AnalysisError, match="the connection was refused; is `dask scheduler` running there"):
        dd.connect(f"tcp://127.0.0.1:{port}")


@pytest.fixture
def cluster():
    """An in-process cluster without workers, its scheduler on 127.0.0.1 over TCP."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None, silence_logs=logging.ERROR) as local:
        yield local


def test_a_cluster_without_workers_is_refused_after_the_wait(cluster, monkeypatch):
    import numpy as np

    monkeypatch.setattr(dd, "WORKER_WAIT_S", 1.0)
    frames = np.zeros((3, 64, 64), dtype=np.float32)
    points = [[32, 32]]
    start = time.monotonic()
    with pytest.raises(AnalysisError) as caught:        # the knock passed: a real scheduler answered
        dd.track_distributed(frames, points, 15, scheduler=cluster.scheduler_address)
    assert time.monotonic() - start < 6
    address = cluster.scheduler_address
    assert str(caught.value) == (f"the cluster at {address} has no workers (waited 1 s); start "
                                 f"`dask worker {address}` and run again")
    import distributed

    with distributed.Client(cluster) as client:         # a client given is waited on the same way
        with pytest.raises(AnalysisError, match="has no workers"):
            dd.track_distributed(frames, points, 15, scheduler=client)
        assert client.status == "running"                # and left open: it is the caller's


def test_workers_that_all_leave_mid_run_stop_the_gather(cluster, monkeypatch):
    monkeypatch.setattr(dd, "WORKER_WAIT_S", 1.0)
    cluster.scale(1)
    client, own = dd.connect(cluster.scheduler_address)
    try:
        assert own
        quick = [client.submit(pow, 2, k, pure=False) for k in range(4)]
        seen = []
        assert dd.gather_watched(client, quick, on_done=seen.append) == [1, 2, 4, 8]   # in the futures' order
        assert sorted(f.key for f in seen) == sorted(f.key for f in quick)
        slow = [client.submit(time.sleep, 2, pure=False), client.submit(pow, 3, 2, pure=False)]
        cluster.scale(0)
        start = time.monotonic()
        with pytest.raises(AnalysisError) as caught:
            dd.gather_watched(client, slow)
        assert time.monotonic() - start < 6
    finally:
        client.close()
    message = str(caught.value)
    assert "has had no workers for 1 s with" in message and "start `dask worker" in message
    _one_line(message)


@pytest.fixture
def tls_files(tmp_path):
    """A self-signed certificate and its key (openssl), for a TLS cluster on 127.0.0.1."""
    import shutil
    import subprocess

    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out",
                    str(cert), "-days", "2", "-subj", "/CN=127.0.0.1"], check=True, capture_output=True, timeout=30)
    return str(cert), str(key)


def test_a_tls_scheduler_is_knocked_on_over_tls(tls_files, monkeypatch):
    distributed = pytest.importorskip("distributed")
    import dask
    from distributed.security import Security

    cert, key = tls_files
    monkeypatch.setattr(dd, "PROBE_S", 1.0)
    security = Security(tls_ca_file=cert, tls_client_cert=cert, tls_client_key=key, tls_scheduler_cert=cert,
                        tls_scheduler_key=key, tls_worker_cert=cert, tls_worker_key=key, require_encryption=True)
    with distributed.LocalCluster(n_workers=1, processes=False, protocol="tls://", host="127.0.0.1",
                                  security=security, dashboard_address=None, silence_logs=logging.ERROR) as local:
        address = local.scheduler_address
        with pytest.raises(AnalysisError, match="tls:// needs Dask's TLS settings"):
            dd.connect(address)                                # no TLS configured here
        with pytest.raises(AnalysisError, match="sent nothing in 1 s, where a scheduler speaks at once; give tls://"):
            dd.connect(address.replace("tls://", "tcp://"))    # a TLS scheduler says nothing to tcp://
        with dask.config.set({"distributed.comm.tls.ca-file": cert, "distributed.comm.tls.client.cert": cert,
                              "distributed.comm.tls.client.key": key}):
            client, own = dd.connect(address)
            try:
                assert own and client.submit(pow, 2, 5).result() == 32
            finally:
                client.close()
            with _fake_server(lambda conn, stop: conn.sendall(os.urandom(4096))) as fake:
                with pytest.raises(AnalysisError, match="the TLS handshake failed"):
                    dd.connect(fake.replace("tcp://", "tls://"))


def test_analyze_says_before_any_work_that_the_peer_is_no_scheduler_or_has_no_workers(cluster, tmp_path, capsys,
                                                                                        monkeypatch):
    # exit 2 (bad input) in one line, before the session is even read, not 3 from the DIC stage
    monkeypatch.setattr(dd, "PROBE_S", 1.0)
    monkeypatch.setattr(dd, "WORKER_WAIT_S", 1.0)
    args = [str(tmp_path / "none.h5"), "--out", str(tmp_path / "out"), "--quiet", "--scheduler"]
    with _fake_server(FAKES["an HTTP response at once"][0]) as address:
        line = analyze_fails([*args, address], capsys)
    assert line.startswith("analyze: error: --scheduler: scheduler") and "is not a Dask scheduler" in line
    line = analyze_fails([*args, cluster.scheduler_address], capsys)
    assert "has no workers (waited 1 s)" in line
    for name in ("a.h5", "b.h5"):
        (tmp_path / name).write_bytes(b"")             # a campaign checks its cluster before any session is read
    line = analyze_fails([str(tmp_path / "a.h5"), str(tmp_path / "b.h5"), "--out", str(tmp_path / "c"),
                          "--scheduler", cluster.scheduler_address], capsys)
    assert "has no workers (waited 1 s)" in line
