"""Characterisation of an IMU from static data: what ``footnav characterize`` does.

For each of the six channels (gyro x/y/z in rad/s, accelerometer x/y/z in m/s²)
of one stream of a recording at rest:

* mean and standard deviation, and a histogram;
* Welch PSD with the thesis's settings (500-sample triangular window, 250 overlap,
  1024-point FFT) and with scipy's defaults (:mod:`footnav.eval.psd`), and the
  white-noise density read off the flat part of each;
* overlapping Allan deviation with the fitted angle/velocity random walk N,
  bias instability B and rate random walk K (:mod:`footnav.eval.allan`);
* when a datasheet model is named (:data:`footnav.sensors.SENSOR_MODELS`), the
  measured values next to the datasheet's and their ratio.

:class:`StaticCharacterization` computes; :func:`write_outputs` writes
``summary.json`` and the figures ``psd.png``, ``histograms.png``, ``allan.png``.
Everything is SI inside and in the JSON (``*_si`` keys); a few values are repeated
in datasheet units (°/√h, °/h, µg/√Hz, mg) for reading against a datasheet.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from footnav.base import Algorithm
from footnav.data.model import ImuStream, Recording
from footnav.errors import DataError
from footnav.eval.allan import allan_deviation, fit_noise_terms
from footnav.eval.psd import arw_eq22, noise_density_from_psd, to_deg_per_h_sq_per_hz, welch_psd
from footnav.outputs import atomic_output, atomic_path, check_writable
from footnav.sensors import G0, ImuNoiseModel, sensor_model

CHANNELS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
UNITS = {"gyro": "rad/s", "accel": "m/s^2"}
OUTPUT_FILES = ("summary.json", "psd.png", "histograms.png", "allan.png")

# A unit at rest: the norm of the specific force stays near g, the rate near zero.
MAX_STATIC_ACCEL_NORM_STD = 0.3  # m/s²
MAX_STATIC_GYRO_STD = 0.1  # rad/s
# Datasheet terms compared, per sensor: (measured term, ImuNoiseModel field).
_DATASHEET_FIELDS = {
    "gyro": {"white": "gyro_arw", "bias_instability": "gyro_bias_instability", "rate_random_walk": "gyro_bias_rw"},
    "accel": {"white": "accel_vrw", "bias_instability": "accel_bias_instability", "rate_random_walk": "accel_bias_rw"},
}


def _datasheet_units(sensor: str, term: str, value: float) -> tuple[float, str]:
    """An SI noise term in the unit datasheets quote."""
    if sensor == "gyro":
        if term == "white":
            return math.degrees(value) * 60.0, "deg/sqrt(h)"
        if term == "bias_instability":
            return math.degrees(value) * 3600.0, "deg/h"
        return math.degrees(value) * 3600.0 * 60.0, "deg/h/sqrt(h)"
    if term == "white":
        return value / G0 * 1e6, "ug/sqrt(Hz)"
    if term == "bias_instability":
        return value / G0 * 1e3, "mg"
    return value / G0 * 1e3 * 60.0, "mg/sqrt(h)"


def check_static(stream: ImuStream, where: str) -> None:
    """:class:`DataError` unless the stream looks like a unit at rest."""
    norm = np.linalg.norm(stream.accel, axis=1)
    if np.std(norm) > MAX_STATIC_ACCEL_NORM_STD or np.any(np.std(stream.gyro, axis=0) > MAX_STATIC_GYRO_STD):
        worst = int(np.argmax(np.abs(norm - np.median(norm)) + np.linalg.norm(stream.gyro - np.median(stream.gyro, axis=0), axis=1)))
        raise DataError(
            f"stream {stream.name!r} does not look static (accel-norm std {np.std(norm):.3f} m/s², "
            f"gyro std {np.max(np.std(stream.gyro, axis=0)):.3f} rad/s; limits {MAX_STATIC_ACCEL_NORM_STD}, "
            f"{MAX_STATIC_GYRO_STD}); characterisation needs data of the unit at rest",
            path=where or None, sample=worst)


@dataclass
class StaticCharacterization(Algorithm):
    """Noise characterisation of one IMU stream at rest (see the module docstring).

    Parameters
    ----------
    stream: name of the stream to analyse; None for the primary stream.
    datasheet: a :data:`footnav.sensors.SENSOR_MODELS` name to compare with.
    fit_method: ``"lsq"`` or ``"slope"`` (:func:`footnav.eval.allan.fit_noise_terms`).
    bins: histogram bins per channel.

    Results: ``summary_`` (JSON-ready dict), ``taus_`` (M,), ``adev_`` (M, 6),
    ``psd_`` ``{"thesis": (f, (F, 6)), "default": (f, (F, 6))}``, ``samples_``
    (N, 6) gyro and accel columns, ``terms_`` list of six NoiseTerms.
    """

    stream: str | None = None
    datasheet: str | None = None
    fit_method: str = "lsq"
    bins: int = 100

    def __post_init__(self) -> None:
        if self.datasheet is not None:
            sensor_model(self.datasheet)  # ConfigError naming the known models

    def run(self, recording: Recording) -> "StaticCharacterization":
        where = recording.source.path
        s = recording.primary if self.stream is None else recording.stream(self.stream)
        if s.n_samples < 1000:
            raise DataError(f"stream {s.name!r} has {s.n_samples} samples; characterisation needs at least 1000",
                            path=where or None)
        x = np.column_stack([s.gyro, s.accel])
        bad = ~np.isfinite(x).all(axis=1)
        if bad.any():
            raise DataError(f"stream {s.name!r} has a non-finite value", path=where or None,
                            sample=int(np.flatnonzero(bad)[0]))
        check_static(s, where)
        dt = np.diff(s.t)
        fs = 1.0 / float(np.median(dt))
        irregular = int(np.count_nonzero((dt > 1.5 / fs) | (dt < 0.5 / fs)))
        warnings = []
        if irregular:
            warnings.append(f"{irregular} of {dt.size} sample intervals differ from 1/fs by more than 50 %; "
                            "PSD and Allan deviation assume even sampling")
        constant = [ch for j, ch in enumerate(CHANNELS) if np.ptp(x[:, j]) == 0.0]
        if constant:
            raise DataError(f"stream {s.name!r}: channel(s) {', '.join(constant)} hold one value over the whole "
                            "record (a dead or stuck axis); there is no noise to characterise", path=where or None)
        taus, adev = allan_deviation(x, fs)
        terms = [fit_noise_terms(taus, adev[:, j], n_samples=s.n_samples, fs=fs, method=self.fit_method)
                 for j in range(6)]
        psd = {name: welch_psd(x, fs, name) for name in ("thesis", "default")}
        self.samples_, self.taus_, self.adev_, self.psd_, self.terms_ = x, taus, adev, psd, terms
        self.summary_ = self._summary(recording, s, fs, warnings)
        return self

    def _summary(self, recording: Recording, s: ImuStream, fs: float, warnings: list[str]) -> dict[str, Any]:
        x = self.samples_
        channels: dict[str, Any] = {}
        for j, ch in enumerate(CHANNELS):
            sensor = ch.split("_")[0]
            terms = self.terms_[j]
            entry: dict[str, Any] = {
                "unit_si": UNITS[sensor],
                "mean_si": float(np.mean(x[:, j])),
                "std_si": float(np.std(x[:, j], ddof=1)),
                "allan_si": terms.to_dict(),
                "psd_noise_density_si": {
                    name: float(noise_density_from_psd(f, p[:, j])) for name, (f, p) in self.psd_.items()},
                "datasheet_units": {
                    term: dict(zip(("value", "unit"), _datasheet_units(sensor, term, getattr(terms, term))))
                    for term in ("white", "bias_instability", "rate_random_walk")},
            }
            if sensor == "gyro":
                f, p = self.psd_["thesis"]
                band = (f >= 0.1 * f[-1]) & (f <= 0.4 * f[-1])
                onesided = float(np.median(to_deg_per_h_sq_per_hz(p[band, j])))
                entry["eq22_arw_deg_per_sqrt_h"] = {"one_sided_psd": arw_eq22(onesided),
                                                    "two_sided_psd": arw_eq22(onesided / 2.0)}
            channels[ch] = entry
        out: dict[str, Any] = {
            "source": recording.source.path,
            "stream": s.name,
            "n_samples": s.n_samples,
            "duration_s": s.duration_s,
            "rate_hz": fs,
            "fit_method": self.fit_method,
            "psd_settings": {"thesis": "triangular 500-sample window, 250 overlap, 1024-point FFT",
                             "default": "scipy.signal.welch defaults (Hann 256, overlap 128)"},
            "channels": channels,
            "warnings": warnings,
        }
        if self.datasheet is not None:
            out["datasheet"] = compare_with_datasheet(self.terms_, sensor_model(self.datasheet))
        return out


def compare_with_datasheet(terms, model: ImuNoiseModel) -> dict[str, Any]:
    """Measured N, B, K per axis against a datasheet model: values (SI) and ratios."""
    out: dict[str, Any] = {"model": model.name}
    for k, sensor in enumerate(("gyro", "accel")):
        per = {}
        for term, field in _DATASHEET_FIELDS[sensor].items():
            ref = float(getattr(model, field))
            measured = [float(getattr(terms[3 * k + j], term)) for j in range(3)]
            per[term] = {
                "datasheet_field": field,
                "datasheet_si": ref,
                "measured_si": measured,
                "ratio": [m / ref if ref > 0 else None for m in measured],
            }
        out[sensor] = per
    return out


# ---------------------------------------------------------------------- outputs
def output_paths(outdir: str | Path) -> list[Path]:
    return [Path(outdir) / name for name in OUTPUT_FILES]


def write_outputs(char: StaticCharacterization, outdir: str | Path, force: bool = False) -> list[Path]:
    """Write ``summary.json`` and the three figures into ``outdir`` (atomically;
    existing files only with ``force``). Returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    paths = output_paths(outdir)
    for p in paths:
        check_writable(p, force)
    model = sensor_model(char.datasheet) if char.datasheet else None
    figures = {"psd.png": _plot_psd(plt, char), "histograms.png": _plot_histograms(plt, char),
               "allan.png": _plot_allan(plt, char, model)}
    for name, fig in figures.items():
        with atomic_path(outdir / name, force, suffix=".png") as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        plt.close(fig)
    with atomic_output(outdir / "summary.json", force) as fh:
        json.dump(char.summary_, fh, indent=2)
        fh.write("\n")
    return paths


def _plot_psd(plt, char: StaticCharacterization):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, (sensor, ax) in enumerate(zip(("gyro", "accel"), axes)):
        for name, style in (("thesis", "-"), ("default", ":")):
            f, p = char.psd_[name]
            for j in range(3):
                ax.loglog(f[1:], p[1:, 3 * k + j], style, lw=0.8, color=f"C{j}",
                            label=f"{'xyz'[j]} ({name})")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(f"one-sided PSD [({UNITS[sensor]})²/Hz]")
        ax.set_title(f"{sensor}: Welch PSD, thesis (solid) and scipy defaults (dotted)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def _plot_histograms(plt, char: StaticCharacterization):
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    for j, (ch, ax) in enumerate(zip(CHANNELS, axes.ravel())):
        v = char.samples_[:, j]
        mu, sd = float(np.mean(v)), float(np.std(v, ddof=1))
        ax.hist(v, bins=char.bins, density=True, color="C0", alpha=0.7)
        if sd > 0:
            grid = np.linspace(v.min(), v.max(), 200)
            ax.plot(grid, np.exp(-0.5 * ((grid - mu) / sd) ** 2) / (sd * math.sqrt(2 * math.pi)), "C3", lw=1)
        ax.set_title(f"{ch}: mean {mu:.4g}, σ {sd:.3g} {UNITS[ch.split('_')[0]]}", fontsize=9)
    fig.tight_layout()
    return fig


def _plot_allan(plt, char: StaticCharacterization, model: ImuNoiseModel | None):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    taus = char.taus_
    for k, (sensor, ax) in enumerate(zip(("gyro", "accel"), axes)):
        for j in range(3):
            terms = char.terms_[3 * k + j]
            ax.loglog(taus, char.adev_[:, 3 * k + j], color=f"C{j}", lw=1.2,
                      label=f"{'xyz'[j]}: N={terms.white:.2e}, B={terms.bias_instability:.2e}, "
                            f"K={terms.rate_random_walk:.1e}")
            ax.loglog(taus, terms.model_adev(taus), "--", color=f"C{j}", lw=0.7)
        if model is not None:
            fields = _DATASHEET_FIELDS[sensor]
            n, b, kk = (float(getattr(model, fields[t])) for t in ("white", "bias_instability", "rate_random_walk"))
            ref = np.sqrt(n**2 / taus + (0.6643 * b) ** 2 + kk**2 * taus / 3.0)
            ax.loglog(taus, ref, "k:", lw=1.2, label=f"datasheet {model.name}")
        ax.set_xlabel("τ [s]")
        ax.set_ylabel(f"Allan deviation [{UNITS[sensor]}]")
        ax.set_title(f"{sensor}: overlapping Allan deviation (dashed: fitted model)", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


__all__ = ["CHANNELS", "OUTPUT_FILES", "StaticCharacterization", "check_static", "compare_with_datasheet",
           "output_paths", "write_outputs"]
