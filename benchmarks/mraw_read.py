"""Decode throughput and peak memory of reading ``.mraw`` videos frame by frame.

Writes 2000- and 500-frame videos of 128 x 1024 px at 12 bit (packed) and
16 bit with `save_video` into a temporary folder, then reads each one frame
by frame in a fresh process (so its peak resident set, VmHWM, belongs to the
reading alone) and prints one JSON line:

- ``mpix_s_12bit`` / ``mpix_s_16bit``: decoded megapixels per second over
  the 2000-frame video, best of two reads (page cache warm: the files were
  just written; other jobs share the CPUs);
- ``peak_rss_mb_*`` and ``read_growth_mb_*``: VmHWM after reading, and its
  growth over the resident set before the first timed frame, for both
  lengths (worst of the two reads); equal growth for 500 and 2000 frames shows memory independent of
  video length;
- ``pymraw_*``: the same with pyMRAW's ``load_video`` where pyMRAW is
  importable (it is not a dependency), else null.

Usage: ``python benchmarks/mraw_read.py`` (about a minute; needs ~2 GB of
free disk in the temporary folder).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HEIGHT, WIDTH = 128, 1024
LENGTHS = (2000, 500)


def _status_bytes(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise RuntimeError(f"no {field} in /proc/self/status")


def _speckle_frames(n: int, rng: np.random.Generator):
    """A moving 12-bit speckle pattern, generated one frame at a time."""
    base = rng.integers(0, 4096, size=(HEIGHT, WIDTH + 64), dtype=np.uint16)
    for i in range(n):
        yield base[:, i % 64:i % 64 + WIDTH]


def _child(header: str, n: int, use_pymraw: bool) -> None:
    """Read every frame once; print throughput and memory as JSON."""
    if use_pymraw:
        import pyMRAW  # noqa: F401  (side-by-side comparison only)

        rss0 = _status_bytes("VmRSS")
        start = time.perf_counter()
        frames, _ = pyMRAW.load_video(header)
        total = 0
        for i in range(n):
            total += int(np.asarray(frames[i])[0, 0])
    else:
        from fullfield.drivers.formats.photron import open_video

        video = open_video(header)
        frames = video.frames
        frames[0]  # compile the numba kernel before timing
        rss0 = _status_bytes("VmRSS")
        start = time.perf_counter()
        total = 0
        for i in range(n):
            total += int(frames[i][0, 0])
    elapsed = time.perf_counter() - start
    hwm = _status_bytes("VmHWM")
    print(json.dumps({
        "mpix_s": n * HEIGHT * WIDTH / elapsed / 1e6,
        "peak_rss_mb": hwm / 1e6,
        "read_growth_mb": (hwm - rss0) / 1e6,
        "checksum": total,
    }))


def _run_child(header: Path, n: int, use_pymraw: bool = False) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--child", str(header), str(n), "1" if use_pymraw else "0"],
        capture_output=True, text=True, check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    from fullfield.drivers.formats.photron import save_video

    try:
        import pyMRAW  # noqa: F401
        have_pymraw = True
    except ImportError:
        have_pymraw = False
    rng = np.random.default_rng(2026)
    result: dict = {"frames": list(LENGTHS), "height": HEIGHT, "width": WIDTH, "cpus": os.cpu_count(),
                    "cache": "warm (files just written)"}
    with tempfile.TemporaryDirectory(prefix="mraw_bench_") as folder:
        for bits in (12, 16):
            for n in LENGTHS:
                start = time.perf_counter()
                header = save_video(Path(folder) / f"v{bits}_{n}.cihx", _speckle_frames(n, rng), fps=1000.0,
                                    bits=bits, effective_bits=12)
                write_s = time.perf_counter() - start
                # Best of two reads for speed (other jobs share the CPUs), worst for memory.
                runs = [_run_child(header, n) for _ in range(2)]
                ours = {"mpix_s": max(r["mpix_s"] for r in runs),
                        "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
                        "read_growth_mb": max(r["read_growth_mb"] for r in runs)}
                tag = f"{bits}bit_{n}"
                if n == LENGTHS[0]:
                    result[f"mpix_s_{bits}bit"] = round(ours["mpix_s"], 1)
                    result[f"write_mpix_s_{bits}bit"] = round(n * HEIGHT * WIDTH / write_s / 1e6, 1)
                result[f"peak_rss_mb_{tag}"] = round(ours["peak_rss_mb"], 1)
                result[f"read_growth_mb_{tag}"] = round(ours["read_growth_mb"], 1)
                if have_pymraw:
                    theirs = _run_child(header, n, use_pymraw=True)
                    if n == LENGTHS[0]:
                        result[f"pymraw_mpix_s_{bits}bit"] = round(theirs["mpix_s"], 1)
                    result[f"pymraw_read_growth_mb_{tag}"] = round(theirs["read_growth_mb"], 1)
                else:
                    result[f"pymraw_mpix_s_{bits}bit"] = None
                Path(header).unlink()
                Path(header).with_suffix(".mraw").unlink()
    result["pymraw"] = "compared" if have_pymraw else "not installed"
    print(json.dumps(result))


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        _child(sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1")
    else:
        main()
