"""Signal processing of sampled data: zero-lag Butterworth low-pass and gap filling (docs/contract.md §5).

:func:`butterworth` and :func:`effective_cutoff` work on any array sampled at
``rate_hz`` Hz (markers, force plates, EMG envelopes); :func:`fill_gaps` and
:func:`fill_and_filter` on marker trials (:class:`hkf.io.MarkerData`, m).
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, filtfilt

from hkf.frames import MarkerError, frame_runs
from hkf.io import MarkerData

log = logging.getLogger(__name__)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) pairs, stop exclusive, of the True runs of a 1-D mask."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def butterworth(data: np.ndarray, rate_hz: float, cutoff: float = 6.0, order: int = 2, axis: int = 0) -> np.ndarray:
    """Zero-lag low-pass: Butterworth (``scipy.signal.butter``) run forward and backward (``filtfilt``).

    The two passes square the magnitude response and cancel the phase: gain 1
    at DC, exactly 0.5 (-6 dB) at ``cutoff``, zero phase lag at every
    frequency. The -3 dB point of the combined filter is lower than ``cutoff``
    (:func:`effective_cutoff`: 4.87 Hz for 6 Hz at 60 Hz sampling, 4.83 Hz at 100 Hz).

    Parameters
    ----------
    data : array_like
        Samples, finite (fill gaps first), along ``axis``.
    rate_hz : float
        Sampling rate in Hz.
    cutoff : float
        Design cutoff of each pass in Hz (default 6 Hz).
    order : int
        Order of each pass (default 2).
    axis : int
        Time axis.
    """
    arr = np.asarray(data, dtype=float)
    if not 0 < cutoff < rate_hz / 2:
        raise ValueError(f"cutoff {cutoff} Hz must lie between 0 and the Nyquist frequency {rate_hz / 2} Hz")
    if not np.isfinite(arr).all():
        raise ValueError("butterworth: data contain NaN or inf; fill gaps first (fill_gaps)")
    b, a = butter(order, cutoff, fs=rate_hz)
    if arr.shape[axis] <= 3 * max(len(a), len(b)):
        raise ValueError(f"butterworth: {arr.shape[axis]} samples are too few for filtfilt")
    return filtfilt(b, a, arr, axis=axis)


def effective_cutoff(cutoff: float, rate_hz: float, order: int = 2) -> float:
    """-3 dB frequency (Hz) of :func:`butterworth` (two passes of a digital Butterworth).

    The bilinear design has |H|² = 1 / (1 + (tan(πf/fs) / tan(πfc/fs))^(2n)); the
    two passes give |H|², which is 1/√2 where tan(πf/fs) = tan(πfc/fs)·(√2 - 1)^(1/2n).
    """
    return rate_hz / np.pi * np.arctan(np.tan(np.pi * cutoff / rate_hz) * (np.sqrt(2.0) - 1.0) ** (1.0 / (2 * order)))


def fill_gaps(markers: MarkerData, labels=None, max_gap: int = 10) -> MarkerData:
    """Fill short runs of missing samples by a cubic spline through each marker's valid samples.

    A frame is missing for a marker when any of its coordinates is NaN. Runs of
    at most ``max_gap`` frames between valid samples are filled; a longer run,
    a run touching the first or last frame, or a marker never seen, raises
    :class:`MarkerError` listing every such marker with its frames and times,
    and nothing is filled.

    Parameters
    ----------
    markers : MarkerData
        Trial to fill.
    labels : iterable of str, optional
        Markers to check and fill (default all); they must all be present.
    max_gap : int
        Longest run (frames) that is interpolated (default 10: 0.17 s at 60 Hz).

    Returns
    -------
    MarkerData
        A copy, filled.
    """
    labels = markers.labels if labels is None else tuple(labels)
    absent = [lab for lab in labels if lab not in markers.labels]
    if absent:
        raise MarkerError(f"{markers.source}: markers {absent} are not in the file (all frames)")
    data, t, n = markers.data.copy(), markers.time_s, len(markers.time_s)
    problems, filled = [], 0
    for label in labels:
        j = markers.labels.index(label)
        missing = np.isnan(data[:, j]).any(axis=1)
        if not missing.any():
            continue
        bad = []
        for a, b in true_runs(missing):
            if b - a == n:
                bad.append("missing in every frame")
            elif a == 0 or b == n or b - a > max_gap:
                why = "at the start" if a == 0 else "at the end" if b == n else f"longer than max_gap={max_gap}"
                bad.append(f"frames {frame_runs(np.arange(a, b), t)}: {b - a} frames {why}")
        if bad:
            problems.append(f"{label}: " + "; ".join(bad))
            continue
        valid = ~missing
        data[missing, j] = CubicSpline(np.flatnonzero(valid), data[valid, j], axis=0)(np.flatnonzero(missing))
        filled += int(missing.sum())
    if problems:
        raise MarkerError(
            f"{markers.source}: gaps that cannot be filled (nothing was interpolated):\n  " + "\n  ".join(problems)
        )
    if filled:
        log.info("%s: filled %d missing marker samples (gaps <= %d frames)", markers.source, filled, max_gap)
    return markers.replace_data(data)


def fill_and_filter(trial: MarkerData, labels, cutoff: float | None, max_gap: int) -> MarkerData:
    """Gap-fill the given markers and low-pass them (cutoff None: no filter)."""
    sub = fill_gaps(trial, labels, max_gap)
    idx = [sub.labels.index(lab) for lab in labels]
    data = sub.data.copy()
    if cutoff is not None:
        data[:, idx] = butterworth(data[:, idx], trial.rate_hz, cutoff)
    return sub.replace_data(data)
