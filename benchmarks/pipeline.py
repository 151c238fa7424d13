"""Benchmark of the whole chain: ``acquire --sim`` then ``analyze`` on the default virtual lab.

Prints one JSON line: the wall time of acquiring, of each analysis stage and of the
whole, and the headline errors against the truth (notch location as a fraction of the
beam's length, notch depth and global E relative to the truth) for the camera route and
the accelerometer route. With ``--offcentre`` the off-centre-notch preset is measured too
(a notch at midspan is found even by an eigenvalue-only update, so it proves little).
Both commands run as a user starts them (subprocesses: imports and numba loading
included); stage times come from the analysis itself.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fullfield.analysis.pipeline import read_summary

ROUTES = ("camera", "accelerometer")


def run_case(folder: Path, preset: str | None) -> dict:
    """Acquire and analyse one virtual-lab test in `folder`; return its figures."""
    bin_dir = Path(sys.executable).parent
    session = folder / "session.h5"
    acquire = [str(bin_dir / "acquire"), "--sim", "--out", str(session), "--quiet"]
    if preset:
        acquire[2:2] = ["--preset", preset]
    start = time.perf_counter()
    subprocess.run(acquire, check=True, stdout=subprocess.DEVNULL)
    acquired = time.perf_counter()
    proc = subprocess.run([str(bin_dir / "analyze"), str(session), "--out", str(folder / "res"), "--quiet"],
                          check=True, capture_output=True, text=True)
    done = time.perf_counter()
    stages = {name: float(sec) for name, sec in re.findall(r"(\w+) ([\d.]+) s[,;]", proc.stdout.splitlines()[0])}
    summary = read_summary(folder / "res" / "results.h5")
    out = {"acquire_s": round(acquired - start, 1), "analyze_s": round(done - acquired, 1),
           "total_s": round(done - start, 1), "stage_s": stages}
    for route in ROUTES:
        for key in ("position_error", "depth_error", "E_error"):
            value = summary.get(f"{route}_{key}")
            out[f"{route}_{key}"] = None if value is None else round(float(value), 4)
        out[f"{route}_E_GPa"] = round(float(summary[f"{route}_E_global"]) / 1e9, 2)
        out[f"{route}_iterations"] = int(summary[f"{route}_iterations"])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--offcentre", action="store_true", help="also measure the off-centre-notch preset")
    args = parser.parse_args()
    result = {"benchmark": "pipeline", "cpus": os.cpu_count(), "load_avg_1min": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as tmp:
        cases = {"midspan": None, **({"offcentre": "offcentre-notch"} if args.offcentre else {})}
        for name, preset in cases.items():
            folder = Path(tmp) / name
            folder.mkdir()
            result[name] = run_case(folder, preset)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
