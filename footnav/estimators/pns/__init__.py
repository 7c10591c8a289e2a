"""The thesis baseline PNS estimator (Johnson 2016): see :class:`PNS`.

Modules: :mod:`.fqa` (factored quaternion algorithm), :mod:`.complementary`
(adaptive-gain attitude loop), :mod:`.zupt` (integration and per-swing linear
drift removal), :mod:`.presets` (Tables 2-8), :mod:`.plots` (step-plot, gait
phase), :mod:`.estimator` (the :class:`PNS` parameter object).
"""

from footnav.estimators.pns.estimator import PNS
from footnav.estimators.pns.presets import PRESETS

__all__ = ["PNS", "PRESETS"]
