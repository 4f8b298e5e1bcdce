"""A seeded, deterministic search of numeric parameters for the best score.

Candidates live in the unit cube (each parameter's interval scaled to [0, 1]). From the
start, each step either samples a fresh point anywhere (one step in eight, to leave a bad
start behind) or moves a few of the incumbent's coordinates by Gaussian steps whose size
grows after a success and shrinks after a failure. A candidate at least as good becomes the
incumbent (sideways moves cross plateaus); the best is the first to reach the highest score.

The candidates depend only on the seed and on the scores seen, so a run of N evaluations gives
the same result on any machine; a time budget only decides how many are made.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from aerovis.tuning.params import NumericParam
from aerovis.tuning.pipeline_yaml import ParamPath

Values = dict[ParamPath, int | float]
EXPLORE_EVERY = 8
STEP_START, STEP_MIN, STEP_MAX = 0.15, 0.01, 0.5


@dataclass
class SearchResult:
    """The start and best values with their scores, and how the search went."""

    start: Values
    start_score: float
    best: Values
    best_score: float
    evaluations: int
    invalid: int
    seconds: float
    stopped_by: str
    history: list[float] = field(default_factory=list)


class _Budget:
    def __init__(self, evaluations: int, seconds: float) -> None:
        self.evaluations, self.seconds = evaluations, seconds
        self.started = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def spent(self, done: int) -> str | None:
        if done >= self.evaluations:
            return "evaluations"
        if self.elapsed() >= self.seconds:
            return "time budget"
        return None


def _values(params: Sequence[NumericParam], units: np.ndarray) -> Values:
    return {p.path: p.value(float(u)) for p, u in zip(params, units, strict=True)}


def search(params: Sequence[NumericParam], score: Callable[[Values], float | None],
           evaluations: int, budget_s: float, seed: int = 0,
           on_step: Callable[[int, float], None] | None = None) -> SearchResult:
    """Maximise `score` (None: an invalid candidate) over `params`, from their start values."""
    rng = np.random.default_rng(seed)
    budget = _Budget(evaluations, budget_s)
    start_units = np.array([p.unit(p.start) for p in params])
    start = _values(params, start_units)
    first = score(start)
    start_score = first if first is not None else 0.0
    incumbent, incumbent_score = start_units, start_score
    best, best_score = start, start_score
    seen = {tuple(start.values())}
    step, done, invalid = STEP_START, 1, 0
    history = [start_score]
    if on_step:
        on_step(done, best_score)
    while (stopped := budget.spent(done)) is None:
        candidate = None
        for _ in range(50):
            if rng.integers(EXPLORE_EVERY) == 0:
                trial = rng.random(len(params))
            else:
                trial = incumbent.copy()
                moved = rng.choice(len(params), size=min(len(params), 1 + rng.integers(3)),
                                   replace=False)
                trial[moved] += rng.normal(0.0, step, size=len(moved))
                trial = np.clip(trial, 0.0, 1.0)
            values = _values(params, trial)
            if tuple(values.values()) not in seen:
                candidate = (trial, values)
                break
        if candidate is None:
            stopped = "no new candidates"
            break
        trial, values = candidate
        seen.add(tuple(values.values()))
        result = score(values)
        done += 1
        if result is None:
            invalid += 1
            step = max(STEP_MIN, step * 0.9)
        elif result >= incumbent_score:
            if result > best_score:
                best, best_score = values, result
                step = min(STEP_MAX, step * 1.5)
            incumbent, incumbent_score = trial, result
        else:
            step = max(STEP_MIN, step * 0.9)
        history.append(best_score)
        if on_step:
            on_step(done, best_score)
    return SearchResult(start, start_score, best, best_score, done, invalid, budget.elapsed(),
                        stopped, history)
