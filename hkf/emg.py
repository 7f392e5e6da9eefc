"""EMG: raw channels to %MVC linear envelopes, waveform metrics and model comparison.

Thesis §4.2.3–4.2.4 (processing and surface vs fine-wire metrics), §5.2.7 and
§6.2.1 (model muscle force vs EMG), Appendix B (MVC procedures), D
(electrode sites), E (deep-muscle waveforms).

Pipeline, one plain function per step:

1. :func:`read_emg` -- channels from C3D analogs or a CSV table (``hkf.io``).
2. :func:`remove_delay` -- fixed telemetry delay (14 ms in §4.2.3).
3. :func:`linear_envelope` -- offset removal, full-wave rectification and a
   2 Hz low-pass Butterworth, single pass as in §4.2.4.
4. :func:`mvc_amplitudes` / :func:`normalise_to_mvc` -- %MVC from isometric
   MVC trials processed identically (Appendix B).
5. :func:`time_normalise` -- 0–100 % of a phase or movement.
6. :func:`rmsd`, :func:`quadratic_r2`, :func:`compare_sites` -- chapter 4 metrics,
   averaged over participants (Table 4-2).
7. :func:`muscle_percent_max`, :func:`compare_model_to_emg`,
   :func:`plot_model_vs_emg` -- model element forces as mean % of maximal force
   per muscle against %MVC (§5.2.7, §6.2.1, Appendices G–H).

:func:`process_emg` runs steps 2–4. Times in s, rates in Hz; envelopes keep
the channel's unit (V, mV, ...), normalised values are percentages.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from scipy.signal import butter, lfilter, lfilter_zi

from hkf.errors import HkfError
from hkf.io import LabFileError, TimeSeries, read_c3d, read_csv
from hkf.kinematics.signal import butterworth

__all__ = [
    "THESIS_DELAY_S",
    "ENVELOPE_CUTOFF_HZ",
    "EMG_MUSCLES",
    "EmgError",
    "read_emg",
    "select_channels",
    "remove_delay",
    "linear_envelope",
    "mvc_amplitudes",
    "normalise_to_mvc",
    "process_emg",
    "time_normalise",
    "rmsd",
    "quadratic_r2",
    "SiteComparison",
    "compare_sites",
    "muscle_percent_max",
    "ModelEmgComparison",
    "compare_model_to_emg",
    "plot_model_vs_emg",
]

log = logging.getLogger(__name__)

#: Fixed telemetric EMG delay of the thesis' wireless system (Cometa Wave Plus, §4.2.3), s.
THESIS_DELAY_S = 0.014
#: Low-pass cutoff of the linear envelope (§4.2.4), Hz.
ENVELOPE_CUTOFF_HZ = 2.0

#: EMG abbreviations of §5.2.7 and chapter 4 -> muscle names of the model.
#: (Appendix H writes GD for gluteus medius and GM/GL for the gastrocnemii; the
#: §5.2.7 names are used here, GM being gluteus medius.)
EMG_MUSCLES = {
    "SM": "Semimembranosus",
    "ST": "Semitendinosus",
    "BF": "Biceps Femoris",
    "VM": "Vastus Medialis",
    "VL": "Vastus Lateralis",
    "VI": "Vastus Intermedius",
    "RF": "Rectus Femoris",
    "MG": "Gastrocnemius Medialis",
    "LG": "Gastrocnemius Lateralis",
    "TL": "Tensor Fasciae Latae",
    "TA": "Tibialis Anterior",
    "PL": "Peroneus Longus",
    "SL": "Soleus",
    "AM": "Adductor Magnus",
    "GX": "Gluteus Maximus",
    "GM": "Gluteus Medius",
    "SA": "Sartorius",
}


class EmgError(HkfError):
    """EMG input is missing or inconsistent (channels, MVC trials, units, phases)."""


# ------------------------------------------------------------------ channels


def select_channels(series: TimeSeries, channels: Mapping[str, str] | Sequence[str]) -> TimeSeries:
    """The named channels of a table, renamed where ``channels`` maps file label -> muscle.

    Raises
    ------
    EmgError
        A channel that is not in the table (the message lists those present).
    """
    mapping = dict(channels) if isinstance(channels, Mapping) else {c: c for c in channels}
    missing = [c for c in mapping if c not in series.labels]
    if missing:
        raise EmgError(f"{series.source or 'EMG'}: no channels {missing}; channels present: {list(series.labels)}")
    idx = [series.labels.index(c) for c in mapping]
    return TimeSeries(
        series.time_s, tuple(mapping.values()), series.data[:, idx], series.rate_hz,
        tuple(series.units[i] for i in idx), source=series.source,
    )


def read_emg(
    path: str | Path,
    channels: Mapping[str, str] | Sequence[str] | None = None,
    *,
    rate_hz: float | None = None,
    units: str | dict | None = None,
) -> TimeSeries:
    """EMG channels from a C3D file's analogs or a CSV table.

    Parameters
    ----------
    path : path-like
        ``.c3d`` (ezc3d through :func:`hkf.io.read_c3d`; analog values as
        scaled in the file) or a CSV table with a ``time`` column
        (:func:`hkf.io.read_csv`).
    channels : mapping or sequence, optional
        Channels to keep: labels, or file label -> muscle name; default all.
    rate_hz : float, optional
        Expected sampling rate; an error if the file's rate differs by more than 0.1 %.
    units : str or dict, optional
        CSV column units, where the header does not carry them (``"V"``, ``"mV"``).

    Raises
    ------
    LabFileError
        A rate that disagrees with ``rate_hz``, or non-uniform sampling (CSV).
    EmgError
        A requested channel that is not in the file.
    """
    path = Path(path)
    if path.suffix.lower() == ".c3d":
        # the vertical axis only rotates markers and platforms, not analog channels
        series = read_c3d(path, up_axis="y").analogs
    else:
        series = read_csv(path, units)
        step = np.diff(series.time_s)
        if step.size and np.ptp(step) > 0.01 * np.mean(step):
            raise LabFileError(
                f"{path}: time column is not uniformly sampled (steps {step.min():.6g}–{step.max():.6g} s)"
            )
    if rate_hz is not None and abs(series.rate_hz - rate_hz) > 1e-3 * rate_hz:
        raise LabFileError(f"{path}: rate_hz={rate_hz} Hz was stated but the file is sampled at {series.rate_hz:.6g} Hz")
    return series if channels is None else select_channels(series, channels)


def remove_delay(series: TimeSeries, delay_s: float) -> TimeSeries:
    """Shift EMG sample times back by a fixed transmission delay (s).

    A sample stamped t was produced at t − delay (§4.2.3: 14 ms,
    :data:`THESIS_DELAY_S`); the samples are kept and only the time base moves,
    so no interpolation error is added.
    """
    if not (np.isfinite(delay_s) and delay_s >= 0):
        raise EmgError(f"delay_s must be ≥ 0 s, got {delay_s}")
    return TimeSeries(series.time_s - delay_s, series.labels, series.data, series.rate_hz, series.units,
                      source=series.source)


def linear_envelope(
    data,
    rate_hz: float,
    *,
    cutoff_hz: float = ENVELOPE_CUTOFF_HZ,
    order: int = 2,
    zero_phase: bool = False,
    axis: int = 0,
) -> np.ndarray:
    """Linear envelope: remove the offset, full-wave rectify, low-pass (§4.2.4).

    The thesis used a 2 Hz single-pass Butterworth (order not stated; 2 here).
    A single pass lags: for order 2 the delay at low frequency is
    √2 / (2π·cutoff) ≈ 0.11 s at 2 Hz. ``zero_phase=True`` runs the filter
    forward and backward instead (:func:`hkf.kinematics.signal.butterworth`). The
    single pass starts in steady state at the mean rectified value of the first
    1 / cutoff seconds, so the envelope has no start-up transient from zero.

    Parameters
    ----------
    data : array_like
        Raw EMG samples along ``axis`` (any unit; the envelope keeps it).
    rate_hz : float
        Sampling rate, Hz.
    """
    x = np.asarray(data, float)
    if not np.isfinite(x).all():
        raise EmgError("EMG samples contain NaN or inf")
    if not 0 < cutoff_hz < rate_hz / 2:
        raise EmgError(f"cutoff {cutoff_hz} Hz must lie between 0 and the Nyquist frequency {rate_hz / 2} Hz")
    rectified = np.abs(x - x.mean(axis=axis, keepdims=True))
    if zero_phase:
        return butterworth(rectified, rate_hz, cutoff_hz, order, axis)
    b, a = butter(order, cutoff_hz, fs=rate_hz)
    moved = np.moveaxis(rectified, axis, 0)
    start = moved[: max(1, int(round(rate_hz / cutoff_hz)))].mean(axis=0)
    zi = lfilter_zi(b, a).reshape((-1,) + (1,) * (moved.ndim - 1)) * start
    out, _ = lfilter(b, a, moved, axis=0, zi=zi)
    return np.moveaxis(out, 0, axis)


def _envelopes(series: TimeSeries, **options) -> np.ndarray:
    return linear_envelope(series.data, series.rate_hz, **options)


def mvc_amplitudes(
    trials: Mapping[str, TimeSeries],
    muscles: Sequence[str],
    *,
    assignment: Mapping[str, Sequence[str]] | None = None,
    **envelope_options,
) -> dict[str, float]:
    """MVC reference of each muscle: the peak linear envelope over its MVC trials (Appendix B).

    Each trial is processed with the same envelope as the task trials
    (:func:`linear_envelope`, ``envelope_options``) and the muscle's reference
    is the largest envelope value over the trials that hold its channel (the
    thesis recorded two 6 s MVCs per muscle group, §4.2.2).

    Parameters
    ----------
    trials : mapping
        Trial name -> channels (labels are muscle names, as in the task trials).
    muscles : sequence of str
        Muscles that need a reference.
    assignment : mapping, optional
        Muscle -> names of the trials to use for it (e.g. the vastii from the
        leg-extension MVCs only); default every trial holding the channel.

    Raises
    ------
    EmgError
        A muscle without an MVC trial, an assignment naming an unknown trial,
        channels of one muscle in different units, or a zero reference.
    """
    peaks: dict[str, list[tuple[float, str, str]]] = {}  # muscle -> (peak, unit, trial)
    for name, trial in trials.items():
        env = _envelopes(trial, **envelope_options)
        for j, label in enumerate(trial.labels):
            peaks.setdefault(label, []).append((float(env[:, j].max()), trial.units[j], name))
    out = {}
    for muscle in muscles:
        allowed = None if assignment is None or muscle not in assignment else set(assignment[muscle])
        if allowed is not None and not allowed <= set(trials):
            raise EmgError(f"MVC assignment of {muscle!r} names unknown trials {sorted(allowed - set(trials))}")
        found = [p for p in peaks.get(muscle, []) if allowed is None or p[2] in allowed]
        if not found:
            where = f"trials {sorted(allowed)}" if allowed is not None else f"the MVC trials {sorted(trials)}"
            raise EmgError(f"no MVC trial for muscle {muscle!r}: it is not a channel of {where}")
        units = {u for _, u, _ in found}
        if len(units) > 1:
            raise EmgError(f"MVC channels of {muscle!r} are in different units {sorted(units)}")
        value, _, trial = max(found)
        if not value > 0:
            raise EmgError(f"MVC reference of {muscle!r} is {value} (flat channel in trial {trial!r})")
        out[muscle] = value
    return out


def normalise_to_mvc(envelope: TimeSeries, mvc: Mapping[str, float]) -> TimeSeries:
    """Envelopes as % of each muscle's MVC reference (units "%MVC")."""
    missing = [m for m in envelope.labels if m not in mvc]
    if missing:
        raise EmgError(f"no MVC reference for {missing}; references exist for {sorted(mvc)}")
    scale = np.array([100.0 / mvc[m] for m in envelope.labels])
    return TimeSeries(envelope.time_s, envelope.labels, envelope.data * scale, envelope.rate_hz,
                      ("%MVC",) * len(envelope.labels), source=envelope.source)


def process_emg(
    series: TimeSeries,
    mvc_trials: Mapping[str, TimeSeries],
    *,
    delay_s: float,
    assignment: Mapping[str, Sequence[str]] | None = None,
    **envelope_options,
) -> TimeSeries:
    """Delay removal, linear envelope and %MVC of a task trial, with MVCs processed identically.

    Parameters
    ----------
    series : TimeSeries
        Raw task EMG, labels = muscle names (see :func:`select_channels`).
    mvc_trials : mapping
        MVC trials (name -> raw channels), see :func:`mvc_amplitudes`.
    delay_s : float
        Fixed telemetry delay, s (:data:`THESIS_DELAY_S` for the thesis hardware; 0 for none).
    """
    mvc = mvc_amplitudes(mvc_trials, series.labels, assignment=assignment, **envelope_options)
    for muscle in series.labels:
        j = series.labels.index(muscle)
        mvc_units = {t.units[t.labels.index(muscle)] for t in mvc_trials.values() if muscle in t.labels}
        if mvc_units != {series.units[j]}:
            raise EmgError(f"{muscle!r}: task channel in {series.units[j]!r}, MVC trials in {sorted(mvc_units)}")
    shifted = remove_delay(series, delay_s)
    env = TimeSeries(shifted.time_s, shifted.labels, _envelopes(shifted, **envelope_options), shifted.rate_hz,
                     shifted.units, source=shifted.source)
    return normalise_to_mvc(env, mvc)


# --------------------------------------------------------- time and metrics


def time_normalise(time_s, data, start_s: float, end_s: float, n_points: int = 101) -> tuple[np.ndarray, np.ndarray]:
    """Resample a phase [start_s, end_s] onto 0–100 % by linear interpolation.

    Parameters
    ----------
    time_s : array_like, shape (F,)
        Increasing sample times, s.
    data : array_like, shape (F,) or (F, C)
    start_s, end_s : float
        Phase bounds, s, inside the samples (e.g. GRF > 10 N to the knee-flexion
        plateau for a descent, heel strike to toe off for walking, §4.2.4).
    n_points : int
        Points from 0 to 100 % (101: every 1 %).

    Returns
    -------
    percent : ndarray, shape (n_points,)
    values : ndarray, shape (n_points,) or (n_points, C)
    """
    t = np.asarray(time_s, float)
    y = np.asarray(data, float)
    if y.shape[0] != len(t):
        raise EmgError(f"data have {y.shape[0]} samples, time_s {len(t)}")
    if not (t[0] <= start_s < end_s <= t[-1]):
        raise EmgError(
            f"phase {start_s:.4g}–{end_s:.4g} s is not an interval inside the samples {t[0]:.4g}–{t[-1]:.4g} s"
        )
    percent = np.linspace(0.0, 100.0, n_points)
    tq = start_s + percent / 100.0 * (end_s - start_s)
    flat = y.reshape(len(t), -1)
    values = np.column_stack([np.interp(tq, t, flat[:, j]) for j in range(flat.shape[1])])
    return percent, values.reshape((n_points,) + y.shape[1:])


def rmsd(a, b) -> float:
    """Root-mean-square difference of two time-normalised waveforms (same unit, e.g. %MVC)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise EmgError(f"waveforms differ in shape: {a.shape} vs {b.shape}")
    return float(np.sqrt(np.mean((a - b) ** 2)))


def quadratic_r2(predictor, response) -> float:
    """R² of the least-squares quadratic y ≈ c0 + c1·x + c2·x² (§4.2.4, McGill et al. 1996).

    ``predictor`` x is the proxy signal (surface EMG), ``response`` y the one it
    should represent (fine-wire EMG); R² = 1 − SS_res / SS_tot, NaN when y is
    constant.
    """
    x, y = np.asarray(predictor, float).ravel(), np.asarray(response, float).ravel()
    if x.shape != y.shape or len(x) < 4:
        raise EmgError(f"need two waveforms of equal length ≥ 4, got {x.shape} and {y.shape}")
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    if ss_tot == 0:
        return float("nan")
    residual = y - np.polyval(np.polyfit(x, y, 2), x)
    return 1.0 - float(np.sum(residual**2)) / ss_tot


@dataclass(frozen=True)
class SiteComparison:
    """Proxy-vs-reference waveform agreement per participant and across participants (Table 4-2).

    Attributes
    ----------
    participants : tuple of str
    rmsd : ndarray, shape (P,)
        Per participant, unit of the waveforms (%MVC).
    r2 : ndarray, shape (P,)
        Quadratic-fit R² per participant.
    rmsd_mean, rmsd_sd, r2_mean, r2_sd : float
        Across participants; SD with ddof = 1 (NaN for one participant).
    """

    participants: tuple
    rmsd: np.ndarray
    r2: np.ndarray
    rmsd_mean: float
    rmsd_sd: float
    r2_mean: float
    r2_sd: float

    def meets(self, max_rmsd: float = 10.0, min_r2: float = 0.85) -> tuple[bool, bool]:
        """Whether the means satisfy the chapter 4 criteria (< 10 %MVC RMSD, > 0.85 R²)."""
        return self.rmsd_mean < max_rmsd, self.r2_mean > min_r2


def compare_sites(reference: Mapping[str, np.ndarray], proxy: Mapping[str, np.ndarray]) -> SiteComparison:
    """RMSD and quadratic R² between two sites, averaged over participants (§4.2.4).

    Within each participant the time-normalised repetitions of each site are
    averaged, then RMSD and the R² of a quadratic fit of the reference on the
    proxy are computed; the results are averaged across participants.

    Parameters
    ----------
    reference, proxy : mapping
        Participant -> (repetitions, n_points) or (n_points,) waveforms
        (e.g. fine-wire and surface %MVC); the same participants in both.
    """
    if set(reference) != set(proxy) or not reference:
        raise EmgError(f"participants differ: reference {sorted(reference)}, proxy {sorted(proxy)}")
    names = tuple(reference)
    d, r2 = [], []
    for p in names:
        ref = np.atleast_2d(np.asarray(reference[p], float)).mean(axis=0)
        prx = np.atleast_2d(np.asarray(proxy[p], float)).mean(axis=0)
        d.append(rmsd(prx, ref))
        r2.append(quadratic_r2(prx, ref))
    d, r2 = np.array(d), np.array(r2)
    sd = (lambda v: float(np.std(v, ddof=1)) if len(v) > 1 else float("nan"))
    return SiteComparison(names, d, r2, float(d.mean()), sd(d), float(np.mean(r2)), sd(r2))


# ------------------------------------------------------------ model vs EMG


def muscle_percent_max(forces_n, max_force_n, muscle_index, muscle_names: Sequence[str]) -> dict[str, np.ndarray]:
    """Per muscle, the mean over its elements of force as % of maximal force (% Max, §6.2.1).

    Parameters
    ----------
    forces_n : array_like, shape (F, n)
        Element forces from the static optimisation, N.
    max_force_n : array_like, shape (n,)
        Maximal element forces σ·PCSA, N (``MuscleGeometry.max_force_n``).
    muscle_index : array_like of int, shape (n,)
        Element -> muscle (``MuscleGeometry.muscle_index``).
    muscle_names : sequence of str
        Muscle names indexed by ``muscle_index``.

    Returns
    -------
    dict
        Muscle name -> (F,) % Max; every element of every partition counts once.
    """
    f = np.atleast_2d(np.asarray(forces_n, float))
    ub = np.asarray(max_force_n, float)
    idx = np.asarray(muscle_index, int)
    if f.shape[1] != len(ub) or idx.shape != ub.shape:
        raise EmgError(f"forces {f.shape}, max_force_n {ub.shape} and muscle_index {idx.shape} disagree")
    if np.any(ub <= 0):
        raise EmgError("max_force_n must be > 0 for every element")
    percent = 100.0 * f / ub
    return {name: percent[:, idx == k].mean(axis=1) for k, name in enumerate(muscle_names) if np.any(idx == k)}


@dataclass(frozen=True)
class ModelEmgComparison:
    """Time-normalised %MVC and model % Max per muscle (Figure 6.8, Appendices G–H).

    Attributes
    ----------
    percent : ndarray, shape (n,)
        0–100 % of the phase.
    emg : dict of str to ndarray (n,)
        EMG abbreviation -> %MVC.
    model : dict of str to dict of str to ndarray (n,)
        Condition (e.g. "with contact", "without contact") -> abbreviation -> % Max.
    muscles : dict of str to str
        Abbreviation -> model muscle name.
    rmsd : dict of str to dict of str to float
        Condition -> abbreviation -> RMSD between % Max and %MVC.
    """

    percent: np.ndarray
    emg: dict
    model: dict
    muscles: dict
    rmsd: dict


def compare_model_to_emg(
    emg_percent_mvc: TimeSeries,
    model_time_s,
    model_percent_max: Mapping[str, Mapping[str, np.ndarray]],
    phase_s: tuple[float, float],
    *,
    muscles: Mapping[str, str] | None = None,
    n_points: int = 101,
) -> ModelEmgComparison:
    """Model muscle force (% Max) against EMG (%MVC) over one phase (§5.2.7, §6.2.1).

    Parameters
    ----------
    emg_percent_mvc : TimeSeries
        %MVC envelopes (:func:`process_emg`), labels are EMG abbreviations.
    model_time_s : array_like, shape (F,)
        Times of the model frames, s (same clock as the EMG after delay removal).
    model_percent_max : mapping
        Condition -> model muscle name -> (F,) % Max (:func:`muscle_percent_max`).
    phase_s : (start, end)
        Phase to compare, s.
    muscles : mapping, optional
        EMG abbreviation -> model muscle name; default :data:`EMG_MUSCLES`.

    Raises
    ------
    EmgError
        An EMG channel with no model muscle, or a muscle missing from a condition.
    """
    names = dict(EMG_MUSCLES if muscles is None else muscles)
    unknown = [c for c in emg_percent_mvc.labels if c not in names]
    if unknown:
        raise EmgError(f"EMG channels {unknown} name no model muscle; pass muscles= (abbreviation -> model name)")
    percent, emg = time_normalise(emg_percent_mvc.time_s, emg_percent_mvc.data, *phase_s, n_points)
    emg_curves = {c: emg[:, j] for j, c in enumerate(emg_percent_mvc.labels)}
    model, diff = {}, {}
    for condition, curves in model_percent_max.items():
        missing = [names[c] for c in emg_curves if names[c] not in curves]
        if missing:
            raise EmgError(f"model condition {condition!r} has no force for {missing}")
        model[condition] = {
            c: time_normalise(model_time_s, curves[names[c]], *phase_s, n_points)[1] for c in emg_curves
        }
        diff[condition] = {c: rmsd(model[condition][c], emg_curves[c]) for c in emg_curves}
    return ModelEmgComparison(percent, emg_curves, model, {c: names[c] for c in emg_curves}, diff)


def plot_model_vs_emg(comparison: ModelEmgComparison, path: str | Path | None = None, *, title: str = "") -> Figure:
    """One panel per muscle: %MVC (blue) and model % Max per condition (orange, then black, ...).

    Colours follow Appendices G–H. Uses :class:`matplotlib.figure.Figure`
    directly, so no pyplot backend is needed; writes ``path`` when given.
    """
    labels = list(comparison.emg)
    cols = min(4, len(labels))
    rows = -(-len(labels) // cols)
    fig = Figure(figsize=(3.2 * cols, 2.4 * rows), layout="constrained")
    colours = ["tab:orange", "black", "tab:green", "tab:red"]
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
    for ax, label in zip(axes.flat, labels):
        ax.plot(comparison.percent, comparison.emg[label], color="tab:blue", label="EMG (%MVC)")
        for k, (condition, curves) in enumerate(comparison.model.items()):
            ax.plot(comparison.percent, curves[label], color=colours[k % len(colours)],
                    label=f"model {condition} (% Max)")
        ax.set_title(f"{label} ({comparison.muscles[label]})", fontsize=9)
        ax.set_ylim(bottom=0)
    for ax in axes.flat[len(labels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("% of phase")
    for ax in axes[:, 0]:
        ax.set_ylabel("%")
    axes.flat[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig
