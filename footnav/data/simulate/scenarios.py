"""Walking scenarios: a planar centreline of straights and arcs plus stairs.

A :class:`Path` is a chain of straight lines and circular arcs in the horizontal
NED plane (x north, y east), starting at the origin with heading ``heading0``
(rad, from north towards east). Arc angles are signed: positive turns right
(clockwise seen from above, heading increasing), negative turns left. Stairs are
given along the arc length; the ground's NED z (down) follows them.

Scenarios (all lengths in metres):

* ``track``: the thesis's 404.6 m athletic-track lap: two 100.0 m straights and two
  semicircles of radius (404.6 − 200)/(2π) ≈ 32.56 m, walked counter-clockwise
  (left turns), ending where it started.
* ``corridor``: a 25 m × 12 m rectangle of corridors with four 90° left turns of
  0.8 m radius (≈ 79 m, closed), with indoor magnetic disturbances.
* ``stairs``: 4 m level, 12 steps up (0.28 m run, 0.17 m rise), a landing with a
  U-turn, 12 steps down, 4 m level (not closed).
* ``static``: standing still (for Allan-deviation characterisation).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from footnav.errors import ConfigError

TRACK_LENGTH_M = 404.6
TRACK_STRAIGHT_M = 100.0


@dataclass(frozen=True)
class Stairs:
    """A flight of ``n_steps`` steps starting at arc length ``s_start``; ``rise`` > 0
    goes up (NED z decreases)."""

    s_start: float
    n_steps: int
    run: float = 0.28
    rise: float = 0.17

    @property
    def s_end(self) -> float:
        return self.s_start + self.n_steps * self.run


@dataclass(frozen=True)
class Path:
    """Centreline of a walk (see module docstring).

    ``segments``: tuple of ``("line", length)`` or ``("arc", radius, angle_rad)``.
    """

    name: str
    segments: tuple
    heading0: float = 0.0
    closed: bool = False
    stairs: tuple = ()
    indoor: bool = False
    lap_length: float = 0.0  # > 0: ``segments`` is one lap of this length walked again and again
    _starts: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        starts = [(0.0, 0.0, 0.0, self.heading0)]  # s, x, y, heading at each segment start
        for seg in self.segments:
            s, x, y, h = starts[-1]
            if seg[0] == "line":
                length = float(seg[1])
                starts.append((s + length, x + length * math.cos(h), y + length * math.sin(h), h))
            elif seg[0] == "arc":
                r, ang = float(seg[1]), float(seg[2])
                sign = math.copysign(1.0, ang)
                cx, cy = x - sign * r * math.sin(h), y + sign * r * math.cos(h)
                h2 = h + ang
                starts.append((s + r * abs(ang), cx + sign * r * math.sin(h2), cy - sign * r * math.cos(h2), h2))
            else:
                raise ConfigError(f"path {self.name!r}: unknown segment kind {seg[0]!r}")
        object.__setattr__(self, "_starts", np.array(starts))

    @property
    def length(self) -> float:
        return float(self._starts[-1, 0])

    def point(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (…, 2) and heading (…,) rad at arc lengths ``s`` (clipped to the path)."""
        s = np.clip(np.asarray(s, float), 0.0, self.length)
        k = np.clip(np.searchsorted(self._starts[:, 0], s, side="right") - 1, 0, len(self.segments) - 1)
        s0, x0, y0, h0 = (self._starts[k, i] for i in range(4))
        ds = s - s0
        xy = np.empty(s.shape + (2,))
        heading = np.array(h0, dtype=float, copy=True)
        is_arc = np.array([seg[0] == "arc" for seg in self.segments])[k]
        radius = np.array([seg[1] if seg[0] == "arc" else 1.0 for seg in self.segments])[k]
        sign = np.array([math.copysign(1.0, seg[2]) if seg[0] == "arc" else 0.0 for seg in self.segments])[k]
        line = ~is_arc
        xy[..., 0] = np.where(line, x0 + ds * np.cos(h0), 0.0)
        xy[..., 1] = np.where(line, y0 + ds * np.sin(h0), 0.0)
        h = h0 + sign * ds / radius
        cx, cy = x0 - sign * radius * np.sin(h0), y0 + sign * radius * np.cos(h0)
        xy[..., 0] = np.where(is_arc, cx + sign * radius * np.sin(h), xy[..., 0])
        xy[..., 1] = np.where(is_arc, cy - sign * radius * np.cos(h), xy[..., 1])
        heading = np.where(is_arc, h, heading)
        return xy, heading

    def repeated(self, laps: int) -> "Path":
        """This closed path walked ``laps`` times (same footfalls every lap)."""
        if not (isinstance(laps, (int, np.integer)) and laps >= 1):
            raise ConfigError(f"laps must be a whole number >= 1, got {laps!r}")
        loop = self.closed and not self.stairs and self.length > 0
        if laps == 1:
            return dataclasses.replace(self, lap_length=self.length) if loop and not self.lap_length else self
        if not loop:
            raise ConfigError(f"path {self.name!r} is not a closed level loop; it cannot be walked in laps")
        return Path(self.name, tuple(self.segments) * int(laps), self.heading0, True, (), self.indoor, self.length)

    def ground_z(self, s: np.ndarray) -> np.ndarray:
        """NED z (down) of the ground at arc length ``s``: −(sum of rises climbed)."""
        s = np.asarray(s, float)
        z = np.zeros(s.shape)
        for st in self.stairs:
            n = np.clip(np.ceil((s - st.s_start) / st.run - 1e-9), 0, st.n_steps)
            z -= n * st.rise
        return z

    def footfalls(self, stride_length: float) -> np.ndarray:
        """Arc lengths where one foot is placed: evenly spaced strides of about
        ``stride_length`` on level ground (adjusted to fit each level stretch
        exactly), every second tread on stairs."""
        if stride_length <= 0:
            raise ConfigError(f"stride length must be positive, got {stride_length}")
        if self.length == 0:
            return np.zeros(1)
        if self.lap_length > 0:
            one = np.array(_even(0.0, self.lap_length, stride_length))
            n = int(round(self.length / self.lap_length))
            return np.concatenate([[0.0]] + [one[1:] + j * self.lap_length for j in range(n)])
        marks: list[float] = [0.0]
        level_start = 0.0
        for st in sorted(self.stairs, key=lambda st: st.s_start):
            level_end = st.s_start - st.run / 2
            marks += _even(level_start, level_end, stride_length)[1:]
            marks += [st.s_start + (k + 0.5) * st.run for k in range(1, st.n_steps, 2)]
            if st.n_steps % 2 == 1:
                marks.append(st.s_start + (st.n_steps - 0.5) * st.run)
            level_start = marks[-1]
        marks += _even(level_start, self.length, stride_length)[1:]
        return np.array(marks)


def _even(a: float, b: float, stride: float) -> list[float]:
    n = max(1, int(round((b - a) / stride)))
    return list(a + (b - a) * np.arange(n + 1) / n)


def track() -> Path:
    r = (TRACK_LENGTH_M - 2 * TRACK_STRAIGHT_M) / (2 * math.pi)
    segs = (("line", TRACK_STRAIGHT_M), ("arc", r, -math.pi), ("line", TRACK_STRAIGHT_M), ("arc", r, -math.pi))
    return Path("track", segs, closed=True)


def corridor() -> Path:
    turn = ("arc", 0.8, -math.pi / 2)
    segs = (("line", 25.0), turn, ("line", 12.0), turn, ("line", 25.0), turn, ("line", 12.0), turn)
    return Path("corridor", segs, closed=True, indoor=True)


def stairs() -> Path:
    run, n = 0.28, 12
    up_start = 4.0
    flight = n * run
    landing = 3.0
    r = 0.6
    down_start = up_start + flight + landing + math.pi * r + landing
    segs = (("line", up_start + flight + landing), ("arc", r, -math.pi), ("line", landing + flight + 4.0))
    st = (Stairs(up_start, n, run, 0.17), Stairs(down_start, n, run, -0.17))
    return Path("stairs", segs, closed=False, stairs=st, indoor=True)


def static() -> Path:
    """No walking at all: the foot stands still (sensor characterisation runs)."""
    return Path("static", (("line", 0.0),), closed=True)


SCENARIOS = {"track": track, "corridor": corridor, "stairs": stairs, "static": static}


def scenario_path(name: str) -> Path:
    if name not in SCENARIOS:
        raise ConfigError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return SCENARIOS[name]()
