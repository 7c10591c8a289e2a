"""Runtimes that measure the estimator, not its first-call compilation.

The EKF's kernels are numba functions compiled on first use (tens of seconds), the
graph imports gtsam and builds its factor classes once per process. A runtime that
includes that is not the estimator's cost on a recording. So ``footnav compare``
and ``footnav bench`` first run each estimator on a short head of a recording
(:func:`warm_up`, once per estimator and process) and time the real run after it.
The warm-up's own cost is reported separately:

* ``warmup_s``: the first short run (compilation, imports and the run itself);
* ``warm_short_s``: the same short run again, now warm;
* ``compile_s``: ``warmup_s - warm_short_s`` (clipped at 0), the one-off cost.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable

import numpy as np

from footnav.data.model import Recording

#: seconds of the recording the warm-up runs on: long enough for a few stances so
#: that every code path (detector, ZUPT update, smoothing) is compiled, short enough
#: to cost little once compiled
WARMUP_SECONDS = 10.0


def head(recording: Recording, seconds: float = WARMUP_SECONDS) -> Recording:
    """The first ``seconds`` of every stream (by the primary stream's clock), without
    truth; the whole recording when it is shorter."""
    t_end = recording.primary.t[0] + float(seconds)
    streams = [s.slice(0, max(int(np.searchsorted(s.t, t_end, side="right")), min(2, s.n_samples)))
               for s in recording.streams]
    return dataclasses.replace(recording, streams=tuple(streams), truth=None)


def warm_up(run: Callable[[Recording], Any], recording: Recording,
            seconds: float = WARMUP_SECONDS) -> dict[str, Any]:
    """Call ``run`` (one estimator run, e.g. ``lambda r: est.clone().estimate(r)``)
    twice on :func:`head` of ``recording``; the timings of the module docstring,
    plus ``warmup_samples`` and ``warmup_error`` (the one-line message when the
    short run failed: then the compile cost lands in the first timed run and
    ``compile_s`` is None)."""
    short = head(recording, seconds)
    out: dict[str, Any] = {"warmup_s": None, "warm_short_s": None, "compile_s": None,
                           "warmup_samples": short.primary.n_samples, "warmup_error": None}
    try:
        t0 = time.perf_counter()
        run(short)
        out["warmup_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        run(short)
        out["warm_short_s"] = time.perf_counter() - t0
    except Exception as exc:  # the short head is not what is measured: report, go on
        out["warmup_error"] = f"{type(exc).__name__}: {exc}"
        return out
    out["compile_s"] = max(out["warmup_s"] - out["warm_short_s"], 0.0)
    return out


__all__ = ["WARMUP_SECONDS", "head", "warm_up"]
