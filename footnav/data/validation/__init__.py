"""Checks shared by the readers: timestamps, finiteness, units, saturation, statics.

Hard problems (a recording that would give a silently wrong answer) raise
:class:`~footnav.errors.DataError` naming the file and sample; soft ones (gaps,
rate drops, saturation) are returned as warning strings, which ``footnav info``
prints and readers keep in ``Recording.metadata["warnings"]``.

Units are checked from physics: at rest the specific force has the magnitude of
gravity (9.81 m/s² — a median near 1 means the file is in g), and a foot's angular
rate peaks at a few rad/s (tens of "rad/s" means deg/s).

The checks live in :mod:`.timing` (timestamps, values, resampling) and
:mod:`.motion` (rest periods, units, saturation, frame agreement); this module
combines them.
"""

from __future__ import annotations

import numpy as np

from footnav.data.model import ImuStream, Recording
from footnav.data.validation.motion import (
    GRAVITY,
    UNIT_TOLERANCE,
    check_gyro,
    check_units,
    find_static_periods,
    gyro_warnings,
    frame_warnings,
    gyro_accel_agreement,
    rest_gravity,
    saturation_warnings,
    unit_warnings,
)
from footnav.data.validation.timing import (
    Gap,
    MAX_ACCEL,
    MAX_GYRO,
    check_finite,
    check_mag_range,
    check_range,
    check_rate,
    check_resample_rate,
    find_gaps,
    recording_gaps,
    check_timestamps,
    merge_duplicate_times,
    resample_recording,
    resample_uniform,
    timing_report,
    timing_warnings,
)
from footnav.data.validation.truth import mask_truth_glitches, truth_glitches, truth_validity, truth_warnings
from footnav.errors import DataError


def validate_stream(stream: ImuStream, path=None, check_unit: bool = True) -> list[str]:
    """All checks for one stream; raises on hard problems, returns warnings.

    Hard: timestamps (finite, increasing, a plausible IMU rate), finite values
    within any sensor's range,
    units (accelerometer magnitude at rest, gyro range, a gyro that is dead,
    too large at rest or too small in motion)."""
    check_timestamps(stream.t, path)
    check_rate(stream, path)
    check_finite(stream.gyro, f"stream {stream.name!r} gyro", path, ["gyro_x", "gyro_y", "gyro_z"])
    check_finite(stream.accel, f"stream {stream.name!r} accel", path, ["accel_x", "accel_y", "accel_z"])
    if stream.mag is not None:
        check_finite(stream.mag, f"stream {stream.name!r} mag", path, ["mag_x", "mag_y", "mag_z"])
    rest = rest_gravity(stream) if check_unit else None
    if check_unit:  # first: a wrong unit is the likelier cause of out-of-range values
        check_units(stream, path, rest)
        check_gyro(stream, path)
    check_range(stream.gyro, MAX_GYRO, f"stream {stream.name!r} gyro", "rad/s", path, ["gyro_x", "gyro_y", "gyro_z"])
    check_range(stream.accel, MAX_ACCEL, f"stream {stream.name!r} accel", "m/s²", path,
                ["accel_x", "accel_y", "accel_z"])
    if stream.mag is not None:
        check_mag_range(stream.mag, f"stream {stream.name!r} mag", path)
    return (timing_warnings(stream) + saturation_warnings(stream) + (unit_warnings(stream, rest) if check_unit else [])
            + gyro_warnings(stream) + frame_warnings(stream))



def validate_recording(rec: Recording, check_unit: bool = True, path=None) -> list[str]:
    """Validate every stream and the truth's indices; returns the warnings (the
    reader's own ``metadata["warnings"]`` first, then truth glitches).

    This is the one validation every reader runs (native files included), and
    ``footnav info`` reports. ``path`` names the file in errors (default
    ``rec.source.path``)."""
    path = path or rec.source.path or None
    warnings = list(rec.metadata.get("warnings", []))
    for s in rec.streams:
        for w in validate_stream(s, path, check_unit):
            if w not in warnings:
                warnings.append(w)
    tr = rec.truth
    n = rec.primary.n_samples
    if tr is not None:
        for key in ("footprint_indices", "step_events"):
            idx = getattr(tr, key)
            if idx is not None and len(idx) and (idx.min() < 0 or idx.max() >= n):
                raise DataError(f"truth {key} index {int(idx.max())} outside the {n} samples", path=path)
        if tr.footprints is not None and not np.all(np.isfinite(tr.footprints)):
            k = int(np.flatnonzero(~np.all(np.isfinite(tr.footprints), axis=1))[0])
            raise DataError(f"truth footprint {k + 1} of {len(tr.footprints)} is not finite "
                            f"({tr.footprints[k].tolist()})", path=path)
        for label, flags in tr.zero_velocity.items():
            if len(flags) != n:
                raise DataError(f"zero-velocity label {label!r} has {len(flags)} samples, stream has {n}", path=path)
        for w in truth_warnings(rec):
            if w not in warnings:
                warnings.append(w)
    return warnings


__all__ = [
    "GRAVITY",
    "Gap",
    "MAX_ACCEL",
    "MAX_GYRO",
    "check_gyro",
    "check_mag_range",
    "check_range",
    "gyro_warnings",
    "check_rate",
    "check_resample_rate",
    "find_gaps",
    "recording_gaps",
    "mask_truth_glitches",
    "truth_glitches",
    "truth_validity",
    "truth_warnings",
    "UNIT_TOLERANCE",
    "check_finite",
    "check_timestamps",
    "check_units",
    "find_static_periods",
    "frame_warnings",
    "gyro_accel_agreement",
    "merge_duplicate_times",
    "resample_recording",
    "resample_uniform",
    "rest_gravity",
    "saturation_warnings",
    "timing_report",
    "timing_warnings",
    "unit_warnings",
    "validate_recording",
    "validate_stream",
]
