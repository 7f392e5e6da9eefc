"""A motion of the model: what every step after kinematics takes (Pinocchio's *data* side, per frame).

:class:`Motion` holds F frames of configurations and their rates in the layout
of :mod:`hkf.coordinates`, with their times and where they came from. Measured
kinematics (:class:`hkf.kinematics.ModelKinematics`) and synthetic movements
(:class:`hkf.movements.SyntheticMovement`) are motions;
:func:`hkf.study.analyse_trial` takes one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coordinates import NQ, NV

__all__ = ["Motion"]


@dataclass(frozen=True)
class Motion:
    """F frames of the model's motion (SI).

    Attributes
    ----------
    time_s : (F,) sample times, s.
    rate_hz : sampling rate, Hz.
    q : (F, 20) configurations (pelvis free-flyer position m, quaternion x y z w,
        then :data:`hkf.coordinates.COORDINATES` in rad or m).
    v, a : (F, 19) tangent-space velocities and accelerations (free-flyer twist
        in the pelvis frame, then coordinate rates).
    source : where the motion came from (marker file, "synthetic FS", ...).
    """

    time_s: np.ndarray
    rate_hz: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    source: str

    def __post_init__(self):
        n = len(self.time_s)
        for name, array, width in (("q", self.q, NQ), ("v", self.v, NV), ("a", self.a, NV)):
            if np.shape(array) != (n, width):
                raise ValueError(f"{self.source or 'motion'}: {name} has shape {np.shape(array)}, expected ({n}, {width})")
        if not self.rate_hz > 0:
            raise ValueError(f"{self.source or 'motion'}: rate_hz must be > 0, got {self.rate_hz}")

    @property
    def n_frames(self) -> int:
        return len(self.time_s)
