"""The one interface every estimator shares.

An estimator is an :class:`~footnav.base.Algorithm` (a dataclass of settings) with
:meth:`Estimator.estimate`: a :class:`~footnav.data.model.Recording` in, a
:class:`~footnav.data.model.Trajectory` out (one row per primary-stream sample,
NED, origin at the first sample). :meth:`Estimator.run` does the same and keeps the
result in ``trajectory_``.

Class attributes:

* ``name``: registry name (``"pns"``, ``"ekf"``, ``"ekf-rts"``, ``"graph"``).
* ``presets``: optional mapping of preset name → dict of settings
  (:meth:`from_preset`).
* ``detector_setting``: the :meth:`~footnav.base.Algorithm.set_params` name of the
  zero-velocity detector (``"detector"``; the graph's is inside its stance
  pipeline, ``"stance__detector"``), so ``--detector`` and tuning reach it.
* ``supports_arrays``: True if the estimator uses every stream of a multi-IMU
  recording itself (the graph smoother's per-sensor bias chains); others need the
  array fused into one virtual IMU first (:mod:`footnav.arrays.fusion`).
* ``supports_constraints``: True if :meth:`Estimator.estimate` takes
  ``constraints=`` (:class:`footnav.data.constraints.Constraints`: anchors,
  revisits, closed loop, laps known after the walk).
* ``kind``: ``"filter"`` (the estimate at each sample uses only the samples up to
  it: pns, ekf) or ``"smoother"`` (it uses the whole recording: ekf-rts, graph).
  The comparison report sets the best of each kind against the other
  (:func:`footnav.eval.compare.verdict`), so the label is defined here, once.
"""

from __future__ import annotations

import copy
from typing import Any, ClassVar, Mapping

from footnav.base import Algorithm
from footnav.data.model import Recording, Trajectory
from footnav.errors import ConfigError


class Estimator(Algorithm):
    name: ClassVar[str] = ""
    presets: ClassVar[Mapping[str, Mapping[str, Any]]] = {}
    supports_arrays: ClassVar[bool] = False
    supports_constraints: ClassVar[bool] = False
    kind: ClassVar[str] = "filter"
    detector_setting: ClassVar[str] = "detector"

    def current_detector(self):
        """The zero-velocity detector at :attr:`detector_setting`, or None."""
        obj = self
        for part in self.detector_setting.split("__"):
            obj = obj.get_params(deep=False).get(part) if isinstance(obj, Algorithm) else None
        return obj

    def estimate(self, recording: Recording) -> Trajectory:  # pragma: no cover - abstract
        raise NotImplementedError

    def run(self, recording: Recording):
        """Estimate and keep the result in ``self.trajectory_``; returns ``self``."""
        self.trajectory_ = self.estimate(recording)
        return self

    @classmethod
    def from_preset(cls, preset: str, **overrides: Any):
        """An estimator configured by a named preset, then ``overrides``."""
        if preset not in cls.presets:
            known = ", ".join(sorted(cls.presets)) or "none"
            raise ConfigError(f"estimator {cls.name!r} has no preset {preset!r}; presets: {known}")
        est = cls()
        est.set_params(**copy.deepcopy(dict(cls.presets[preset])))  # a preset may hold parameter objects
        if overrides:
            est.set_params(**overrides)
        return est

    def plot_names(self, recording_name: str) -> list[str]:
        """The file names :meth:`plots` may write for a recording of this name, so a
        command can check them before the work; none by default."""
        return []

    def plots(self, recording: Recording, trajectory: Trajectory, outdir, force: bool = False) -> list:
        """Write estimator-specific figures into ``outdir`` (atomically; existing
        files only with ``force``); returns their paths. Estimators without figures
        of their own return an empty list."""
        return []

    def notes(self) -> list[str]:
        """One-line remarks on the last :meth:`estimate` for a person at the
        command line: what an adaptive step chose (``footnav run`` prints them).
        Estimators with nothing to add return an empty list."""
        return []
