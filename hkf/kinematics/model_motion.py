"""The model's motion from measured segment poses: q, then v and a (docs/contract.md §5, §2).

:func:`model_coordinates` gives q (F, 20) in the layout of
:mod:`hkf.coordinates`; :func:`tangent_derivatives` v and a (F, 19) by finite
differences in Pinocchio's tangent space; :func:`kinematics_from_markers`
runs the whole marker pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from hkf.coordinates import (
    ANKLE_FRAME_JOINT, ANKLE_TRANSLATIONS, JOINT_CENTRE_COORDINATES, JOINTS, KNEE_TRANSLATION, NQ, NV,
    Q_INDEX, ROTATIONAL_COORDINATES, V_INDEX, apply_knee_rollback,
)
from hkf.io import MarkerData, TimeSeries
from hkf.motion import Motion

from .calibration import calibrate_static
from .joint_centres import JointCentre
from .markersets import MarkerSet, load_markerset
from .poses import SegmentPoses, joint_angles, segment_poses


@dataclass(frozen=True)
class _Chain:
    hjc: np.ndarray  # HJC in the pelvis frame (hip_flexion placement)
    kjc: np.ndarray  # KJC in the femur frame (knee_flexion placement)
    ajc: np.ndarray  # AJC in the tibia frame (ankle_tx placement)
    ankle_frame: np.ndarray  # (3, 3) ankle_flexion placement rotation (tibial torsion; identity by default)


def _chain(model: pin.Model) -> _Chain:
    """Check the model against docs/design.md and read its joint-centre offsets."""
    if model.nq != NQ or model.nv != NV or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ValueError(f"model has nq={model.nq}, nv={model.nv}; hkf.coordinates needs a free-flyer and "
                         f"{len(JOINTS)} joints")
    q = pin.neutral(model)
    values = 0.1 + 0.01 * np.arange(len(JOINTS))
    q[7:] = values
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    parent = 1
    centres = set(JOINT_CENTRE_COORDINATES.values())
    for joint, value in zip(JOINTS, values):
        name = joint.name
        if not model.existJointName(name):
            raise ValueError(f"model has no joint {name!r} (hkf.coordinates)")
        jid = model.getJointId(name)
        if model.parents[jid] != parent or model.idx_qs[jid] != Q_INDEX[name] or model.idx_vs[jid] != V_INDEX[name]:
            raise ValueError(f"model joint {name!r} is not at q[{Q_INDEX[name]}] after joint {model.names[parent]!r}")
        placement = model.jointPlacements[jid]
        if (name != ANKLE_FRAME_JOINT and not np.allclose(placement.rotation, np.eye(3), atol=1e-12)) or (
            name not in centres and np.linalg.norm(placement.translation) > 1e-12
        ):
            raise ValueError(f"model joint {name!r} has a placement that docs/design.md does not allow")
        axis = np.array(joint.axis, float)
        motion = placement.inverse() * data.liMi[jid]
        expected_r = pin.exp3(value * axis) if joint.kind == "revolute" else np.eye(3)
        expected_p = value * axis if joint.kind == "prismatic" else np.zeros(3)
        if not (np.allclose(motion.rotation, expected_r, atol=1e-9)
                and np.allclose(motion.translation, expected_p, atol=1e-9)):
            raise ValueError(f"model joint {name!r} is not {joint.kind} along {joint.axis} as hkf.coordinates says")
        parent = jid
    offsets = [model.jointPlacements[model.getJointId(JOINT_CENTRE_COORDINATES[j])].translation.copy()
               for j in ("hip", "knee", "ankle")]
    return _Chain(*offsets, model.jointPlacements[model.getJointId(ANKLE_FRAME_JOINT)].rotation.copy())


def _continuous_quaternions(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions (F, 4), x y z w (Pinocchio's order), with no sign flips between frames."""
    quat = Rotation.from_matrix(rotation).as_quat()
    flips = np.r_[1.0, np.sign(np.einsum("fi,fi->f", quat[1:], quat[:-1]))]
    flips[flips == 0] = 1.0
    return quat * np.cumprod(flips)[:, None]


def model_coordinates(poses: SegmentPoses, model, *, unwrap: bool = True) -> np.ndarray:
    """Configuration q (F, nq=20) of the model for measured segment poses.

    - q[0:3], q[3:7]: pelvis free-flyer, position of mid-ASIS in the lab (m)
      and orientation quaternion (x, y, z, w).
    - hip, knee, ankle rotations: :func:`joint_angles`.
    - knee_anterior from knee_flexion by the rollback law
      (:func:`hkf.coordinates.apply_knee_rollback`, docs/contract.md §2).
    - ankle_tx/ty/tz: the foot's measured AJC minus the AJC that the chain
      above it places (model HJC in the pelvis, KJC in the femur, rollback,
      AJC in the tibia), along the tibia axes. With these the model's foot
      frame coincides with the measured one, position and orientation, and the
      translations absorb the chain's mismatch (nominally 0).

    Parameters
    ----------
    poses : SegmentPoses
    model : pinocchio.Model or an object with ``.pin_model``
        Joint structure of docs/design.md (checked).
    unwrap : bool
        Unwrap the angles over time.
    """
    pm = getattr(model, "pin_model", model)
    chain = _chain(pm)
    if not np.allclose(chain.ankle_frame, poses.ankle_frame_rotation, atol=1e-9):
        raise ValueError(
            "the model's ankle frame (tibial torsion) is not the one of these poses' knee alignment: build "
            "the model with hkf.urdf_gen.build.with_tibial_torsion(spec, poses.ankle_frame_rotation)")
    q = np.zeros((len(poses.time_s), pm.nq))
    q[:, 0:3] = poses.pelvis.origin
    q[:, 3:7] = _continuous_quaternions(poses.pelvis.rotation)
    for name, column in zip(ROTATIONAL_COORDINATES, joint_angles(poses, unwrap=unwrap).T):
        q[:, Q_INDEX[name]] = column
    apply_knee_rollback(q)
    r_t = poses.tibia.rotation
    ajc_chain = (  # knee_anterior slides along the tibia's x axis
        poses.pelvis.origin + poses.pelvis.rotation @ chain.hjc + poses.femur.rotation @ chain.kjc
        + r_t[:, :, 0] * q[:, Q_INDEX[KNEE_TRANSLATION], None] + r_t @ chain.ajc
    )
    q[:, [Q_INDEX[n] for n in ANKLE_TRANSLATIONS]] = np.einsum("fji,fj->fi", r_t, poses.foot.origin - ajc_chain)
    return q


def tangent_derivatives(model, q: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations (F, nv) by finite differences in Pinocchio's tangent space.

    v_k = pin.difference(q_{k-1}, q_{k+1}) / (2 dt) inside the trial and the
    second-order one-sided formulas (4 Δ(q_0, q_1) - Δ(q_0, q_2)) / (2 dt) at
    the ends; a = central differences of v (``np.gradient``, second order at
    the ends). For the free-flyer, Δ is the SE(3) log in the pelvis frame, so
    v[0:6] is Pinocchio's body-frame twist (linear, angular); for the 1-DoF
    joints it is the plain difference. knee_anterior's v and a follow from the
    flexion's by the chain rule of the rollback law. Apply to filtered,
    unwrapped q (:func:`model_coordinates` of filtered markers).

    Parameters
    ----------
    model : pinocchio.Model or an object with ``.pin_model``
    q : ndarray, shape (F, nq), F >= 3
    rate_hz : float
        Sampling rate, Hz.
    """
    pm = getattr(model, "pin_model", model)
    n = len(q)
    if n < 3:
        raise ValueError(f"tangent_derivatives needs at least 3 frames, got {n}")
    h = 1.0 / rate_hz
    q = np.ascontiguousarray(q, dtype=float)

    def diff(i: int, j: int) -> np.ndarray:
        return pin.difference(pm, q[i], q[j])

    v = np.empty((n, pm.nv))
    for k in range(1, n - 1):
        v[k] = diff(k - 1, k + 1) / (2 * h)
    v[0] = (4 * diff(0, 1) - diff(0, 2)) / (2 * h)
    v[-1] = (4 * diff(n - 2, n - 1) - diff(n - 3, n - 1)) / (2 * h)
    a = np.gradient(v, h, axis=0, edge_order=2)
    apply_knee_rollback(None, v, a)
    return v, a


@dataclass(frozen=True)
class ModelKinematics(Motion):
    """Model kinematics of a measured trial: a :class:`~hkf.motion.Motion` with the poses behind it.

    Attributes
    ----------
    time_s, rate_hz, q, v, a, source : the :class:`~hkf.motion.Motion` (v, a by
        :func:`tangent_derivatives`; source the dynamic marker file).
    poses : SegmentPoses
        The measured segment frames behind q.
    methods : dict of str to str
        Joint-centre methods, filter, gap filling, differentiation.
    """

    poses: SegmentPoses
    methods: dict[str, str] = field(default_factory=dict)

    def to_series(self, *, name: str = "hkf_coordinates", header: dict | None = None) -> TimeSeries:
        """:meth:`Motion.to_series <hkf.motion.Motion.to_series>` with ``hkf_<key>`` header entries
        saying how the kinematics were made (:attr:`methods`) before ``header``."""
        methods = {f"hkf_{key}": value for key, value in self.methods.items()}
        return super().to_series(name=name, header={**methods, **(header or {})})


def kinematics_from_markers(
    static: MarkerData,
    trial: MarkerData,
    markerset: MarkerSet | str,
    model,
    *,
    hip: str | JointCentre = "harrington2007",
    knee: str | JointCentre = "epicondyles",
    ankle: str | JointCentre = "malleoli",
    cutoff: float | None = 6.0,
    max_gap: int = 10,
    max_cluster_rms: float = 0.03,
) -> ModelKinematics:
    """Static + dynamic marker trials to q, v, a of the model (docs/contract.md §5).

    :func:`~hkf.kinematics.calibration.calibrate_static` (static), :func:`segment_poses` (gaps, 6 Hz zero-lag
    filter, rigid fits, Appendix F frames), :func:`model_coordinates` and
    :func:`tangent_derivatives`. Parameters as in those functions;
    ``markerset`` may be a shipped name or a TOML path. The measured tibia
    frame is used as it is; trial files (:mod:`hkf.trial`) also turn it to
    the model's knee with :func:`align_knee_to_model` (``knee_alignment``).
    """
    ms = load_markerset(markerset) if isinstance(markerset, (str, Path)) else markerset
    cal = calibrate_static(static, ms, hip=hip, knee=knee, ankle=ankle, max_gap=max_gap, max_cluster_rms=max_cluster_rms)
    return model_kinematics(segment_poses(trial, cal, cutoff=cutoff, max_gap=max_gap,
                                          max_cluster_rms=max_cluster_rms), model)


def model_kinematics(poses: SegmentPoses, model) -> ModelKinematics:
    """q (:func:`model_coordinates`), v and a (:func:`tangent_derivatives`) of measured segment poses."""
    q = model_coordinates(poses, model)
    v, a = tangent_derivatives(model, q, poses.rate_hz)
    methods = dict(poses.methods)
    methods["derivatives"] = ("central differences in the tangent space (pin.difference), "
                              "second-order one-sided at the ends, of the filtered, unwrapped q")
    return ModelKinematics(poses.time_s, poses.rate_hz, q, v, a, poses.source, poses, methods)
