"""The thesis's settings tables (Johnson 2016, Tables 2-8) as named presets.

Thresholds apply to the detector metric as is, with the gyro in rad/s (metric
(3.14) ``xyz`` in (rad/s)², (3.13) ``xy`` in rad/s); the thesis labels them deg/s
(see :mod:`footnav.detectors.angular_rate`). The foot tables use (3.14); the shin
and lower-back tables say (3.13); the chest text says the 2-D formula was needed too.
Table 7 (chest) is garbled in the source: it lists two gait thresholds (0.252,
0.235) and two hysteresis counts (2, 5); ``chest`` takes the first pair of the
reference summary's reading (0.252, 5) and ``chest-b`` the other (0.235, 2).

``foot-tuned-200hz`` is not from the thesis: the best of a small grid search
(gait threshold 0.1-2.0, N 3-20, k_d 0-0.1, k_s 1/10, CF threshold 0.35/1.0,
samples to save 20/40) over the 40 pyshoe-vicon trials and the llio-own walks
(both MicroStrain GX3/GX5 at 200-250 Hz). N = 10 at 200 Hz spans 50 ms, about the
thesis's N = 3 at 63 Hz. It was tuned on the data it is reported on.
"""

from __future__ import annotations

from typing import Any


def _table(threshold: float, n: int, save: int, cf: float, k_s: float, k_d: float,
           scale: float = 1.0, metric: str = "xyz") -> dict[str, Any]:
    return {
        "detector__threshold": threshold,
        "detector__n_consecutive": n,
        "detector__metric": metric,
        "samples_to_save": save,
        "cf_threshold": cf,
        "k_s": k_s,
        "k_d": k_d,
        "scale": scale,
    }


PRESETS: dict[str, dict[str, Any]] = {
    # Table 2: the 3DM-GX1 defaults of Calusdian's PNS
    "foot-gx1": _table(0.35, 5, 20, 0.35, 1.0, 0.00075),
    # Table 3: YEI 3-Space, sensor 3, lap 6
    "foot-yei-lap6": _table(0.35, 3, 15, 0.101, 1.0, 0.01175),
    # Table 4: sensors 3 and 4, laps 7-9
    "foot-yei-s3-laps7-9": _table(0.35, 5, 20, 0.35, 1.0, 0.091),
    "foot-yei-s4-laps7-9": _table(0.35, 5, 20, 0.35, 1.0, 0.01175),
    # Table 5: left shin, (3.13)
    "shin": _table(1.0, 5, 20, 1.0, 1.0, 0.005, scale=1.094, metric="xy"),
    # Table 6: lower back, (3.13)
    "lower-back": _table(0.5, 5, 20, 0.5, 1.0, 0.8, scale=12.137, metric="xy"),
    # Table 7: chest (garbled table, two readings)
    "chest": _table(0.252, 5, 20, 0.253, 1.0, 0.8, scale=18.824, metric="xy"),
    "chest-b": _table(0.235, 2, 20, 0.253, 1.0, 0.8, scale=18.824, metric="xy"),
    # Table 8: right foot, 1 / 2 / 3 / 4 averaged co-located IMUs
    "foot-array-1": _table(0.35, 5, 20, 0.35, 1.0, 0.026),
    "foot-array-2": _table(0.35, 5, 20, 0.35, 1.0, 0.01),
    "foot-array-3": _table(0.35, 5, 20, 0.35, 1.0, 0.02),
    "foot-array-4": _table(0.35, 5, 20, 0.35, 1.0, 0.04),
    # not a thesis table: grid-searched on pyshoe-vicon + llio-own (200-250 Hz)
    "foot-tuned-200hz": _table(1.0, 10, 20, 0.35, 1.0, 0.01),
}
