"""Scoring with constraints: give every K-th measured footprint of a recording to an
estimator as an anchor and score the *other* footprints.

An estimator that takes constraints (``supports_constraints``) gets the anchors and
is scored in the map frame with no alignment (the anchors define the frame); one
that does not runs without them and is scored after the usual yaw + translation
alignment, on the same footprints, so the two stay comparable. ``metrics.json``
records which constraints each run used (``constraints``: the counts of
:meth:`~footnav.data.constraints.Constraints.describe`, None when it used none).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from footnav.data.constraints import constraints_from_truth
from footnav.data.model import Recording, Trajectory
from footnav.errors import ConfigError
from footnav.eval.alignment import align_yaw_translation
from footnav.eval.metrics import stance_positions_at


def check_anchor_every(every) -> None:
    """:class:`ConfigError` unless ``every`` (``--anchor-every``) is a whole number >= 2."""
    if isinstance(every, bool) or not (isinstance(every, int) and every >= 2):
        raise ConfigError(f"--anchor-every must be a whole number >= 2 (some footprints must be left to score), got {every!r}")


def anchored_spec(spec, recording: Recording, every: int):
    """``(spec with the anchors, used mask, note)`` for ``recording``: every
    ``every``-th footprint as an anchor (``used`` marks them). A recording without
    footprints, or an estimator without constraints, keeps ``spec`` (note says why)."""
    check_anchor_every(every)
    truth = recording.truth
    if truth is None or truth.footprints is None:
        return spec, None, f"{recording.name}: no measured footprints to anchor"
    if len(truth.footprints) < 2 * every:
        return spec, None, f"{recording.name}: too few measured footprints to anchor one in {every}"
    cons, used = constraints_from_truth(recording, anchor_every=every)
    est = spec.build()
    if not getattr(est, "supports_constraints", False):
        return spec, used, f"{spec.name} takes no constraints: scored without anchors, after alignment"
    return dataclasses.replace(spec, constraints=cons), used, ""


def others_rmse(traj: Trajectory, recording: Recording, used: np.ndarray, map_frame: bool) -> float:
    """Horizontal RMSE (m) of the footprints not in ``used``: as they stand
    (``map_frame``) or after a yaw + translation alignment on those footprints."""
    truth = recording.truth
    est = stance_positions_at(traj, truth.footprint_indices)[:, :2][~used]
    true = np.asarray(truth.footprints, float)[:, :2][~used]
    if not map_frame:
        est = align_yaw_translation(est, true).apply(est)[:, :2]
    return float(np.sqrt(np.mean(np.sum((est - true) ** 2, axis=1))))


def anchored_metrics(traj: Trajectory, recording: Recording, used, spec) -> dict[str, Any]:
    """``anchored_rmse_m`` (the other footprints), ``anchored_rmse_frame`` (``"map"``
    or ``"aligned"``), ``anchor_every`` and ``constraints`` for one run."""
    cons = getattr(spec, "constraints", None)
    out: dict[str, Any] = {"constraints": None if cons is None or cons.empty else cons.describe()}
    if used is None:
        return out
    map_frame = bool(out["constraints"] and out["constraints"].get("anchors"))
    out["anchored_rmse_m"] = others_rmse(traj, recording, used, map_frame)
    out["anchored_rmse_frame"] = "map" if map_frame else "aligned"
    out["anchored_footprints"] = int(np.sum(used))
    return out


__all__ = ["anchored_metrics", "anchored_spec", "check_anchor_every", "others_rmse"]
