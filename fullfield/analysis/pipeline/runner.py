"""The ``analyze`` chain: DIC -> FRFs -> hybrid EMA -> updating, with stage caching.

Each stage is a function ``stage(inputs, settings, done, progress) -> outputs``
in `analysis.pipeline.stages`, where ``done`` (`analysis.pipeline.outputs.StageOutputs`)
holds the outputs of the stages before it and ``outputs`` is the stage's frozen dataclass
(`DicOutput`, `FrfOutput`, `EmaOutput`, `UpdateOutput`); the stored form of each (what
``results.h5`` and the stage cache hold) is its tree (`StageOutput.to_tree`), made into the
dataclass again here (`StageOutput.from_tree`); a stored tree that does not make one is a
cache miss.
A stage's cache key hashes its own settings section and the key of the stage
before it (the first starts from the input files' fingerprint), so changing
``updating.weighting`` re-runs only the update, and ``start_from`` forces a
stage and everything after it to run again.
"""
from __future__ import annotations

import hashlib
import json
import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.pipeline import stages
from fullfield.analysis.pipeline.inputs import Inputs
from fullfield.analysis.pipeline.outputs import OutputsMismatch, StageOutput, StageOutputs, output_from_tree
from fullfield.analysis.pipeline.settings import AnalysisSettings, section_dict
from fullfield.analysis.pipeline.summary import summarise

__all__ = ["STAGES", "RunResult", "run"]

#: Stage name -> (settings section it depends on, function).
STAGES: dict[str, tuple[str, Callable[..., StageOutput]]] = {
    "dic": ("dic", stages.run_dic),
    "frf": ("frf", stages.run_frf),
    "ema": ("ema", stages.run_ema),
    "update": ("updating", stages.run_update),
}
Progress = Callable[[str, int, int], None]


@dataclass
class RunResult:
    """What one run produced.

    Attributes
    ----------
    outputs : StageOutputs
        Every stage's outputs.
    keys : dict
        Stage name -> cache key.
    recomputed : list of str
        The stages that ran (the others came from the cache).
    summary : dict
        The headline figures (see `analysis.pipeline.summary.summarise`).
    seconds : dict
        Stage name -> wall time of the stages that ran, s.
    run_id : str
        A name of this run, unique (32 hex digits): ``results.h5`` and ``report.html`` of one
        run both carry it, so a file of another run beside them is told apart.
    """

    outputs: StageOutputs
    keys: dict[str, str]
    recomputed: list[str]
    summary: dict[str, Any]
    seconds: dict[str, float]
    run_id: str = field(default_factory=lambda: uuid.uuid4().hex)


def run(inputs: Inputs, settings: AnalysisSettings, *,
        cached: Mapping[str, tuple[str, Mapping[str, Any]]] | None = None,
        start_from: str | None = None, progress: Progress | None = None,
        lookup: Callable[[str, str], Mapping[str, Any] | None] | None = None,
        on_stage: Callable[[str, str, StageOutput], None] | None = None) -> RunResult:
    """Run every stage on `inputs`, reusing `cached` stages whose key is unchanged.

    Parameters
    ----------
    inputs : Inputs
        The records to analyse.
    settings : AnalysisSettings
        The choices of every stage.
    cached : mapping, optional
        Stage name -> (key, outputs tree) from an earlier run (`read_cached_stages`).
    start_from : str, optional
        Re-run this stage and all after it even if cached.
    progress : callable, optional
        ``progress(stage, done, total)`` for progress bars.
    lookup : callable, optional
        ``lookup(stage, key)`` -> the outputs tree kept for that stage and key, or None
        (`analysis.pipeline.stage_cache.StageCache.lookup`); asked when `cached` has no match.
    on_stage : callable, optional
        ``on_stage(stage, key, outputs)``, called the moment each recomputed stage ends, to keep
        its outputs (`analysis.pipeline.stage_cache.StageCache.store`).

    Returns
    -------
    RunResult
        Every stage's outputs, their cache keys, which ran, the summary and the stages' times.

    Raises
    ------
    ArgumentError
        When `start_from` names no stage.
    AnalysisError
        When a stage cannot give an answer.
    """
    if start_from is not None and start_from not in STAGES:
        raise ArgumentError(f"--from {start_from!r}: no such stage; stages: {', '.join(STAGES)}")
    cached = cached or {}
    outputs = StageOutputs()
    keys: dict[str, str] = {}
    recomputed: list[str] = []
    seconds: dict[str, float] = {}
    previous = inputs.identity
    forced = False
    for name, (section, function) in STAGES.items():
        forced = forced or name == start_from
        key = _key(previous, {k: v for k, v in section_dict(settings, section).items()
                              if (section, k) not in NOT_IN_KEY})
        kept = None if forced else _kept(name, cached.get(name), key, lambda: lookup and lookup(name, key))
        if kept is not None:
            outputs = outputs.with_stage(name, kept)
        else:
            started = time.perf_counter()
            output = function(inputs, settings, outputs, progress)
            seconds[name] = time.perf_counter() - started
            outputs = outputs.with_stage(name, output)
            recomputed.append(name)
            forced = True  # everything downstream of a recomputed stage is stale
            if on_stage is not None:
                on_stage(name, key, output)
        keys[name] = key
        previous = key
    return RunResult(outputs, keys, recomputed, summarise(inputs, settings, outputs), seconds)


#: Settings that choose where a stage runs, not what it computes: left out of its cache key.
NOT_IN_KEY = {("dic", "scheduler"), ("dic", "memory_mb")}


def _kept(name: str, hit: tuple[str, Mapping[str, Any]] | None, key: str,
          look: Callable[[], Mapping[str, Any] | None]) -> StageOutput | None:
    """Stage `name`'s outputs kept under `key`: `hit` when its key matches, else `look()`'s.

    A kept tree that does not make the stage's outputs (another version's) is not kept.
    """
    for tree in ((hit[1] if hit is not None and hit[0] == key else None), None):
        tree = tree if tree is not None else look()
        if not tree:
            return None
        try:
            return output_from_tree(name, tree)
        except OutputsMismatch:
            if hit is None or hit[0] != key:
                return None
            hit = None  # the results file's copy is stale: try the stage cache's
    return None


def _key(previous: str, section: Mapping[str, Any]) -> str:
    text = previous + json.dumps(section, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
