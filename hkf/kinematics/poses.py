"""Segment poses of a dynamic trial and the joint angles between them (docs/contract.md §5, Appendix F).

Clusters fitted to the static calibration carry landmarks and joint centres
into each frame; the Appendix F frames (:mod:`hkf.frames`, docs/contract.md §1 origins)
are built on them. Rotations map body to lab coordinates; positions in m.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from hkf.coordinates import FLEXION_SIGN, JOINT_SEGMENTS
from hkf.frames import MarkerError, Pose, cardan_zxy, femur_frame, foot_frame, pelvis_frame, tibia_frame
from hkf.io import MarkerData

from .calibration import Calibration
from .clusters import fit_clusters
from .markersets import LANDMARK_SEGMENT, SEGMENTS, check_distance, landmark_trajectory
from .signal import effective_cutoff, fill_and_filter


@dataclass(frozen=True)
class SegmentPoses:
    """Segment frames over a trial (Appendix F orientations, docs/contract.md §1 origins).

    Attributes
    ----------
    time_s : ndarray, shape (F,)
        s.
    rate_hz : float
        Hz.
    pelvis, femur, tibia, foot : Pose
        Origins at mid-ASIS, HJC, tibial KJC and the foot's AJC.
    points : dict of str to ndarray (F, 3)
        Lab positions of the joint centres (``hjc``, ``kjc_femur``,
        ``kjc_tibia``, ``ajc_tibia``, ``ajc_foot``) and of the landmarks used, m.
    methods : dict of str to str
        Calibration methods plus filtering and gap filling.
    source : str
        The dynamic trial's file.
    tibia_distal : Pose or None
        The malleolar (Appendix F) tibia frame, where :func:`align_knee_to_model` turned ``tibia``
        to the model's knee: the ankle angles are taken from it. None: ``tibia`` itself.
    """

    time_s: np.ndarray
    rate_hz: float
    pelvis: Pose
    femur: Pose
    tibia: Pose
    foot: Pose
    points: dict[str, np.ndarray]
    methods: dict[str, str]
    source: str
    tibia_distal: Pose | None = None

    @property
    def ankle_frame_rotation(self) -> np.ndarray:
        """(3, 3) rotation of the ankle-side tibia frame in ``tibia`` (constant over the trial;
        identity without knee alignment): the model needs the same
        (:func:`hkf.urdf_gen.build.with_tibial_torsion`)."""
        if self.tibia_distal is None:
            return np.eye(3)
        return self.tibia.rotation[0].T @ self.tibia_distal.rotation[0]


def segment_poses(
    trial: MarkerData,
    calibration: Calibration,
    *,
    cutoff: float | None = 6.0,
    max_gap: int = 10,
    max_cluster_rms: float = 0.03,
) -> SegmentPoses:
    """Segment frames of a dynamic trial from its clusters and the static calibration.

    Every cluster marker must be in the trial. Landmarks whose markers are in
    the trial (and seen at least once) are used as measured; the others (e.g.
    epicondyles and malleoli of a static-only set) are reconstructed from their
    segment's cluster by :func:`rigid_fit`, as are the joint centres. The femur frame uses the
    pelvis-fixed HJC and the femur-fixed KJC; the tibia frame the tibia-fixed
    KJC and AJC; the foot frame the foot-fixed AJC, so each frame is rigid to
    its own segment.

    Parameters
    ----------
    trial : MarkerData
        Dynamic trial.
    calibration : Calibration
        From :func:`~hkf.kinematics.calibration.calibrate_static`.
    cutoff : float or None
        Low-pass cutoff (Hz) of :func:`butterworth` on the markers (None: no filter).
    max_gap : int
        Longest gap filled, frames.
    max_cluster_rms : float
        Largest RMS deformation of a cluster from its static shape, m.
    """
    ms = calibration.markerset

    def seen(label: str) -> bool:  # in the file and seen at least once
        return label in trial.labels and bool(np.isfinite(trial.marker(label)).any())

    direct = [name for seg in SEGMENTS for name in calibration.points[seg]
              if name in ms.landmarks and all(seen(lab) for lab in ms.landmarks[name])]
    labels = {lab for seg in SEGMENTS for lab in ms.clusters[seg]} | {lab for n in direct for lab in ms.landmarks[n]}
    missing = sorted(lab for lab in labels if lab not in trial.labels)
    if missing:
        raise MarkerError(f"{trial.source}: cluster markers {missing} are not in the file (all frames)")
    trial = fill_and_filter(trial, sorted(labels), cutoff, max_gap)
    fits = fit_clusters(trial, ms, calibration.reference, SEGMENTS, max_cluster_rms)
    p = {}
    for seg in SEGMENTS:
        carrier = Pose(fits[seg].rotation, fits[seg].translation)
        for name, local in calibration.points[seg].items():
            key = name if name in LANDMARK_SEGMENT or name == "hjc" else f"{name}_{seg}"  # kjc_femur, ...
            p[key] = landmark_trajectory(trial, ms, name) if name in direct else carrier.to_lab(local)
    if "r_asis" in direct and "l_asis" in direct:
        check_distance("pelvis width", p["r_asis"], p["l_asis"],
                      "–".join("+".join(ms.landmarks[k]) for k in ("r_asis", "l_asis")), trial)
    methods = dict(calibration.methods)
    methods["gaps"] = f"cubic spline through valid samples, gaps of at most {max_gap} frames"
    methods["filter"] = (
        "none" if cutoff is None else
        f"2nd-order Butterworth {cutoff:g} Hz forward-backward on markers (zero lag, -3 dB at "
        f"{effective_cutoff(cutoff, trial.rate_hz):.2f} Hz)"
    )
    methods["reconstructed"] = ", ".join(
        n for seg in SEGMENTS for n in calibration.points[seg] if n in LANDMARK_SEGMENT and n not in direct
    ) or "none"
    return SegmentPoses(
        time_s=trial.time_s,
        rate_hz=trial.rate_hz,
        pelvis=pelvis_frame(p["r_asis"], p["l_asis"], p["mid_psis"]),
        femur=femur_frame(p["hjc"], p["kjc_femur"], p[ms.femur_lateral]),
        tibia=tibia_frame(p["kjc_tibia"], p["ajc_tibia"], p["lat_malleolus"]),
        foot=foot_frame(p["ajc_foot"], p["heel"], p["toe"]),
        points=p,
        methods=methods,
        source=trial.source,
    )


def _relative(proximal: Pose, distal: Pose) -> np.ndarray:
    """D = R_prox^T R_dist, shape (F, 3, 3)."""
    return np.einsum("fji,fjk->fik", proximal.rotation, distal.rotation)


def joint_angles(poses: SegmentPoses, *, unwrap: bool = True) -> np.ndarray:
    """The 9 rotational coordinates (rad), columns in :data:`hkf.coordinates.ROTATIONAL_COORDINATES` order.

    Z-X-Y Cardan angles (Eq 5.9, :func:`cardan_zxy`) of pelvis→femur,
    femur→tibia and tibia→foot (:data:`~hkf.coordinates.JOINT_SEGMENTS`; for the ankle the
    ankle-side tibia frame ``tibia_distal`` where the knee was aligned); each flexion is
    :data:`~hkf.coordinates.FLEXION_SIGN` × θz (knee_flexion = −θz, its axis is −z). With
    ``unwrap`` each column is made continuous in time (``np.unwrap``).
    """
    def proximal_pose(joint: str, proximal: str) -> Pose:
        if joint == "ankle" and poses.tibia_distal is not None:
            return poses.tibia_distal
        return getattr(poses, proximal)

    angles = np.concatenate([
        cardan_zxy(_relative(proximal_pose(joint, proximal), getattr(poses, distal))) * [FLEXION_SIGN[joint], 1.0, 1.0]
        for joint, (proximal, distal) in JOINT_SEGMENTS.items()
    ], axis=1)
    return np.unwrap(angles, axis=0) if unwrap else angles


def align_knee_to_model(poses: SegmentPoses, static: SegmentPoses, reference_rad: dict, *,
                        keep_malleolar_ankle: bool = False) -> SegmentPoses:
    """Poses whose tibia frame is turned, once for the whole trial, so that the static trial's knee
    adduction and rotation are the model's reference ones (``HkfModel.spec.reference_pose_rad``).

    The Appendix F tibia frame is built on the malleoli, so its knee rotation in standing is the
    subject's tibial torsion (and the marker placement), not a motion: the knee is locked in
    extension (screw-home). The model's muscle attachments sit in the donor's frame, whose
    reference knee rotation is the donor's torsion (−28° for the generic model). Putting the donor
    tibia in a subject's malleolar frame as it is would turn its proximal end, the tibial condyles
    and the fibular head with the hamstring insertions, by the difference of the two torsions
    relative to the femur (20–23° on the shared walks). So the tibia frame is right-multiplied by
    the constant rotation C = D_s^T·D_ref, D_s the mean static femur→tibia rotation and D_ref the
    one with the static flexion and the model's adduction and rotation (Z-X-Y, Eq 5.8): the knee
    is congruent in the static pose and knee flexion is untouched. By default the ankle coordinates
    take up the torsion (the ankle is measured from the turned frame). With
    ``keep_malleolar_ankle`` the malleolar frame is kept as ``tibia_distal``: the ankle angles stay
    those of the subject's malleoli, and the model must take the difference into its tibia
    (``SegmentPoses.ankle_frame_rotation`` = Cᵀ, :func:`hkf.urdf_gen.build.with_tibial_torsion`).
    Rotations are unitless; origins (m) do not change.
    """
    z, x, y = cardan_zxy(_relative(static.femur, static.tibia)).mean(axis=0)
    measured = Rotation.from_euler("ZXY", [z, x, y]).as_matrix()
    model = Rotation.from_euler("ZXY", [z, reference_rad["knee_adduction"], reference_rad["knee_rotation"]]).as_matrix()
    turn = measured.T @ model
    methods = dict(poses.methods)
    methods["knee_alignment"] = (
        f"tibia frame turned to the model's knee in the static trial: adduction {np.degrees(x):+.1f} → "
        f"{np.degrees(reference_rad['knee_adduction']):+.1f}°, rotation {np.degrees(y):+.1f} → "
        f"{np.degrees(reference_rad['knee_rotation']):+.1f}° (align_knee_to_model)"
    )
    if keep_malleolar_ankle:
        methods["knee_alignment"] += "; ankle from the malleolar frame, tibial torsion in the model"
    return replace(poses, tibia=Pose(poses.tibia.rotation @ turn, poses.tibia.origin), methods=methods,
                   tibia_distal=poses.tibia if keep_malleolar_ankle else None)
