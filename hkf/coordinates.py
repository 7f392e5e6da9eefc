"""The model's coordinate layout, stated once (``docs/design.md``, docs/contract.md §2).

The kinematic tree is a pelvis root on a free-flyer, then 13 one-DoF joints in
one chain (right leg) with massless intermediate links:

* ``q`` (20,): q[0:3] pelvis origin (mid-ASIS) in the lab, m; q[3:7] pelvis
  orientation quaternion x, y, z, w; q[7:20] the :data:`COORDINATES` in order
  (rad for revolute, m for prismatic joints).
* ``v`` (19,): v[0:6] the free-flyer twist in the pelvis frame (linear m/s,
  angular rad/s; names :data:`PELVIS_COORDINATES`); v[6:19] the coordinate rates.

Each joint turns (or slides) its child about (along) ``axis`` in the parent
link's frame: body frames x anterior, y proximal, z right (docs/contract.md §1). Joint
rotations are Z-X-Y Cardan angles (flexion, adduction, rotation; Eq 5.8–5.9);
knee flexion is about −z, so it is −θz of the femur→tibia rotation. The knee
rollback law (docs/contract.md §2) prescribes the one knee translation from the flexion:
``knee_anterior`` = 0.03 m · θ/π (:func:`apply_knee_rollback`).

Everything here is plain data about the layout; the URDF writer
(:mod:`hkf.urdf_gen.urdf`), the model (:mod:`hkf.model`), the kinematics and the
outputs read it from here. This module imports nothing else of hkf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Joint", "JOINTS", "COORDINATES", "ROTATIONAL_COORDINATES", "TRANSLATIONAL_COORDINATES",
    "KNEE_TRANSLATION", "ANKLE_TRANSLATIONS", "JOINT_SEGMENTS", "JOINT_COORDINATES", "JOINT_ROTATIONS",
    "JOINT_CENTRE_COORDINATES", "ANKLE_FRAME_JOINT", "FLEXION_SIGN",
    "BODY_LINKS", "PELVIS_COORDINATES", "PELVIS_Q_LABELS", "NQ", "NV", "Q_INDEX", "V_INDEX",
    "KNEE_ANTERIOR_PER_RAD", "apply_knee_rollback", "as_configurations",
]


@dataclass(frozen=True)
class Joint:
    """One one-DoF joint of the chain.

    Attributes
    ----------
    name : the coordinate's name.
    kind : "revolute" or "prismatic".
    axis : unit axis (3,) in the parent link's frame.
    parent, child : link names; the child of the last joint of hip, knee and
        ankle is the distal body (femur, tibia, foot).
    lower, upper : documented range, rad (revolute) or m (prismatic); used to
        report implausible motions, never to clamp them.
    """

    name: str
    kind: str
    axis: tuple
    parent: str
    child: str
    lower: float
    upper: float


KNEE_ANTERIOR_PER_RAD = 0.03 / math.pi  # m of tibial anterior translation per rad of knee flexion (docs/contract.md §2)
_deg = math.radians

JOINTS = (
    Joint("hip_flexion", "revolute", (0, 0, 1), "pelvis", "hip_z", _deg(-30), _deg(150)),
    Joint("hip_adduction", "revolute", (1, 0, 0), "hip_z", "hip_x", _deg(-50), _deg(50)),
    Joint("hip_rotation", "revolute", (0, 1, 0), "hip_x", "femur", _deg(-60), _deg(60)),
    Joint("knee_flexion", "revolute", (0, 0, -1), "femur", "knee_z", _deg(-10), _deg(170)),
    Joint("knee_adduction", "revolute", (1, 0, 0), "knee_z", "knee_x", _deg(-30), _deg(30)),
    Joint("knee_rotation", "revolute", (0, 1, 0), "knee_x", "knee_y", _deg(-60), _deg(60)),
    Joint("knee_anterior", "prismatic", (1, 0, 0), "knee_y", "tibia",
          KNEE_ANTERIOR_PER_RAD * _deg(-10), KNEE_ANTERIOR_PER_RAD * _deg(170)),
    Joint("ankle_tx", "prismatic", (1, 0, 0), "tibia", "ankle_tx_link", -0.1, 0.1),
    Joint("ankle_ty", "prismatic", (0, 1, 0), "ankle_tx_link", "ankle_ty_link", -0.1, 0.1),
    Joint("ankle_tz", "prismatic", (0, 0, 1), "ankle_ty_link", "ankle_tz_link", -0.1, 0.1),
    Joint("ankle_flexion", "revolute", (0, 0, 1), "ankle_tz_link", "ankle_z", _deg(-80), _deg(60)),
    Joint("ankle_adduction", "revolute", (1, 0, 0), "ankle_z", "ankle_x", _deg(-50), _deg(50)),
    Joint("ankle_rotation", "revolute", (0, 1, 0), "ankle_x", "foot", _deg(-60), _deg(60)),
)

#: The 13 joint coordinates, q[7:20] and v[6:19] order.
COORDINATES = tuple(j.name for j in JOINTS)
ROTATIONAL_COORDINATES = tuple(j.name for j in JOINTS if j.kind == "revolute")  # rad
TRANSLATIONAL_COORDINATES = tuple(j.name for j in JOINTS if j.kind == "prismatic")  # m
#: Joint → (proximal body, distal body).
JOINT_SEGMENTS = {"hip": ("pelvis", "femur"), "knee": ("femur", "tibia"), "ankle": ("tibia", "foot")}
#: Joint → all its coordinates, q/v order.
JOINT_COORDINATES = {joint: tuple(c for c in COORDINATES if c.startswith(joint + "_")) for joint in JOINT_SEGMENTS}
#: Joint → its rotations in Z-X-Y Cardan order (flexion, adduction, rotation) of proximal→distal body.
JOINT_ROTATIONS = {joint: tuple(c for c in names if c in ROTATIONAL_COORDINATES)
                   for joint, names in JOINT_COORDINATES.items()}
#: The knee translation (knee_anterior), prescribed by the rollback law.
(KNEE_TRANSLATION,) = (c for c in JOINT_COORDINATES["knee"] if c in TRANSLATIONAL_COORDINATES)
#: The ankle translations (tibia axes) that absorb the measured chain's mismatch (nominally 0).
ANKLE_TRANSLATIONS = tuple(c for c in JOINT_COORDINATES["ankle"] if c in TRANSLATIONAL_COORDINATES)
#: Joint → the coordinate whose joint placement is the joint centre (in the proximal body frame).
JOINT_CENTRE_COORDINATES = {"hip": "hip_flexion", "knee": "knee_flexion", "ankle": "ankle_tx"}
#: The joint whose placement may turn the ankle rotations' frame in the tibia (a subject's tibial
#: torsion, ``ModelSpec.ankle_frame_rotation``); every other placement has no rotation.
ANKLE_FRAME_JOINT = "ankle_flexion"
#: Joint → +1 or −1: the flexion coordinate is this sign times the Cardan θz (knee: axis −z).
FLEXION_SIGN = {joint: float(next(j.axis[2] for j in JOINTS if j.name == f"{joint}_flexion"))
                for joint in JOINT_ROTATIONS}
#: The four rigid bodies (links with mass): pelvis, then the distal body of hip, knee, ankle.
BODY_LINKS = ("pelvis", "femur", "tibia", "foot")
#: Tangent directions of the free-flyer, v[0:6] (pelvis frame): linear, then angular.
PELVIS_COORDINATES = ("pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_rx", "pelvis_ry", "pelvis_rz")
#: Labels of q[0:7]: pelvis origin (m) and quaternion x, y, z, w.
PELVIS_Q_LABELS = ("pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_qx", "pelvis_qy", "pelvis_qz", "pelvis_qw")
NQ, NV = len(PELVIS_Q_LABELS) + len(COORDINATES), len(PELVIS_COORDINATES) + len(COORDINATES)
#: Coordinate name → index in q (20,) and in v (19,).
Q_INDEX = {name: len(PELVIS_Q_LABELS) + i for i, name in enumerate(COORDINATES)}
V_INDEX = {name: len(PELVIS_COORDINATES) + i for i, name in enumerate(COORDINATES)}


def apply_knee_rollback(q: np.ndarray | None, v: np.ndarray | None = None, a: np.ndarray | None = None) -> None:
    """Set ``knee_anterior`` in place from knee flexion by the rollback law and its derivatives (docs/contract.md §2).

    q (..., 20): q_ant = c·θ with c = :data:`KNEE_ANTERIOR_PER_RAD` m/rad; v and a
    (..., 19): v_ant = c·θ̇ (m/s), a_ant = c·θ̈ (m/s²), the chain rule of the
    linear law. Arrays given as None are left alone.
    """
    if q is not None:
        q[..., Q_INDEX[KNEE_TRANSLATION]] = KNEE_ANTERIOR_PER_RAD * q[..., Q_INDEX["knee_flexion"]]
    for x in (v, a):
        if x is not None:
            x[..., V_INDEX[KNEE_TRANSLATION]] = KNEE_ANTERIOR_PER_RAD * x[..., V_INDEX["knee_flexion"]]


def as_configurations(q) -> np.ndarray:
    """q given as (F, 20) or (20,) as a float (F, 20) array; ``ValueError`` for another shape or
    non-finite values (naming the frames)."""
    q = np.asarray(q, float)
    q2 = np.atleast_2d(q)
    if q2.ndim != 2 or q2.shape[1] != NQ:
        raise ValueError(f"q must have shape (frames, {NQ}) or ({NQ},), got {q.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(q2), axis=1))
    if bad.size:
        raise ValueError(f"q has non-finite values in frame(s) {bad[:10].tolist()}")
    return q2
