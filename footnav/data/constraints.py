"""What a user knows about a walk after the mission: anchors, revisits, a closed
loop, laps. Plain data; the graph smoother turns them into factors
(:mod:`footnav.estimators.graph.constraints`).

Map frame: local-level, x and y horizontal, z down, right-handed (like NED, but
its horizontal axes are the map's). Bring a z-up map (a floor plan, a tile grid
with y to the left) into it by negating y (and z): a rotation cannot undo the
mirror. Times are in the recording's seconds, the same ``t`` as the output.

* :class:`Anchor`: the foot stood at ``(x, y[, z])`` at time ``t`` (1-σ
  ``sigma_m`` per axis; 0.05 m by default, a footprint placed on a marked point).
* :class:`Revisit`: the foot stood at the same place at ``t1`` and ``t2``.
* ``closed_loop``: the first and last stances are at the same place.
* :class:`Laps`: lap boundary times where the walker passes the same start point;
  each boundary is a revisit of the first, and the laps are the smoother's windows.

CSV files (header row required, extra columns refused, ``#`` comment lines skipped):
anchors ``t,x,y[,z][,sigma_m]``; revisits ``t1,t2[,sigma_m]``; laps ``t``. Every
problem is a one-line :class:`~footnav.errors.DataError` naming the file and line.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from footnav.errors import ConfigError, DataError

#: 1-σ of an anchor or revisit when the file gives none, m (a footprint on a marked point)
DEFAULT_SIGMA_M = 0.05

__all__ = [
    "DEFAULT_SIGMA_M", "Anchor", "Revisit", "Laps", "Constraints",
    "read_anchors", "read_revisits", "read_laps", "parse_laps",
    "anchors_from_footprints", "constraints_from_truth",
]


def _positive(name: str, v: float, where: str) -> float:
    if not (isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
        raise ConfigError(f"{where}{name} must be a positive number, got {v!r}")
    return float(v)


def _finite(name: str, v, where: str) -> float:
    if not (isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and math.isfinite(v)):
        raise ConfigError(f"{where}{name} must be a finite number, got {v!r}")
    return float(v)


#: m: the largest anchor coordinate; a local-level map frame spans a site, not a
#: continent (geodetic or projected coordinates must be made local first)
MAX_MAP_COORDINATE = 1e6


def _coordinate(name: str, v, where: str) -> float:
    v = _finite(name, v, where)
    if abs(v) > MAX_MAP_COORDINATE:
        raise ConfigError(f"{where}{name} = {v:g} m is beyond ±{MAX_MAP_COORDINATE:g} m: the map frame is local "
                          "(subtract a local origin from projected coordinates first)")
    return v


@dataclass(frozen=True)
class Anchor:
    """A known foot position (map frame, m) at time ``t`` (s). ``z`` None: horizontal
    only. ``source`` says where it came from (``"anchors.csv line 4"``) for messages."""

    t: float
    x: float
    y: float
    z: float | None = None
    sigma_m: float = DEFAULT_SIGMA_M
    source: str = ""

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else "anchor: "
        object.__setattr__(self, "t", _finite("t", self.t, where))
        for name in ("x", "y"):
            object.__setattr__(self, name, _coordinate(name, getattr(self, name), where))
        if self.z is not None:
            object.__setattr__(self, "z", _coordinate("z", self.z, where))
        object.__setattr__(self, "sigma_m", _positive("sigma_m", self.sigma_m, where))

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, np.nan if self.z is None else self.z])

    def label(self) -> str:
        return self.source or f"anchor t={self.t:g} s"


@dataclass(frozen=True)
class Revisit:
    """The foot was at the same place at ``t1`` and ``t2`` (s), 1-σ ``sigma_m`` per axis."""

    t1: float
    t2: float
    sigma_m: float = DEFAULT_SIGMA_M
    source: str = ""

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else "revisit: "
        object.__setattr__(self, "t1", _finite("t1", self.t1, where))
        object.__setattr__(self, "t2", _finite("t2", self.t2, where))
        object.__setattr__(self, "sigma_m", _positive("sigma_m", self.sigma_m, where))
        if self.t1 == self.t2:
            raise ConfigError(f"{where}t1 and t2 are both {self.t1:g} s; a revisit needs two different times")

    def label(self) -> str:
        return self.source or f"revisit {self.t1:g}/{self.t2:g} s"


@dataclass(frozen=True)
class Laps:
    """Lap boundary times (s, strictly increasing) where the walker passes the same
    start point. Boundary ``i > 0`` is a revisit of boundary 0 (1-σ ``sigma_m``)."""

    times: tuple[float, ...]
    sigma_m: float = DEFAULT_SIGMA_M
    source: str = ""

    def __post_init__(self) -> None:
        where = f"{self.source}: " if self.source else "laps: "
        times = tuple(_finite("lap time", float(v) if isinstance(v, (int, np.integer)) else v, where) for v in self.times)
        if len(times) < 2:
            raise ConfigError(f"{where}{'no lap times' if not times else f'one lap time ({times[0]:g} s)'}; "
                              "laps need at least two boundaries (the start and one return)")
        d = np.diff(times)
        if np.any(d == 0):
            raise ConfigError(f"{where}duplicate lap time {times[int(np.flatnonzero(d == 0)[0])]:g} s")
        if np.any(d < 0):
            raise ConfigError(f"{where}lap times must increase ({times[int(np.flatnonzero(d < 0)[0]) + 1]:g} s after "
                              f"{times[int(np.flatnonzero(d < 0)[0])]:g} s)")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "sigma_m", _positive("sigma_m", self.sigma_m, where))

    def revisits(self) -> list[Revisit]:
        """Each boundary after the first as a revisit of the first."""
        lab = self.source or "laps"
        return [Revisit(self.times[0], t, self.sigma_m, f"{lab} boundary {i}") for i, t in enumerate(self.times[1:], 1)]


@dataclass(frozen=True)
class Constraints:
    """Everything known after the walk; empty by default. ``describe()`` is the
    record kept in metrics.json and the report."""

    anchors: tuple[Anchor, ...] = ()
    revisits: tuple[Revisit, ...] = ()
    closed_loop: bool = False
    laps: Laps | None = None
    closed_loop_sigma_m: float = DEFAULT_SIGMA_M

    def __post_init__(self) -> None:
        object.__setattr__(self, "anchors", tuple(self.anchors))
        object.__setattr__(self, "revisits", tuple(self.revisits))
        for a in self.anchors:
            if not isinstance(a, Anchor):
                raise ConfigError(f"constraints: anchors must be Anchor objects, got {type(a).__name__}")
        for r in self.revisits:
            if not isinstance(r, Revisit):
                raise ConfigError(f"constraints: revisits must be Revisit objects, got {type(r).__name__}")
        if self.laps is not None and not isinstance(self.laps, Laps):
            object.__setattr__(self, "laps", Laps(tuple(self.laps)))
        if not isinstance(self.closed_loop, bool):
            raise ConfigError(f"constraints: closed_loop must be true or false, got {self.closed_loop!r}")
        _positive("closed_loop_sigma_m", self.closed_loop_sigma_m, "constraints: ")
        seen: dict[float, str] = {}
        for a in self.anchors:
            if a.t in seen:
                raise DataError(f"{a.label()}: duplicate anchor time {a.t:g} s (also {seen[a.t]})")
            seen[a.t] = a.label()

    @property
    def empty(self) -> bool:
        return not (self.anchors or self.revisits or self.closed_loop or self.laps is not None)

    def all_revisits(self) -> list[Revisit]:
        """The revisits plus each lap boundary's (not the closed loop, which is
        tied to stances, not times)."""
        return list(self.revisits) + (self.laps.revisits() if self.laps is not None else [])

    def times(self) -> list[tuple[float, str]]:
        """Every constraint time with its label."""
        out = [(a.t, a.label()) for a in self.anchors]
        for r in self.all_revisits():
            out += [(r.t1, r.label()), (r.t2, r.label())]
        return out

    def check_times(self, t0: float, t1: float, recording: str = "the recording") -> None:
        """One-line error for the first constraint time outside ``[t0, t1]`` s."""
        for t, lab in self.times():
            if not (t0 <= t <= t1):
                raise DataError(f"{lab}: time {t:.10g} s is outside {recording} ({t0:.10g}-{t1:.10g} s)")

    def describe(self) -> dict:
        """JSON-ready summary: counts and the times of laps."""
        out: dict = {"anchors": len(self.anchors), "revisits": len(self.revisits), "closed_loop": bool(self.closed_loop)}
        out["laps"] = 0 if self.laps is None else len(self.laps.times)
        if self.anchors:
            out["anchor_3d"] = sum(a.z is not None for a in self.anchors)
        return out

    def merged(self, other: "Constraints") -> "Constraints":
        laps = other.laps if other.laps is not None else self.laps
        return replace(self, anchors=self.anchors + other.anchors, revisits=self.revisits + other.revisits,
                       closed_loop=self.closed_loop or other.closed_loop, laps=laps)


# ---------------------------------------------------------------- CSV readers
def _rows(path: str | Path, required: Sequence[str], optional: Sequence[str]):
    """(line number, {column: float or None}) for each data row of a constraint CSV."""
    from footnav.data.readers._files import input_problem

    path = Path(path)
    problem = input_problem(path)  # a missing file, a folder, a pipe (reading one blocks)
    if problem:
        raise DataError(problem, path=path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError("no such file", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"cannot read ({type(exc).__name__})", path=path) from None
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), 1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"empty; expected a header {','.join(required)}", path=path)
    hline, header_text = lines[0]
    header = [h.strip().lower() for h in next(csv.reader([header_text]))]
    allowed = list(required) + list(optional)
    missing = [c for c in required if c not in header]
    if missing:
        raise DataError(f"header {header_text.strip()!r} lacks column(s) {', '.join(missing)} "
                        f"(expected {','.join(required)}{'[,' + ','.join(optional) + ']' if optional else ''})",
                        path=path, line=hline)
    extra = [c for c in header if c not in allowed]
    if extra or len(set(header)) != len(header):
        what = f"unknown column(s) {', '.join(extra)}" if extra else "repeated column names"
        raise DataError(f"{what}; allowed: {','.join(allowed)}", path=path, line=hline)
    out = []
    for lineno, ln in lines[1:]:
        cells = next(csv.reader([ln]))
        if len(cells) != len(header):
            raise DataError(f"{len(cells)} fields, the header has {len(header)}", path=path, line=lineno)
        row: dict[str, float | None] = {}
        for name, cell in zip(header, cells):
            cell = cell.strip()
            if cell == "" and name in optional:
                row[name] = None
                continue
            try:
                v = float(cell)
            except ValueError:
                raise DataError(f"{name} is {cell!r}, not a number", path=path, line=lineno, ) from None
            if not math.isfinite(v):
                raise DataError(f"{name} is {cell!r}, not a finite number", path=path, line=lineno)
            row[name] = v
        out.append((lineno, row))
    if not out:
        raise DataError("no data rows after the header", path=path)
    return path, out


def _sigma(row, path, lineno, default) -> float:
    s = row.get("sigma_m")
    if s is None:
        return default
    if s <= 0:
        raise DataError(f"sigma_m is {s:g}; it must be > 0", path=path, line=lineno)
    return s


def read_anchors(path: str | Path, default_sigma_m: float = DEFAULT_SIGMA_M) -> tuple[Anchor, ...]:
    """Anchors from a CSV ``t,x,y[,z][,sigma_m]`` (map frame, m; see the module docstring)."""
    path, rows = _rows(path, ("t", "x", "y"), ("z", "sigma_m"))
    out, seen = [], {}
    for lineno, r in rows:
        if r["t"] in seen:
            raise DataError(f"duplicate time {r['t']:g} s (also line {seen[r['t']]})", path=path, line=lineno)
        seen[r["t"]] = lineno
        out.append(Anchor(r["t"], r["x"], r["y"], r.get("z"), _sigma(r, path, lineno, default_sigma_m),
                          source=f"{path} line {lineno}"))
    return tuple(out)


def read_revisits(path: str | Path, default_sigma_m: float = DEFAULT_SIGMA_M) -> tuple[Revisit, ...]:
    """Revisits from a CSV ``t1,t2[,sigma_m]``."""
    path, rows = _rows(path, ("t1", "t2"), ("sigma_m",))
    out, seen = [], {}
    for lineno, r in rows:
        if r["t1"] == r["t2"]:
            raise DataError(f"t1 and t2 are both {r['t1']:g} s", path=path, line=lineno)
        key = (min(r["t1"], r["t2"]), max(r["t1"], r["t2"]))
        if key in seen:
            raise DataError(f"duplicate revisit {key[0]:g}/{key[1]:g} s (also line {seen[key]})", path=path, line=lineno)
        seen[key] = lineno
        out.append(Revisit(r["t1"], r["t2"], _sigma(r, path, lineno, default_sigma_m), source=f"{path} line {lineno}"))
    return tuple(out)


def read_laps(path: str | Path, sigma_m: float = DEFAULT_SIGMA_M) -> Laps:
    """Lap boundary times from a CSV with a ``t`` column (strictly increasing)."""
    path, rows = _rows(path, ("t",), ())
    seen: dict[float, int] = {}
    prev = None
    for lineno, r in rows:
        if r["t"] in seen:
            raise DataError(f"duplicate time {r['t']:g} s (also line {seen[r['t']]})", path=path, line=lineno)
        if prev is not None and r["t"] < prev:
            raise DataError(f"lap time {r['t']:g} s comes before the previous {prev:g} s", path=path, line=lineno)
        seen[r["t"]] = lineno
        prev = r["t"]
    return Laps(tuple(r["t"] for _, r in rows), sigma_m, source=str(path))


def parse_laps(text: str, sigma_m: float = DEFAULT_SIGMA_M) -> Laps:
    """``--laps`` value: a CSV file name, or a comma-separated list of times in s."""
    if not text.strip():
        raise ConfigError("--laps is empty; give a CSV file with a t column or times in s, e.g. 10.2,300.9")
    p = Path(text)
    if p.suffix.lower() == ".csv" or p.exists():
        return read_laps(p, sigma_m)
    fields = text.split(",")
    if any(not v.strip() for v in fields):
        raise ConfigError(f"--laps {text!r}: an empty time in the list")
    try:
        times = tuple(float(v) for v in fields)
    except ValueError:
        raise ConfigError(f"--laps {text!r}: neither a CSV file nor a comma-separated list of times in s") from None
    try:
        return Laps(times, sigma_m, source="--laps")
    except ConfigError as exc:
        raise ConfigError(str(exc)) from None


# ------------------------------------------------- truth → constraints (evaluation)
def anchors_from_footprints(recording, every: int = 10, sigma_m: float = DEFAULT_SIGMA_M, start: int = 0):
    """Every ``every``-th measured footprint of ``recording.truth`` (from ``start``)
    as a horizontal anchor at its sample's time; returns ``(anchors, used)`` with
    ``used`` the (K,) bool mask of footprints given away (score the others).

    The truth's frame is z-down (readers convert z-up sources), so its x, y are
    map coordinates as they stand."""
    truth = recording.truth
    if truth is None or truth.footprints is None:
        raise DataError(f"{recording.name}: the truth has no measured footprints to take anchors from")
    if not (isinstance(every, (int, np.integer)) and every >= 1):
        raise ConfigError(f"anchor spacing must be a whole number >= 1, got {every!r}")
    idx = np.asarray(truth.footprint_indices, np.int64)
    fp = np.asarray(truth.footprints, float)
    t = np.asarray(recording.primary.t, float)
    used = np.zeros(len(idx), bool)
    used[int(start)::int(every)] = True
    anchors = []
    for k in np.flatnonzero(used):
        anchors.append(Anchor(float(t[idx[k]]), float(fp[k, 0]), float(fp[k, 1]), None, sigma_m,
                              source=f"{recording.name} footprint {k}"))
    return tuple(anchors), used


def constraints_from_truth(recording, anchor_every: int | None = None, closed_loop: bool = False,
                           laps: bool = False, sigma_m: float = DEFAULT_SIGMA_M) -> tuple[Constraints, np.ndarray | None]:
    """Constraints a recording's truth supports, for evaluation: every
    ``anchor_every``-th footprint as an anchor, the closed loop when the truth says
    the walk is one (``closed_loop=True`` asks for it), the true lap times
    (``laps=True``, from ``truth.lap_times``). Returns ``(constraints, used)`` with
    ``used`` the footprints given away as anchors (None without anchors)."""
    truth = recording.truth
    anchors, used = ((), None)
    if anchor_every:
        anchors, used = anchors_from_footprints(recording, anchor_every, sigma_m)
    closed = bool(closed_loop and truth is not None and truth.closed_loop)
    if closed_loop and not closed:
        raise DataError(f"{recording.name}: its truth does not say the walk is a closed loop")
    lap = None
    if laps:
        lt = getattr(truth, "lap_times", None) if truth is not None else None
        if lt is None or len(lt) < 2:
            raise DataError(f"{recording.name}: its truth has no lap times")
        lap = Laps(tuple(float(v) for v in lt), sigma_m, source=f"{recording.name} true laps")
    return Constraints(anchors=anchors, closed_loop=closed, laps=lap), used
