"""DIC on a Dask cluster: the points split into blocks, each block tracked on a worker as `track` would here.

Every point is tracked independently of the others (its own reference subset, its own
predictor), and each worker prefilters the same frames the same way, so a block's result is
the local run's for those points to the last bit, whatever the blocks and the workers. The
frames travel as what they are: a Photron video's frames (`drivers.formats.photron.MrawFrames`) pickle
as their path and are opened again by each worker, which must see the recording at the same
path (storage the workers share); an in-memory array is scattered to the workers once.

A worker that dies mid-run loses its blocks; the scheduler runs them again on another worker
(up to Dask's ``distributed.scheduler.allowed-failures`` times, 3 by default), so the result
does not change. Dask is imported here only: the local path never needs it
(``pip install .[dask]`` adds it).

Nothing here hangs or blows up on a wrong address. `validate_address` refuses a malformed one
before any connection. `connect` then knocks with a plain socket first: a Dask scheduler writes
its comm handshake (an 8-byte length, the frame count, the frame lengths: a few dozen bytes) as
soon as it accepts, so a peer that says nothing in `PROBE_S`, closes, or sends a header no
handshake has (an HTTP server, random bytes) is refused after reading at most a few hundred
bytes. Dask itself would take the first 8 bytes for a length and allocate it (3 EiB for
``HTTP/1.1``), or wait on a silent peer without end: its handshake has no timeout. The
scheduler logs the knock as a connection "closed before handshake completed" (info level).
A cluster without workers is waited on for `WORKER_WAIT_S`, then refused; workers that all
leave mid-run are waited on as long (`gather_watched`), then the run stops with an error.
"""
from __future__ import annotations

import dataclasses
import ipaddress
import math
import re
import socket
import struct
import time
import uuid
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from fullfield.analysis.dic.direction import direction_mode
from fullfield.analysis.dic.options import TrackOptions, check_frames, resolve_options
from fullfield.analysis.dic.progress import Progress
from fullfield.analysis.dic.records import track_local
from fullfield.analysis.dic.results import DicQuality, DicResult
from fullfield.analysis.dic.subsets import check_points
from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.drivers.errors import ConfigError

__all__ = ["CONNECT_S", "PROBE_S", "WORKER_WAIT_S", "connect", "gather_watched", "merge_blocks", "point_blocks",
           "track_distributed", "validate_address"]

#: Seconds a cluster may have no worker (none at the start, or all gone mid-run) before the run
#: stops with an `AnalysisError`: long enough for ``dask worker`` processes to start or for a
#: nanny to restart a dead one (a few seconds), short enough that nobody waits on an empty cluster
#: unawares (a refusal comes within 10 s).
WORKER_WAIT_S = 6.0
#: Seconds the plain-socket knock waits for the TCP connection, then for the scheduler's
#: handshake (a scheduler sends it at once; one busy for longer than this is refused too).
PROBE_S = 5.0
#: Seconds ``distributed.Client`` may take to connect, once the knock found a scheduler.
CONNECT_S = 20.0

#: The schemes a user gives; why the others are refused.
_SCHEMES = ("tcp", "tls")
_OTHER_SCHEMES = {
    "inproc": "inproc:// reaches a scheduler in this process only: pass its distributed.Client instead",
    "ucx": "UCX is not supported here",
    "ws": "websocket comms are not supported here",
    "wss": "websocket comms are not supported here",
    "http": "http:// is the dashboard's address, not the scheduler's (its port is 8786 by default)",
    "https": "https:// is the dashboard's address, not the scheduler's (its port is 8786 by default)",
}
_LABEL = re.compile(r"[A-Za-z0-9_]([A-Za-z0-9_-]{0,61}[A-Za-z0-9_])?\Z")
# The handshake a scheduler sends is ~60 bytes (one msgpack frame of a small dict): a header
# beyond these bounds is not one.
_MAX_FRAMES = 64
_MAX_HANDSHAKE = 64 * 1024
_MAX_FRAME = 64 * 1024 * 1024


def _short(value: Any, limit: int = 80) -> str:
    """`value` quoted on one line, cut to about `limit` characters."""
    text = str(value)
    if len(text) > limit:
        tail = 12 if limit >= 40 else 3
        text = f"{text[:max(4, limit - 20 - tail)]}...{text[-tail:]} ({len(text)} chars)"
    return repr(text)


def _one_line(exc: BaseException, limit: int = 200) -> str:
    """An exception's message on one line, cut to `limit` characters (its type where it has none)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[:limit - 3] + "..."


def validate_address(address: str, name: str = "dic.scheduler") -> str:
    """A Dask scheduler's address checked for its form, before any connection.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` or ``tls://HOST:PORT``; HOST a host name, an IPv4 address or an
        IPv6 address in brackets (``tcp://[::1]:8786``), PORT 1 to 65535.
    name : str
        The option's name for the message (``dic.scheduler``, ``--scheduler``).

    Returns
    -------
    str
        The address, blanks around it removed and the scheme in lower case.

    Raises
    ------
    ConfigError
        For anything else (another scheme, no host or port, a path, user info, a space), in
        one line naming `name`; a long value is cut short.
    """
    def refuse(reason: str, hint: str = "give tcp://HOST:PORT (or tls://HOST:PORT)") -> ConfigError:
        return ConfigError(f"{name} {_short(address)} is not a scheduler address: {reason}; {hint}")

    if not isinstance(address, str):
        raise refuse(f"not a string but {type(address).__name__}")
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        raise refuse("no scheme", "give tcp://HOST:PORT (8786 is Dask's default port)")
    scheme = scheme.lower()
    if scheme not in _SCHEMES:
        if scheme in _OTHER_SCHEMES:
            raise refuse(_OTHER_SCHEMES[scheme])
        raise refuse(f"unknown scheme {_short(scheme, 20)}")
    if any(c.isspace() for c in rest):
        raise refuse("it holds a blank")
    if "@" in rest:
        raise refuse("user info (USER@) has no place in it")
    if any(c in rest for c in "/?#"):
        raise refuse("nothing may follow the port (no path, query or fragment)")
    if rest.startswith("["):
        end = rest.find("]")
        host, after = (rest[1:end], rest[end + 1:]) if end > 0 else ("", "")
        if end < 0:
            raise refuse("an IPv6 address without its closing ']'")
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise refuse(f"{_short(host, 40)} in brackets is not an IPv6 address") from None
        if not after.startswith(":"):
            raise refuse("no port", "give tcp://[ADDRESS]:PORT (8786 is Dask's default port)")
        port_text = after[1:]
    else:
        host, colon, port_text = rest.rpartition(":")
        if not colon:
            host, port_text = rest, ""
        if ":" in host:
            raise refuse("an IPv6 address must be in brackets", "give tcp://[ADDRESS]:PORT")
        if not host:
            raise refuse("no host")
        if not port_text:
            raise refuse("no port", "give tcp://HOST:PORT (8786 is Dask's default port)")
        if re.fullmatch(r"[0-9.]+", host):
            try:
                ipaddress.IPv4Address(host)
            except ValueError:
                raise refuse(f"{_short(host, 40)} is not an IPv4 address") from None
        elif len(host) > 253:
            raise refuse(f"a host name of {len(host)} characters (at most 253)")
        elif not all(_LABEL.match(label) for label in host.removesuffix(".").split(".")):
            raise refuse(f"{_short(host, 40)} is not a host name")
    if not (port_text.isascii() and port_text.isdigit()):
        raise refuse(f"the port {_short(port_text, 20)} is not a number")
    digits = port_text.lstrip("0") or "0"           # int() refuses over 4300 digits
    if len(digits) > 5 or not 1 <= int(digits) <= 65535:
        raise refuse(f"the port {_short(port_text, 20)} is out of 1..65535")
    return f"{scheme}://{rest[:len(rest) - len(port_text)]}{int(digits)}"


def _host_port(address: str) -> tuple[str, int]:
    """HOST (brackets removed) and PORT of an address `validate_address` accepted."""
    rest = address.partition("://")[2]
    host, _, port = rest.rpartition(":")
    return host.strip("[]"), int(port)


def _recv(sock: socket.socket, n: int, deadline: float, got: bytes) -> tuple[bytes, bool]:
    """`got` plus the peer's next bytes up to `n` in all (fewer where it closes or `deadline`
    passes), and whether it closed the connection."""
    while len(got) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        sock.settimeout(left)
        try:
            chunk = sock.recv(n - len(got))
        except (TimeoutError, socket.timeout):
            break
        if not chunk:
            return got, True
        got += chunk
    return got, False


def _handshake_flaw(data: bytes) -> str | None:
    """What keeps the first bytes a peer sent (at most 16 + 8 x 64) from a Dask comm handshake, or None."""
    if len(data) < 16:
        return "too few bytes for a handshake"
    total, count = struct.unpack_from("<QQ", data)
    if not 1 <= count <= _MAX_FRAMES:
        return f"a frame count of {count}"
    if total > _MAX_HANDSHAKE or total < 8 + 8 * count:
        return f"a handshake length of {total} bytes"
    if len(data) < 16 + 8 * count:
        return "too few bytes for a handshake"
    lengths = struct.unpack_from(f"<{count}Q", data, 16)
    if max(lengths) > _MAX_FRAME or total > 8 + 8 * count + sum(lengths):
        return "frame lengths that do not add up"
    return None


def _knock(address: str) -> None:
    """Refuse `address` unless a Dask scheduler answers there, reading a bounded few bytes.

    A scheduler's listener writes its handshake as soon as it accepts
    (``distributed.comm.core.Listener.on_connection``: ``write(local_info)``, then ``read()``),
    before the client says anything; over TLS, once the TLS handshake is done.
    """
    scheme = address.partition("://")[0]
    host, port = _host_port(address)
    wait = f"{PROBE_S:g} s"
    hint = "is `dask scheduler` running there and reachable from here?"
    try:
        sock = socket.create_connection((host, port), timeout=PROBE_S)
    except socket.gaierror as exc:
        raise AnalysisError(f"cannot connect to {_short(address)}: the host {host!r} is not known "
                            f"({_one_line(exc)}); check the address") from None
    except (TimeoutError, socket.timeout):
        raise AnalysisError(f"cannot connect to {_short(address)}: timed out after {wait}; {hint}") from None
    except ConnectionRefusedError:
        raise AnalysisError(f"cannot connect to {_short(address)}: the connection was refused; {hint}") from None
    except OSError as exc:
        raise AnalysisError(f"cannot connect to {_short(address)}: {exc.strerror or _one_line(exc)}; {hint}") from None
    deadline = time.monotonic() + PROBE_S
    try:
        if scheme == "tls":
            sock = _tls(sock, address, deadline)
        data, closed = _recv(sock, 16, deadline, b"")
        if len(data) == 16:
            count = struct.unpack_from("<Q", data, 8)[0]
            if 1 <= count <= _MAX_FRAMES:
                data, closed = _recv(sock, 16 + 8 * count, deadline, data)
    except OSError as exc:
        raise AnalysisError(f"cannot connect to {_short(address)}: {exc.strerror or _one_line(exc)}; {hint}") from None
    finally:
        sock.close()
    flaw = _handshake_flaw(data)
    if flaw is None:
        return
    if not data:
        said = ("it closed the connection without a word" if closed else
                f"it sent nothing in {wait}, where a scheduler speaks at once"
                + ("" if scheme == "tls" else "; give tls:// for one that expects TLS"))
    else:
        what = " (an HTTP server)" if data.startswith(b"HTTP/") else ""
        said = f"it sent {data[:16]!r}{'...' if len(data) > 16 else ''}{what}: {flaw}"
    raise AnalysisError(f"scheduler {_short(address)}: the peer there is not a Dask scheduler ({said}); "
                        "check the address and port")


def _tls(sock: socket.socket, address: str, deadline: float) -> socket.socket:
    """`sock` wrapped in TLS with Dask's client context (``distributed.comm.tls.*``), as Dask would."""
    import ssl

    from distributed.security import Security

    context = Security().get_connection_args("client").get("ssl_context")
    if not isinstance(context, ssl.SSLContext):
        raise AnalysisError(f"scheduler {_short(address)}: tls:// needs Dask's TLS settings (distributed.comm.tls.ca-file, "
                            ".client.cert and .client.key); set them or give tcp://")
    sock.settimeout(max(0.01, deadline - time.monotonic()))
    try:
        return context.wrap_socket(sock, server_hostname=_host_port(address)[0] if context.check_hostname else None)
    except ssl.SSLError as exc:
        sock.close()
        raise AnalysisError(f"scheduler {_short(address)}: the TLS handshake failed ({_one_line(exc)}); check the address, "
                            "the port and Dask's TLS settings") from None


def point_blocks(n_points: int, block_points: int) -> list[tuple[int, int]]:
    """Consecutive ``(start, stop)`` index ranges of at most `block_points` points covering ``0 .. n_points``.

    Parameters
    ----------
    n_points : int
        Points to split (>= 0).
    block_points : int
        Points per block (>= 1); the last block holds the rest.

    Returns
    -------
    list of (int, int)
        The blocks' ranges, in order.

    Raises
    ------
    ArgumentError
        For a `block_points` that is not an integer >= 1.
    """
    if not (isinstance(block_points, (int, np.integer)) and block_points >= 1):
        raise ArgumentError(f"DIC block_points must be an integer >= 1, got {block_points!r}")
    return [(a, min(a + int(block_points), n_points)) for a in range(0, n_points, int(block_points))]


def merge_blocks(parts: list[DicResult]) -> DicResult:
    """One `DicResult` of blocks of points tracked on the same video, in the blocks' order.

    Parameters
    ----------
    parts : list of DicResult
        Results of consecutive blocks of points (the same frames, subset, reference and
        interpolant and criterion).

    Returns
    -------
    DicResult
        Every block's points, displacements and quality in the blocks' order.

    Raises
    ------
    ArgumentError
        For no blocks.
    """
    if not parts:
        raise ArgumentError("merge_blocks: no blocks to merge")
    first = parts[0]
    fields = {}
    for name in ("zncc", "iterations", "status", "hessian_cond", "contrast", "texture", "noise_gain", "direction",
                 "leakage"):
        fields[name] = np.concatenate([getattr(p.quality, name) for p in parts])
    along = None
    if any(p.along is not None for p in parts):
        along = np.concatenate([p.along if p.along is not None else np.full(p.displacement.shape[:2], np.nan)
                                for p in parts])
    return DicResult(points=np.concatenate([p.points for p in parts]),
                     displacement=np.concatenate([p.displacement for p in parts]),
                     quality=DicQuality(**fields), reason=[r for p in parts for r in p.reason],
                     subset=first.subset, reference=first.reference, interpolant=first.interpolant, along=along,
                     criterion=first.criterion)


def connect(scheduler: Any, *, workers: bool = True):
    """A `distributed.Client` for `scheduler`, and whether the caller must close it.

    A string address is checked (`validate_address`), the peer there knocked on with a plain
    socket (a Dask scheduler must answer with its handshake within `PROBE_S`), and only then
    given to `distributed.Client`, which has `CONNECT_S` to connect.

    Parameters
    ----------
    scheduler : str or distributed.Client
        The scheduler's address (``tcp://HOST:8786``), or a client (used as it is, not closed).
    workers : bool
        Wait up to `WORKER_WAIT_S` for the cluster to have a worker (default), then refuse it.

    Returns
    -------
    client : distributed.Client
        Connected.
    own : bool
        True where the client was made here: the caller closes it.

    Raises
    ------
    ConfigError
        For an address of the wrong form.
    AnalysisError
        Without Dask installed; when nothing or no Dask scheduler answers at the address, or the
        connection times out; when the cluster has no worker after `WORKER_WAIT_S`.
    ArgumentError
        For a `scheduler` that is neither.
    """
    try:
        from distributed import Client
    except ImportError:
        raise AnalysisError("DIC on a cluster needs Dask: pip install 'fullfield[dask]' "
                            "(or leave the scheduler unset to track on this machine)") from None
    if isinstance(scheduler, Client):
        if workers:
            _wait_for_workers(scheduler)
        return scheduler, False
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ArgumentError(f"DIC scheduler must be an address such as tcp://HOST:8786 or a "
                            f"distributed.Client, got {scheduler!r}")
    address = validate_address(scheduler)
    _knock(address)
    try:
        client = Client(address, timeout=f"{CONNECT_S:g}s")
    except (TimeoutError, OSError) as exc:
        # asyncio.TimeoutError is TimeoutError, an OSError (Python 3.11)
        why = f"timed out after {CONNECT_S:g} s" if isinstance(exc, TimeoutError) or "Timed out" in str(exc) \
            else _one_line(exc)
        raise AnalysisError(f"cannot connect to {_short(address)}: {why}; is `dask scheduler` running there and "
                            "reachable from here?") from None
    except (ValueError, TypeError, ImportError) as exc:
        # ImportError: the scheduler refused this client's versions ("stream-start" error)
        raise AnalysisError(f"cannot connect to {_short(address)}: {_one_line(exc)}; check that it is a Dask "
                            "scheduler of a version that matches this one") from None
    if workers:
        try:
            _wait_for_workers(client)
        except BaseException:
            client.close()
            raise
    return client, True


def _label(client: Any) -> str:
    """The scheduler's address of `client`, for messages."""
    try:
        return str(client.scheduler.address)
    except AttributeError:
        return "the scheduler"


def _n_workers(client: Any) -> int:
    """Workers the scheduler has now; 0 where the client is not connected to it."""
    if client.status != "running":
        return 0
    try:
        return len(client.nthreads())
    except (OSError, TimeoutError):
        return 0


def _wait_for_workers(client: Any) -> None:
    """Return once the cluster has a worker; raise `AnalysisError` after `WORKER_WAIT_S` without one."""
    wait = float(WORKER_WAIT_S)
    deadline = time.monotonic() + wait
    while _n_workers(client) == 0:
        if time.monotonic() >= deadline:
            where = _label(client)
            raise AnalysisError(f"the cluster at {where} has no workers (waited {wait:g} s); start "
                                f"`dask worker {where}` and run again")
        time.sleep(min(0.1, wait / 10))


def gather_watched(client: Any, futures: Iterable[Any],
                   on_done: Callable[[Any], None] | None = None) -> list[Any]:
    """The results of `futures` in their order, watching that the cluster keeps a worker.

    ``client.gather(futures)`` waits for as long as the cluster has no worker (the tasks stay
    queued); this raises instead once the cluster has had none, or the client has lost its
    scheduler, for `WORKER_WAIT_S` in a row (the tasks left are cancelled). While workers
    are there the results are those of ``client.gather``, a task's own error included.

    Parameters
    ----------
    client : distributed.Client
        The (synchronous) client the futures belong to.
    futures : iterable of distributed.Future
        The tasks.
    on_done : callable(future), optional
        Called with each future as it finishes, in the order they finish (its
        ``.result()`` is then ready), e.g. to report progress.

    Returns
    -------
    list
        The futures' results, in the futures' order.

    Raises
    ------
    AnalysisError
        When the cluster has no worker, or the scheduler is unreachable, for `WORKER_WAIT_S`;
        when a task killed every worker that ran it (``distributed.KilledWorker``) or the
        tasks were cancelled.
    """
    from distributed import CancelledError, KilledWorker, as_completed

    futures = list(futures)
    if not futures:
        return []
    waiting = as_completed(futures, loop=client.loop)
    seen = time.monotonic()                   # when the cluster last had a worker
    check = seen
    try:
        while not waiting.is_empty():
            batch = waiting.next_batch(block=False)
            if batch:
                for future in batch:
                    if on_done is not None:
                        on_done(future)
                continue
            now = time.monotonic()
            if now >= check:
                wait = float(WORKER_WAIT_S)
                # an RPC each time: not more than a few a second
                check = now + min(1.0, wait / 4)
                if _n_workers(client) > 0:
                    seen = now
                elif now - seen >= wait:
                    where, lost = _label(client), client.status != "running"
                    left = sum(f.status == "pending" for f in futures)
                    client.cancel(futures)
                    what = "lost its scheduler" if lost else "has had no workers"
                    raise AnalysisError(f"the cluster at {where} {what} for {wait:g} s with {left} of "
                                        f"{len(futures)} tasks left; start `dask worker {where}` and run again")
            time.sleep(0.02)
        return client.gather(futures)
    except KilledWorker as exc:
        raise AnalysisError(f"the cluster at {_label(client)}: a task killed every worker that ran it "
                            f"({_one_line(exc)}); see the workers' logs (memory?)") from None
    except CancelledError as exc:
        raise AnalysisError(f"the cluster at {_label(client)} cancelled the tasks ({_one_line(exc)}); is the "
                            "scheduler still running?") from None


def track_distributed(frames: Any, points: Any, subset: int | tuple[int, int] = 31, reference: int = 0,
                      options: TrackOptions | None = None, *, scheduler: Any, block_points: int | None = None,
                      progress: Progress | None = None, **overrides: Any) -> DicResult:
    """`track` on a Dask cluster, the points split into blocks (one task each).

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        The video: a Photron video's ``.frames`` (each worker opens the file at the same path)
        or an array (sent to the workers once).
    points : array_like (n_points, 2)
        Integer subset centres ``(row, col)`` px, checked here before any task starts.
    subset : int or (height, width)
        Subset side, or rectangle, px (see `track`).
    reference : int
        Index of the reference frame (checked by each task).
    options : TrackOptions, optional
        How to track (None: ``TrackOptions()``); a direction per point is split with the points.
    scheduler : str or distributed.Client
        The scheduler's address (``tcp://HOST:8786``) or a connected client.
    block_points : int, optional
        Points per task; by default one task per worker thread. Each task reads and prefilters
        every frame (1.1 ms for a 1024 x 72 px 12-bit frame on one thread, as long as tracking
        about 900 points through it: `benchmarks/scale.py`), so fewer, larger blocks waste
        less; smaller ones share the work out better when the workers differ, and lose less to
        a worker that dies.
    progress : callable(points_done, n_points), optional
        Called as blocks finish, in points (each tracked through every frame).
    **overrides
        Fields of `TrackOptions` by name, applied over `options`.

    Returns
    -------
    DicResult
        The same as ``track(frames, points, subset, reference, options)`` here, to the bit.

    Raises
    ------
    ArgumentError
        For frames, points, options or a direction that `track` refuses (before connecting).
    ConfigError
        For a scheduler address of the wrong form (before connecting).
    AnalysisError
        When no Dask scheduler answers at the address, the cluster has no worker for
        `WORKER_WAIT_S` (at the start, or all gone mid-run), or a task killed its workers.
    """
    # the options (a criterion, a direction's form), the frames and the points refused here,
    # before connecting, not in every task
    options = resolve_options(options, overrides)
    frames, shape = check_frames(frames)
    pts = check_points(points, subset, shape[1:], options.interpolant)
    direction = options.direction
    direction_mode(direction, len(pts))
    client, own = connect(scheduler)
    try:
        if block_points is None:
            threads = max(1, sum(client.nthreads().values()))
            block_points = max(1, math.ceil(len(pts) / threads))
        blocks = point_blocks(len(pts), block_points)
        # hash=False: a key of its own (the same frames scattered again by a later call must not
        # share a key that this call releases when it ends)
        data = client.scatter(frames, broadcast=True, hash=False) if isinstance(frames, np.ndarray) else frames
        run = uuid.uuid4().hex[:12]

        def block_options(a: int, b: int) -> TrackOptions:
            # a direction per point (held by the checked options as a tuple of (uy, ux), one per
            # point; a single vector is a tuple of two floats) goes with its points
            if isinstance(direction, tuple) and isinstance(direction[0], tuple):
                return dataclasses.replace(options, direction=direction[a:b])
            return options
        futures = [client.submit(track_local, data, pts[a:b], subset, reference, block_options(a, b),
                                 key=f"fullfield-dic-{run}-{i}")
                   for i, (a, b) in enumerate(blocks)]
        on_done = None
        if progress is not None:
            sizes = {f.key: b - a for f, (a, b) in zip(futures, blocks)}
            done = [0]

            def on_done(future) -> None:
                done[0] += sizes[future.key]
                progress(done[0], len(pts))
        parts = gather_watched(client, futures, on_done)
    finally:
        if own:
            client.close()
    return merge_blocks(parts)
