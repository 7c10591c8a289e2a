"""Scores several benchmark scripts share."""

from __future__ import annotations

from footnav.estimators import make_estimator
from footnav.eval.metrics import evaluate


def ate(name: str, rec) -> float:
    """Horizontal ATE (m, yaw + translation alignment) of estimator ``name`` at its
    defaults on ``rec``; NaN, with a line saying why, when it fails (a failure is a
    result in a benchmark)."""
    try:
        return float(evaluate(make_estimator(name).estimate(rec), rec)["ate_m"])
    except Exception as exc:
        print(f"{rec.name} {name}: {exc}")
        return float("nan")
