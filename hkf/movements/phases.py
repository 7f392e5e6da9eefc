"""Descent, static and ascent phases of a high-flexion trial from its knee flexion (thesis §6.2.1).

:func:`detect_phases` (used by the CLI on lab trials and by the synthetic
movements) returns :class:`Phases`: frame boundaries of the quiet, descent,
static (plateau of knee flexion) and ascent phases. Angles in rad, rates Hz.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Phases:
    """Phases of a high-flexion trial as frame indices (thesis §6.2.1).

    Frames ``[0, descent_start)`` are "before", ``[descent_start, static_start)``
    "descent", ``[static_start, ascent_start)`` "static", ``[ascent_start,
    ascent_end)`` "ascent", ``[ascent_end, n_frames)`` "after".
    """

    descent_start: int
    static_start: int
    ascent_start: int
    ascent_end: int
    n_frames: int

    NAMES = ("before", "descent", "static", "ascent", "after")

    def __post_init__(self):
        edges = self._edges()
        if any(b < a for a, b in zip(edges, edges[1:])):
            raise ValueError(f"phase boundaries out of order: {edges}")

    def _edges(self) -> tuple:
        return (0, self.descent_start, self.static_start, self.ascent_start, self.ascent_end, self.n_frames)

    def _index(self, name: str) -> int:
        if name not in self.NAMES:
            raise ValueError(f"unknown phase {name!r}; valid: {', '.join(self.NAMES)}")
        return self.NAMES.index(name)

    @property
    def labels(self) -> np.ndarray:
        """(N,) phase name of every frame."""
        return np.array(self.NAMES)[np.searchsorted(self._edges()[1:5], np.arange(self.n_frames), side="right")]

    def slice(self, name: str) -> slice:
        """Frames of one phase as a slice."""
        i, edges = self._index(name), self._edges()
        return slice(edges[i], edges[i + 1])

    def mask(self, name: str) -> np.ndarray:
        """(N,) bool: frames of one phase."""
        out = np.zeros(self.n_frames, bool)
        out[self.slice(name)] = True
        return out


def detect_phases(knee_flexion_rad, rate_hz: float, *, moving_deg_s: float = 10.0, rest_deg_s: float = 2.0,
                  plateau_deg: float = 5.0, min_static_s: float = 0.25) -> Phases:
    """Descent, static and ascent from the knee flexion angle and its rate.

    1. Static core: the contiguous frames around the maximal flexion that are
       within ``plateau_deg`` of it and slower than ``moving_deg_s``.
    2. The descent ends (static starts) at the first core frame whose
       flexion rate is at most ``rest_deg_s``; it starts after the last frame
       before it whose rate is at most ``rest_deg_s`` (so it is the continuous
       flexion that ends in the plateau). The ascent mirrors this with the
       extension rate.

    Parameters
    ----------
    knee_flexion_rad : (N,) knee flexion (rad), filtered (the rate is its
        central difference).
    rate_hz : sampling rate, Hz.
    moving_deg_s, rest_deg_s, plateau_deg : thresholds in °/s and ° (defaults
        suit 6 Hz-filtered lab data and synthetic trials). A boundary lands
        where the rate crosses ``rest_deg_s``: for a minimum-jerk 2 s movement
        of 60-150° that is within 0.1 s of its true start or end.
    min_static_s : shortest static phase accepted, s; a shorter "plateau"
        (e.g. the swing-phase peak of walking) is no static phase.

    Raises
    ------
    ValueError
        No static plateau (still moving at maximal flexion, or held less than ``min_static_s``).
    """
    theta = np.degrees(np.asarray(knee_flexion_rad, float))
    if theta.ndim != 1 or len(theta) < 3 or not np.all(np.isfinite(theta)):
        raise ValueError("knee_flexion_rad must be a finite (N,) array with N >= 3")
    if not 0 < rest_deg_s < moving_deg_s:
        raise ValueError(f"need 0 < rest_deg_s < moving_deg_s, got {rest_deg_s}, {moving_deg_s}")
    rate = np.gradient(theta) * rate_hz
    peak = int(np.argmax(theta))
    core = (theta >= theta[peak] - plateau_deg) & (np.abs(rate) < moving_deg_s)
    if not core[peak]:
        raise ValueError(f"no static plateau: the knee still moves at {rate[peak]:.1f}°/s at maximal flexion")
    lo, hi = peak, peak
    while lo > 0 and core[lo - 1]:
        lo -= 1
    while hi < len(theta) - 1 and core[hi + 1]:
        hi += 1
    static_start = lo
    while static_start < peak and rate[static_start] > rest_deg_s:
        static_start += 1
    static_last = hi
    while static_last > peak and rate[static_last] < -rest_deg_s:
        static_last -= 1
    descent_start = static_start
    while descent_start > 0 and rate[descent_start - 1] > rest_deg_s:
        descent_start -= 1
    ascent_end = static_last + 1
    while ascent_end < len(theta) and rate[ascent_end] < -rest_deg_s:
        ascent_end += 1
    held = (static_last + 1 - static_start) / rate_hz
    if held < min_static_s:
        raise ValueError(f"no static plateau: the maximal flexion ({theta[peak]:.0f}°) is held {held:.2f} s, "
                         f"less than {min_static_s:g} s")
    if descent_start == static_start:
        log.warning("detect_phases: no descent before the plateau (trial starts in it)")
    return Phases(descent_start, static_start, static_last + 1, ascent_end, len(theta))
