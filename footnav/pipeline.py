"""One way to describe and run an estimator on a recording, shared by every command.

* :class:`RunSpec`: which estimator, its preset, settings, zero-velocity detector
  (and threshold), the fusion for an IMU array, and constraints (known points,
  returns, laps; filled by the constraints layer, None here).
* :func:`add_spec_args` / :func:`specs_from_args`: the one command-line syntax
  (``--preset``, ``--set K=V`` repeated, ``--detector``, ``--threshold``,
  ``--fusion``) that ``run``, ``compare`` and ``bench`` accept. With several
  estimators ``--set EST:K=V`` targets one; plain ``K=V`` goes to every estimator
  that has the setting (and is an error when none has it).
* :func:`parse_value`: the one strict value parser for settings.
* :func:`prepare` and :func:`run_one`: the one runner used by ``compare``,
  ``bench`` (on Dask workers), tuning and the benchmark scripts. Where it runs
  (in-process, Dask, a process pool) is the caller's business.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from footnav.base import Algorithm, parse_bool
from footnav.data.model import Recording, Trajectory
from footnav.errors import ConfigError, DataError, EstimationError
from footnav.estimators.base import Estimator

#: fusion a single-IMU estimator gets for a multi-IMU recording when none is named
#: (the thesis's plain average: it needs no noise estimate and cannot be misled)
DEFAULT_FUSION = "average"

_NULLS = ("null", "none")


# ------------------------------------------------------------------ values
def parse_value(setting: str, raw: str, current: Any = None, annotation: Any = None) -> Any:
    """A setting's value from command-line text, strictly.

    A setting annotated ``bool`` (or, without an annotation, whose current value is
    a bool) takes only true/false/yes/no/on/off/1/0 (any case); anything else is a one-line
    :class:`ConfigError` naming the setting and the value. Otherwise: ``null`` /
    ``none`` → None, ``true``/``false`` (any case) → bool, JSON numbers, lists,
    dicts and quoted strings, and any other text as a plain string. Never
    evaluated.
    """
    text = raw.strip()
    if annotation in (bool, "bool") or (annotation is None and isinstance(current, bool)):
        return parse_bool(text, setting)
    low = text.lower()
    if low in _NULLS:
        return None
    if low in ("true", "false"):
        return low == "true"
    try:
        value = json.loads(text)
    except (json.JSONDecodeError, ValueError):
        return text
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"setting {setting!r}: {raw!r} is not a finite number")
    return value


def split_setting(text: str) -> tuple[str | None, str, str]:
    """``[EST:]key=value`` → (estimator or None, key in ``set_params`` form, raw value).
    Nested keys may use ``.`` (``detector.threshold``) or ``__``."""
    key, sep, raw = text.partition("=")
    target, colon, name = key.partition(":")
    if not colon:
        target, name = None, key
    name = name.strip()
    if not sep or not name or (colon and not target.strip()):
        raise ConfigError(f"--set expects [ESTIMATOR:]KEY=VALUE, got {text!r}")
    return (target.strip() if target is not None else None), name.replace(".", "__"), raw


def setting_info(obj: Any, key: str) -> tuple[bool, Any, Any]:
    """(has it, current value, annotation) of a ``set_params`` key on ``obj``."""
    head, _, rest = key.partition("__")
    if not isinstance(obj, Algorithm):
        return False, None, None
    fields = {f.name: f for f in dataclasses.fields(obj) if f.init}  # type: ignore[arg-type]
    if head not in fields:
        return False, None, None
    value = getattr(obj, head, None)
    if rest:
        return setting_info(value, rest) if isinstance(value, Algorithm) else (False, None, None)
    return True, value, fields[head].type


def coerce_settings(est: Estimator, raw: Mapping[str, str]) -> dict[str, Any]:
    """``raw`` text settings → values for ``est.set_params`` (:func:`parse_value`
    with each setting's current value deciding whether it is a bool)."""
    out = {}
    for key, text in raw.items():
        if not isinstance(text, str):
            out[key] = text
            continue
        _, current, annotation = setting_info(est, key)
        out[key] = parse_value(key, text, current, annotation)
    return out


# ---------------------------------------------------------------- the spec
@dataclass
class RunSpec:
    """What to run: ``estimator`` (registry name, or a configured
    :class:`Estimator` that is cloned), ``preset``, ``settings`` (``set_params``
    keys; values may still be command-line text, parsed strictly against the
    estimator's parameters), ``detector`` / ``threshold`` (a registered detector
    name and its threshold in the detector's unit), ``fusion`` (strategy for a
    multi-IMU recording), ``constraints`` (a :class:`footnav.data.constraints.Constraints`;
    None: no after-the-fact knowledge; an estimator without ``supports_constraints`` refuses them)
    and ``label`` (the run's name when not the estimator's, e.g. the ablation variant
    ``graph[-rejection]``)."""

    estimator: str | Estimator
    preset: str | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    detector: str | None = None
    threshold: float | None = None
    fusion: str | None = None
    constraints: Any = None
    label: str | None = None

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        if isinstance(self.estimator, Estimator):
            return self.estimator.name or type(self.estimator).__name__
        return self.estimator

    def build(self) -> Estimator:
        """A fresh estimator configured by this spec (unknown or bad settings are a
        :class:`ConfigError` here, before any data is read)."""
        from footnav.estimators import make_estimator

        if isinstance(self.estimator, Estimator):
            est = self.estimator.clone()
            if self.preset:
                est.set_params(**type(est).from_preset(self.preset).get_params(deep=False))
        else:
            est = make_estimator(self.estimator, preset=self.preset)
        if self.detector is not None or self.threshold is not None:
            current = est.current_detector()  # the graph's sits in its stance pipeline
            if current is None:
                raise ConfigError(f"estimator {self.name!r} takes no --detector/--threshold")
            if self.detector:
                from footnav.detectors import make_detector

                det = make_detector(self.detector)
            else:
                det = current.clone()
            if self.threshold is not None:
                det.set_params(threshold=float(self.threshold))
            est.set_params(**{est.detector_setting: det})
        if self.settings:
            est.set_params(**coerce_settings(est, self.settings))
        return est

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (an estimator object becomes its name and parameters)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if self.label is None:  # only ablation variants and the like carry a label
            del d["label"]
        if isinstance(self.estimator, Estimator):
            d["estimator"] = {"name": self.name, **self.estimator.get_params()}
        return d


# --------------------------------------------------------------- the syntax
def add_spec_args(p, multi: bool = False) -> None:
    """The run-spec options every running command accepts. ``multi``: the command
    runs several estimators, so ``--set``/``--preset`` may name one (``EST:``)."""
    est = "[EST:]" if multi else ""
    p.add_argument("--preset", action="append" if multi else "store", default=None,
                   metavar=f"{est}NAME", help="named settings preset of the estimator"
                   + (" (EST:NAME for one estimator; repeatable)" if multi else ""))
    p.add_argument("--set", action="append", metavar=f"{est}KEY=VALUE",
                   help="override a setting (repeatable; nested: detector.threshold=...; booleans "
                        "true/false/yes/no/on/off/1/0)" + ("; EST:KEY=VALUE for one estimator, KEY=VALUE for "
                                                            "every estimator that has KEY" if multi else ""))
    p.add_argument("--detector", default=None,
                   help="zero-velocity detector name (shoe, shoe-adaptive, ared, amvd, mbgtd, angular-rate, labels)")
    p.add_argument("--threshold", type=float, default=None, help="detector threshold in the detector's unit")
    p.add_argument("--fusion", default=None, help="fuse an IMU array into one virtual IMU first (average, weighted, ...)")


def parse_specs(estimators: Sequence[str | Estimator], sets: Sequence[str] | None = None,
                presets: Sequence[str] | str | None = None, detector: str | None = None,
                threshold: float | None = None, fusion: str | None = None,
                notes: list[str] | None = None) -> list[RunSpec]:
    """One :class:`RunSpec` per estimator from the command-line syntax (module
    docstring). Every ``--set`` and ``--preset`` must reach at least one estimator;
    ``--detector``/``--threshold`` go to those that take a detector. A bare
    ``--set``/``--preset`` that reaches only some of several estimators appends a
    line naming the others to ``notes`` (a setting is not silently dropped)."""
    specs = [RunSpec(e, fusion=fusion) for e in estimators]
    by_name = {s.name: s for s in specs}
    if len(by_name) != len(specs):
        raise ConfigError(f"estimator names must be unique, got {[s.name for s in specs]}")
    protos = {s.name: _prototype(s) for s in specs}
    if isinstance(presets, str):
        presets = [presets]
    for item in presets or []:
        target, colon, name = item.partition(":")
        if not colon:
            target, name = None, item
        chosen = _targets(by_name, target, f"--preset {item}")
        if target is None:
            chosen = [s for s in chosen if protos[s.name] is None or name in type(protos[s.name]).presets]
            if not chosen:
                raise ConfigError(f"--preset {name}: no estimator of {', '.join(by_name)} has that preset")
            _note_skipped(notes, f"--preset {item}", by_name, chosen, "has no such preset")
        for s in chosen:
            s.preset = name.strip()
    for item in sets or []:
        target, key, raw = split_setting(item)
        chosen = _targets(by_name, target, f"--set {item}")
        if target is None and len(specs) > 1:
            chosen = [s for s in chosen if protos[s.name] is None or setting_info(protos[s.name], key)[0]]
            if not chosen:
                raise ConfigError(f"--set {item}: no estimator of {', '.join(by_name)} has a setting {key!r}")
            _note_skipped(notes, f"--set {item}", by_name, chosen, f"has no setting {key!r}")
        for s in chosen:
            s.settings[key] = raw
    if detector is not None or threshold is not None:
        takers = [s for s in specs if protos[s.name] is None or protos[s.name].current_detector() is not None]
        if not takers:
            raise ConfigError(f"none of {', '.join(by_name)} takes --detector/--threshold")
        _note_skipped(notes, "--detector/--threshold", by_name, takers, "takes no detector")
        for s in takers:
            s.detector, s.threshold = detector, threshold
    return specs


def _note_skipped(notes: list[str] | None, what: str, by_name: dict[str, RunSpec], chosen: list[RunSpec],
                  why: str) -> None:
    skipped = [n for n in by_name if all(s.name != n for s in chosen)]
    if notes is not None and skipped:
        notes.append(f"{what} applies to {', '.join(s.name for s in chosen)} only: "
                     f"{', '.join(skipped)} {why}")


def _prototype(spec: RunSpec) -> Estimator | None:
    """A default instance to look settings up on; None when not in this build."""
    from footnav.errors import EstimatorUnavailable

    if isinstance(spec.estimator, Estimator):
        return spec.estimator
    from footnav.estimators import estimator_class

    try:
        return estimator_class(spec.estimator)()
    except EstimatorUnavailable:
        return None


def _targets(by_name: dict[str, RunSpec], target: str | None, what: str) -> list[RunSpec]:
    if target is None:
        return list(by_name.values())
    if target not in by_name:
        raise ConfigError(f"{what}: {target!r} is not one of the estimators ({', '.join(by_name)})")
    return [by_name[target]]


def specs_from_args(args, estimators: Sequence[str], notes: list[str] | None = None) -> list[RunSpec]:
    """:func:`parse_specs` from the options of :func:`add_spec_args`."""
    return parse_specs(estimators, getattr(args, "set", None), getattr(args, "preset", None),
                       getattr(args, "detector", None), getattr(args, "threshold", None),
                       getattr(args, "fusion", None), notes=notes)


# ------------------------------------------------------------------ running
def prepare(recording: Recording, spec: RunSpec, est: Estimator | None = None,
            default_fusion: str | None = DEFAULT_FUSION, label: str | None = None) -> tuple[Recording, list[str]]:
    """The recording the estimator runs on, and notes. An IMU array is fused by
    ``spec.fusion`` for a single-IMU estimator; when none is named, by
    ``default_fusion`` with a note (``None``: a :class:`DataError` asking for
    ``--fusion``, what ``footnav run`` does). An array-aware estimator with a
    ``fusion`` setting gets the fusion as that setting instead. ``est`` (default
    ``spec.build()``) is updated in place; ``label`` names the recording in notes."""
    est = spec.build() if est is None else est
    notes: list[str] = []
    fusion = spec.fusion
    if fusion is None and len(recording.streams) > 1 and not est.supports_arrays:
        if default_fusion is None:
            require_single_stream(recording, f"estimator {est.name!r}")
        fusion = default_fusion
        notes.append(f"{label or recording.name} has {len(recording.streams)} IMU streams: {spec.name} ran on their "
                     f"'{fusion}' fusion (pass fusion=/--fusion to choose)")
    if fusion:
        from footnav.arrays.fusion import make_fusion

        if est.supports_arrays and "fusion" in est.get_params(deep=False):
            est.set_params(fusion=fusion)
            return recording, notes
        if est.supports_arrays and len(recording.streams) > 1:
            # an array-aware estimator asked for a fusion runs on it, and says so
            notes.append(f"{spec.name} ran on the '{fusion}' fusion of {label or recording.name}'s "
                         f"{len(recording.streams)} IMU streams (one virtual IMU, not one bias chain per unit; "
                         "leave out --fusion to use every stream)")
        return make_fusion(fusion).fuse(recording), notes
    return recording, notes


def require_single_stream(rec: Recording, what: str) -> None:
    if len(rec.streams) > 1:
        raise DataError(
            f"recording has {len(rec.streams)} IMU streams; {what} uses one: pass --fusion average|weighted",
            path=rec.source.path or None,
        )


@dataclass
class Run:
    """One estimator run: ``trajectory``, ``notes`` (the preparation's),
    ``estimator_notes`` (:meth:`Estimator.notes`), ``runtime_s`` (wall-clock of ``estimate`` alone),
    ``settings`` (the estimator's complete parameters), ``estimator`` (the object,
    for its figures and results) and ``input`` (the recording it ran on)."""

    spec: RunSpec
    trajectory: Trajectory
    notes: list[str]
    estimator_notes: list[str]
    runtime_s: float
    settings: dict[str, Any]
    estimator: Estimator
    input: Recording


def run_one(spec: RunSpec, recording: Recording, default_fusion: str | None = DEFAULT_FUSION,
            label: str | None = None) -> Run:
    """Build, :func:`prepare` (``default_fusion``, ``label``), estimate. A
    trajectory with a non-finite position is an :class:`EstimationError` (never a
    silent NaN path); other errors propagate."""
    est = spec.build()
    rec, notes = prepare(recording, spec, est, default_fusion, label)
    cons = spec.constraints
    if cons is not None and not cons.empty and not est.supports_constraints:
        raise ConfigError(f"estimator {est.name!r} takes no constraints (anchors, revisits, closed loop, laps); "
                          "run it without them")
    t0 = time.perf_counter()
    traj = est.estimate(rec, constraints=cons) if cons is not None and not cons.empty else est.estimate(rec)
    elapsed = time.perf_counter() - t0
    if not traj.estimator:
        traj = dataclasses.replace(traj, estimator=spec.name)
    from footnav.arrays.fusion import fusion_extras

    fx = fusion_extras(rec)  # the fusion's per-member weights and noise scales, for the report
    if fx:
        traj = dataclasses.replace(traj, extras={**fx, **traj.extras})
    bad = ~np.all(np.isfinite(traj.position), axis=1)
    if np.any(bad):
        raise EstimationError(f"non-finite position from sample {int(np.flatnonzero(bad)[0])}")
    return Run(spec=spec, trajectory=traj, notes=notes, estimator_notes=list(est.notes()), runtime_s=elapsed,
               settings=est.get_params(), estimator=est, input=rec)


__all__ = ["DEFAULT_FUSION", "Run", "RunSpec", "add_spec_args", "coerce_settings", "parse_specs", "parse_value",
           "setting_info",
           "prepare", "require_single_stream", "run_one", "specs_from_args", "split_setting"]
