"""Benchmark of sensitivity-based updating: one JSON line of figures.

- seconds per iteration at 999 and at 10 000 elements (5 modes, every element's E, 1000
  measured points, dataset B of the paper's numerical experiment on that mesh): the wall
  time of ``update(..., max_iterations=k)`` minus that of ``max_iterations=0``, over k;
- speed ratio of analytic to forward finite-difference sensitivities at 999 elements (one
  Jacobian each, as one iteration of the paper's method needs; the analytic one timed warm,
  its first call, which loads the compiled kernels, beside it);
- time and zone errors of the whole numerical experiment (dataset B, square weighting,
  the default stopping rule), and of the total-variation prior option beside it.

Run: ``.venv/bin/python benchmarks/updating.py`` (about a minute or two).
"""
from __future__ import annotations

import json
import os
import platform
import time

import numpy as np

from fullfield.analysis.updating import paper
from fullfield.analysis.updating import update
from fullfield.analysis.updating.evaluation import Evaluator
from fullfield.analysis.updating.layout import ParameterLayout


def per_iteration(n_elements: int, iterations: int) -> float:
    truth = paper.reference_beam(n_elements)
    data = paper.dataset_b(np.random.default_rng(1), truth)
    model = paper.initial_beam(n_elements)
    t0 = time.perf_counter()
    update(model, data, parameters="E", max_iterations=0, stop="iterations")
    base = time.perf_counter() - t0
    t0 = time.perf_counter()
    update(model, data, parameters="E", max_iterations=iterations, stop="iterations")
    return (time.perf_counter() - t0 - base) / iterations


def sensitivity_ratio() -> tuple[float, float, float, float]:
    data = paper.dataset_b(np.random.default_rng(1))
    layout = ParameterLayout(paper.initial_beam(), "E")
    ev = Evaluator(layout, [data], "square", "relative", 0.6, 8)
    theta = layout.theta0()
    e = ev.evaluate(theta)
    # The first call loads the compiled kernels from numba's disk cache (or compiles them).
    t0 = time.perf_counter()
    ev.jacobian(theta, e)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    ja = ev.jacobian(theta, e)
    t_an = time.perf_counter() - t0
    t0 = time.perf_counter()
    jf = ev.fd_jacobian(theta, e)
    t_fd = time.perf_counter() - t0
    diff = float(np.abs(ja - jf).max() / np.abs(ja).max())
    return t_an, t_fd, diff, t_first


def experiment(**kw) -> dict:
    data = paper.dataset_b(np.random.default_rng(1))
    t0 = time.perf_counter()
    r = update(paper.initial_beam(), data, parameters="E", weighting="square", **kw)
    t = time.perf_counter() - t0
    z = paper.zone_errors(r.parameters["E"])
    return {"seconds": round(t, 2), "iterations": r.iterations, "zone_error": round(z["inside"], 3),
            "outside_error": round(z["outside"], 4), "centre": z["centre"]}


def main() -> None:
    t_an, t_fd, diff, t_first = sensitivity_ratio()
    out = {
        "benchmark": "updating",
        "machine": f"{platform.machine()} {os.cpu_count()} cores",
        "load_average_start": round(os.getloadavg()[0], 2),
        "s_per_iteration_999": round(per_iteration(999, 5), 3),
        "s_per_iteration_10000": round(per_iteration(10_000, 2), 2),
        "analytic_jacobian_s_999": round(t_an, 3),
        "analytic_jacobian_first_call_s_999": round(t_first, 3),
        "fd_jacobian_s_999": round(t_fd, 2),
        "analytic_over_fd_speedup_999": round(t_fd / t_an, 1),
        "analytic_vs_fd_max_rel_diff": float(f"{diff:.2e}"),
        "experiment_paper": experiment(),
        "experiment_tv": experiment(regularisation="tv", max_iterations=60, tolerance=2e-5),
        "load_average_end": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
