"""Segment frames of thesis Appendix F (origins of docs/contract.md §1) and Z-X-Y Cardan angles.

Plain functions over arrays of frames: each takes landmark trajectories
(F, 3) in the lab (m) and returns a :class:`Pose` (F rotations, F origins).
Used by :mod:`hkf.kinematics` on measured markers and by
:mod:`hkf.urdf_gen` on the source model's landmarks, so both build the same
frames. No dependency on the rest of hkf but :mod:`hkf.errors`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hkf.errors import HkfError

__all__ = ["MarkerError", "frame_runs", "Pose", "pelvis_frame", "femur_frame", "tibia_frame", "foot_frame", "cardan_zxy"]


class MarkerError(HkfError):
    """Missing markers, unfillable gaps, implausible lengths or deformed clusters.

    The message names the markers, the frames and the file.
    """


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-9):
        frames = np.flatnonzero(np.ravel(n) < 1e-9)
        raise MarkerError(f"{what}: zero-length axis at frames {frame_runs(frames)}")
    return v / n


def frame_runs(frames: np.ndarray, time: np.ndarray | None = None) -> str:
    """Frame indices (0-based) as 'a–b, c' with times when given."""
    frames = np.asarray(frames, dtype=int)
    if frames.size == 0:
        return "none"
    breaks = np.flatnonzero(np.diff(frames) > 1)
    starts, stops = np.r_[frames[0], frames[breaks + 1]], np.r_[frames[breaks], frames[-1]]
    parts = []
    for a, b in zip(starts, stops):
        text = f"{a}" if a == b else f"{a}–{b}"
        if time is not None:
            text += f" (t = {time[a]:.3f} s)" if a == b else f" (t = {time[a]:.3f}–{time[b]:.3f} s)"
        parts.append(text)
    return ", ".join(parts)


@dataclass(frozen=True)
class Pose:
    """Pose of a body frame in the lab over frames.

    Attributes
    ----------
    rotation : ndarray, shape (F, 3, 3)
        lab_R_body: its columns are the body x, y, z axes in lab coordinates.
    origin : ndarray, shape (F, 3)
        Body origin in the lab, m.
    """

    rotation: np.ndarray
    origin: np.ndarray

    def to_lab(self, local: np.ndarray) -> np.ndarray:
        """Lab positions (F, 3) of body-fixed points given as (3,) or (F, 3) body coordinates."""
        return np.einsum("fij,fj->fi", self.rotation, np.broadcast_to(local, self.origin.shape)) + self.origin

    def to_body(self, points: np.ndarray) -> np.ndarray:
        """Body coordinates (F, 3) of lab points (F, 3)."""
        return np.einsum("fji,fj->fi", self.rotation, points - self.origin)


def _pose(origin: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> Pose:
    return Pose(np.stack([x, y, z], axis=-1), origin)


def pelvis_frame(r_asis: np.ndarray, l_asis: np.ndarray, mid_psis: np.ndarray) -> Pose:
    """Pelvis frame of Appendix F, origin at mid-ASIS (docs/contract.md §1).

    z from the origin to the right ASIS; y = (mid-PSIS - origin) × z (up);
    x = y × z (anterior). Inputs (F, 3) in the lab, m.
    """
    origin = 0.5 * (r_asis + l_asis)
    z = _unit(r_asis - origin, "pelvis z (ASIS)")
    y = _unit(np.cross(mid_psis - origin, z), "pelvis y (PSIS)")
    return _pose(origin, np.cross(y, z), y, z)


def femur_frame(hjc: np.ndarray, kjc: np.ndarray, lateral: np.ndarray) -> Pose:
    """Femur (thigh) frame of Appendix F, origin at the HJC (docs/contract.md §1).

    y from the KJC to the HJC; x = y × (lateral - KJC) (anterior for the right
    leg), ``lateral`` being the greater trochanter as in Appendix F or the
    lateral epicondyle where the marker set has no trochanter; z = x × y.
    """
    y = _unit(hjc - kjc, "femur y (KJC to HJC)")
    x = _unit(np.cross(y, lateral - kjc), "femur x")
    return _pose(hjc, x, y, np.cross(x, y))


def tibia_frame(kjc: np.ndarray, ajc: np.ndarray, lat_malleolus: np.ndarray) -> Pose:
    """Tibia (shank) frame of Appendix F, origin at the KJC (docs/contract.md §1).

    y from the AJC (mid-malleoli) to the KJC; x = y × (lateral malleolus - AJC);
    z = x × y.
    """
    y = _unit(kjc - ajc, "tibia y (AJC to KJC)")
    x = _unit(np.cross(y, lat_malleolus - ajc), "tibia x")
    return _pose(kjc, x, y, np.cross(x, y))


def foot_frame(ajc: np.ndarray, heel: np.ndarray, toe: np.ndarray) -> Pose:
    """Foot frame of Appendix F relabelled x anterior, y up, z right, origin at the AJC (docs/contract.md §1).

    Appendix F: y_F heel to toe, x_F = y_F × (AJC - heel), z_F = x_F × y_F,
    origin at the heel. Here x = y_F, y = z_F, z = x_F (a cyclic relabelling,
    still right-handed) and the origin is the foot's AJC.
    """
    x = _unit(toe - heel, "foot x (heel to toe)")
    z = _unit(np.cross(x, ajc - heel), "foot z")
    return _pose(ajc, x, np.cross(z, x), z)


def cardan_zxy(d: np.ndarray) -> np.ndarray:
    """Z-X-Y Cardan angles of rotation matrices D = Rz(θz) Rx(θx) Ry(θy) (Eq 5.8-5.9).

    θx = asin(D32), θy = atan2(-D31, D33), θz = atan2(-D12, D22) (1-based
    indices), singular at θx = ±90°.

    Parameters
    ----------
    d : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
        (θz, θx, θy) in rad: flexion, adduction, rotation order.
    """
    tx = np.arcsin(np.clip(d[..., 2, 1], -1.0, 1.0))
    ty = np.arctan2(-d[..., 2, 0], d[..., 2, 2])
    tz = np.arctan2(-d[..., 0, 1], d[..., 1, 1])
    return np.stack([tz, tx, ty], axis=-1)
