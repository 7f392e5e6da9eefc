"""Segment frames (thesis Appendix F, origins of docs/contract.md §1) and body-frame geometry.

A body frame is given as (R, o): R's columns are the body x, y, z axes in the
frame the landmarks are given in, o the body origin there. A point p in that
frame is R.T @ (p - o) in the body.
"""

from __future__ import annotations

import numpy as np

from ..frames import cardan_zxy, femur_frame, foot_frame, pelvis_frame, tibia_frame


def segment_frames(lm: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Body frames (R, o) of pelvis, femur, tibia and foot from one set of landmarks.

    The frame definitions are those of :mod:`hkf.frames` (Appendix F axes,
    docs/contract.md §1 origins, foot relabelled x anterior, y up, z right), applied to a
    single pose.

    Parameters
    ----------
    lm : dict name → (3,) point, names as in ``models/landmarks.csv``; needs the
        ASISs and PSISs, hip/knee/ankle joint centres, greater trochanter,
        lateral malleolus, heel and toe.
    """
    one = {k: np.asarray(v, float)[None] for k, v in lm.items()}
    mid_psis = 0.5 * (one["right_psis"] + one["left_psis"])
    hjc, kjc, ajc = one["hip_joint_centre"], one["knee_joint_centre"], one["ankle_joint_centre"]
    poses = {
        "pelvis": pelvis_frame(one["right_asis"], one["left_asis"], mid_psis),
        "femur": femur_frame(hjc, kjc, one["greater_trochanter"]),
        "tibia": tibia_frame(kjc, ajc, one["lateral_malleolus"]),
        "foot": foot_frame(ajc, one["heel"], one["toe"]),
    }
    return {body: (pose.rotation[0], pose.origin[0]) for body, pose in poses.items()}


def to_body(frame: tuple[np.ndarray, np.ndarray], p: np.ndarray) -> np.ndarray:
    """Points (..., 3) expressed in the body frame ``frame`` = (R, o)."""
    R, o = frame
    return (np.asarray(p) - o) @ R


def from_body(frame: tuple[np.ndarray, np.ndarray], p: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_body`."""
    R, o = frame
    return np.asarray(p) @ R.T + o


def zxy_angles(R_rel: np.ndarray) -> np.ndarray:
    """Cardan Z-X-Y angles (θz, θx, θy) of R_rel = Rz(θz)·Rx(θx)·Ry(θy) (Eq 5.9)."""
    return cardan_zxy(np.asarray(R_rel))
