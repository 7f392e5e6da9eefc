"""Joint centres: hip regressions, SCoRE, SARA functional axes, an OpenSim model's hip (docs/contract.md §5).

Results are :class:`JointCentre` values in the cluster frames of a static
trial (its lab frame, m), passed to :func:`hkf.kinematics.calibration.calibrate_static`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hkf.coordinates import JOINT_SEGMENTS
from hkf.frames import MarkerError, Pose
from hkf.io import MarkerData, read_osim

from .clusters import cluster_shapes, fit_clusters, rigid_fit
from .markersets import PLAUSIBLE_DISTANCES_M, MarkerSet, landmark_trajectory
from .signal import fill_and_filter, fill_gaps

log = logging.getLogger(__name__)


def harrington_hjc(pelvis_width: float, pelvis_depth: float) -> np.ndarray:
    """Right hip joint centre in the pelvis frame (m), Harrington et al. (2007).

    Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN (2007)
    J Biomech 40:595-602, equations from pelvis width PW (ASIS to ASIS) and
    depth PD (mid-ASIS to mid-PSIS), in mm, pelvis frame of Appendix F:
    x = -0.24 PD - 9.9, y = -0.30 PW - 10.9, z = +0.33 PW + 7.3.

    Parameters
    ----------
    pelvis_width, pelvis_depth : float
        In m.
    """
    pw, pd = 1e3 * pelvis_width, 1e3 * pelvis_depth
    return 1e-3 * np.array([-0.24 * pd - 9.9, -0.30 * pw - 10.9, 0.33 * pw + 7.3])


def bell_hjc(pelvis_width: float) -> np.ndarray:
    """Right hip joint centre in the pelvis frame (m), Bell, Pedersen & Brand (1990).

    J Biomech 23:617-621: (-0.19, -0.30, +0.36) x PW (pelvis width, m) from mid-ASIS.
    """
    return np.array([-0.19, -0.30, 0.36]) * pelvis_width


@dataclass(frozen=True)
class ScoreResult:
    """Centre of rotation between two segments from SCoRE (Eq 5.1).

    Attributes
    ----------
    proximal_local, distal_local : ndarray, shape (3,)
        The centre in the proximal and the distal frame.
    centre : ndarray, shape (F, 3)
        Lab position per frame: mean of the two segment-fixed estimates.
    residual : ndarray, shape (F,)
        Distance between the two estimates per frame, m.
    condition : float
        Condition number of the least-squares matrix (large: centre poorly
        determined along a functional axis, e.g. a pure-flexion knee trial).
    null_direction : ndarray, shape (6,)
        Right singular vector of the smallest singular value, (axis in the
        proximal frame, axis in the distal frame): the direction along which
        (c_p, c_d) is least determined. For a hinge-like motion its halves are
        the functional axis in each frame (as in SARA, Ehrig et al. 2007) and
        any point on that axis fits about as well.
    """

    proximal_local: np.ndarray
    distal_local: np.ndarray
    centre: np.ndarray
    residual: np.ndarray
    condition: float
    null_direction: np.ndarray


def _score_system(proximal: Pose, distal: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SVD of Eq 5.1's stacked system A = [pR_n  -dR_n], b = dO_n - pO_n: (U^T b, singular values, V^T)."""
    a = np.concatenate([proximal.rotation, -distal.rotation], axis=2).reshape(-1, 6)
    b = (distal.origin - proximal.origin).reshape(-1)
    u, sv, vt = np.linalg.svd(a, full_matrices=False)
    return u.T @ b, sv, vt


def score(proximal: Pose, distal: Pose) -> ScoreResult:
    """Symmetrical Centre of Rotation Estimation (Ehrig et al. 2006), Eq 5.1.

    Solves, by linear least squares over all frames n,
    [pR_n  -dR_n] [c_p; c_d] = dO_n - pO_n,
    i.e. the point fixed in the proximal frame (c_p) and the point fixed in
    the distal frame (c_d) that stay together best. Both segments may move.
    """
    utb, sv, vt = _score_system(proximal, distal)
    if not sv[-1] > 0:
        raise ValueError("SCoRE: the segments do not move relative to each other (singular system)")
    sol = vt.T @ (utb / sv)  # least squares
    condition = float(sv[0] / sv[-1])
    if condition > 1e3:
        log.warning("SCoRE: condition number %.3g, the centre is poorly determined along the functional axis",
                    condition)
    return _score_result(proximal, distal, sol, condition, vt[-1])


def _score_result(proximal: Pose, distal: Pose, sol: np.ndarray, condition: float, null: np.ndarray) -> ScoreResult:
    cp, cd = sol[:3], sol[3:]
    centre_p, centre_d = proximal.to_lab(cp), distal.to_lab(cd)
    return ScoreResult(cp, cd, 0.5 * (centre_p + centre_d), np.linalg.norm(centre_p - centre_d, axis=1),
                       condition, null)


def score_nearest(result: ScoreResult, proximal: Pose, distal: Pose, point_proximal: np.ndarray) -> ScoreResult:
    """Slide a SCoRE solution along its least-determined direction to the point nearest ``point_proximal``.

    (c_p, c_d) + s·n, with n = ``result.null_direction`` and s minimising
    |c_p + s·n_p − point_proximal|. For a knee flexion trial this places the
    centre on the functional flexion axis next to, e.g., the epicondyle
    midpoint, instead of wherever noise puts it along the axis (tens of mm
    for a pure-flexion trial with 1 mm marker noise).

    Parameters
    ----------
    result : ScoreResult
        From :func:`score` on ``proximal`` and ``distal``.
    proximal, distal : Pose
        The segment poses SCoRE was run on.
    point_proximal : ndarray, shape (3,)
        Target point in the proximal frame, m.
    """
    n = result.null_direction
    s = float((point_proximal - result.proximal_local) @ n[:3] / (n[:3] @ n[:3]))
    sol = np.concatenate([result.proximal_local, result.distal_local]) + s * n
    return _score_result(proximal, distal, sol, result.condition, n)


def sara(proximal: Pose, distal: Pose) -> ScoreResult:
    """Symmetrical Axis of Rotation Approach (Ehrig et al. 2007, J Biomech 40:2150-2157).

    The axis fixed in both segments that moves least relative to them is the
    set of solutions of SCoRE's system (Eq 5.1, :func:`score`) for a hinge:
    its direction is the right singular vector of the smallest singular value
    (halves: the axis in the proximal and the distal frame, the same lab
    vector at every frame), and a point on it is the least-squares solution
    with no component along that vector (the component along it is fixed by
    noise alone). Place the centre along the axis with :func:`score_nearest`.

    Returns
    -------
    ScoreResult
        ``proximal_local`` / ``distal_local``: that point in each frame (m);
        ``null_direction``: the axis, (proximal half, distal half);
        ``condition``: σ1/σ5 of the system without the axis direction.

    Raises
    ------
    ValueError
        The segments rotate by less than 5° relative to each other: no axis to find.
    """
    relative = np.einsum("fji,fjk->fik", proximal.rotation, distal.rotation)
    swing = np.degrees(Rotation.from_matrix(np.einsum("ji,fjk->fik", relative[0], relative)).magnitude().max())
    if swing < 5.0:
        raise ValueError(f"SARA: the segments do not rotate relative to each other (at most {swing:.1f}° from the "
                         "first frame; a functional axis needs a range of motion, at least 5°)")
    utb, sv, vt = _score_system(proximal, distal)
    sol = vt[:-1].T @ (utb[:-1] / sv[:-1])
    ratio = float(sv[-1] / sv[-2])
    if ratio > 0.5:
        log.warning("SARA: smallest singular values %.3g and %.3g are alike; the motion is not hinge-like and "
                    "the axis is poorly determined", sv[-1], sv[-2])
    log.info("SARA: σ6/σ5 = %.3g (0 for a pure hinge)", ratio)
    return _score_result(proximal, distal, sol, float(sv[0] / sv[-2]), vt[-1])


@dataclass(frozen=True)
class JointCentre:
    """A functional joint centre in the cluster frames of a static trial (input to :func:`~hkf.kinematics.calibration.calibrate_static`).

    Attributes
    ----------
    joint : {"hip", "knee", "ankle"}
    method : str
        How it was found (recorded in the outputs).
    proximal_local, distal_local : ndarray, shape (3,)
        The centre in the proximal and distal cluster frames, m (cluster
        frames are those of :func:`~hkf.kinematics.calibration.calibrate_static` on the same static trial, i.e.
        its lab frame, Y up).
    rms_residual : float
        RMS distance between the two segment-fixed estimates over the trial, m.
    axis_proximal, axis_distal : ndarray, shape (3,), optional
        Unit functional axis (:func:`functional_axis`) in the same two frames,
        pointing to the subject's right (lateral for the right leg).
    width : float, optional
        Joint width (m) along the axis: :func:`~hkf.kinematics.calibration.calibrate_static` puts virtual
        epicondyles (knee) or malleoli (ankle) at the centre ± width/2 along
        ``axis_proximal`` when the marker set has none.
    """

    joint: str
    method: str
    proximal_local: np.ndarray
    distal_local: np.ndarray
    rms_residual: float
    axis_proximal: np.ndarray | None = None
    axis_distal: np.ndarray | None = None
    width: float | None = None


#: Landmarks on the lateral (+) and medial (-) side of each functional axis (virtual when the set has none).
AXIS_LANDMARKS = {"knee": ("lat_epicondyle", "med_epicondyle"), "ankle": ("lat_malleolus", "med_malleolus")}
#: Rules placing the centre on a functional axis (:func:`functional_axis`), per joint; the first is the default.
AXIS_CENTRES = {"knee": ("patella",), "ankle": ("heel_toe",)}
#: Default joint widths (m) for virtual landmarks: the knee from the mean bicondylar width of 192 adult male
#: femora, 88.6 mm (78.5 mm for 168 female; Terzidis et al. 2012, Anat Res Int 2012:679658); the ankle a
#: nominal 70 mm. Neither moves a centre or a frame axis: the width only sets how far the virtual points
#: sit from the centre along the axis.
DEFAULT_WIDTH = {"knee": 0.0886, "ankle": 0.070}


def _functional_poses(trial: MarkerData, static: MarkerData, markerset: MarkerSet, joint: str,
                      cutoff: float | None, max_gap: int, max_cluster_rms: float) -> tuple[Pose, Pose]:
    """Proximal and distal cluster poses of a joint over a trial, in the static trial's cluster frames."""
    prox, dist = JOINT_SEGMENTS[joint]
    refs = cluster_shapes(static, markerset, (prox, dist), max_gap)
    trial = fill_and_filter(trial, markerset.clusters[prox] + markerset.clusters[dist], cutoff, max_gap)
    fits = fit_clusters(trial, markerset, refs, (prox, dist), max_cluster_rms)
    return Pose(fits[prox].rotation, fits[prox].translation), Pose(fits[dist].rotation, fits[dist].translation)


def _static_mean(static: MarkerData, markerset: MarkerSet, name: str, purpose: str, max_gap: int) -> np.ndarray:
    """Mean static position (3,) of a landmark, m."""
    labels = markerset.require(name, purpose)
    return landmark_trajectory(fill_gaps(static, labels, max_gap), markerset, name).mean(axis=0)


def functional_axis(
    trial: MarkerData,
    static: MarkerData,
    markerset: MarkerSet,
    joint: str,
    *,
    centre: str | None = None,
    width: float | None = None,
    cutoff: float | None = 6.0,
    max_gap: int = 10,
    max_cluster_rms: float = 0.03,
) -> JointCentre:
    """Knee (femur–tibia) or ankle (tibia–foot) centre on a functional axis found by :func:`sara`.

    For marker sets without epicondyle or malleolus markers. The cluster poses
    come from rigid fits to the static shapes (as in
    :func:`functional_joint_centre`); the trial may be a functional one or the
    dynamic trial itself. SARA fixes the axis; where along it the centre lies is
    set by a stated rule, in the static pose (static lab frame, Y up):

    * knee ``"patella"``: the point of the axis nearest the patella marker,
      i.e. the centre at the patella's mediolateral position (the patella
      sits over the trochlear groove, between the condyles); with epicondyle
      markers use :func:`functional_joint_centre`, which places it nearest
      their midpoint;
    * ankle ``"heel_toe"``: the point of the axis nearest the heel–toe line,
      i.e. where the axis crosses the foot's sagittal plane through the heel
      and toe markers (the foot's long axis runs under the talus).

    The axis is oriented to the subject's right (by the static ASIS markers).
    :func:`~hkf.kinematics.calibration.calibrate_static` puts virtual epicondyles or malleoli at the centre ±
    ``width``/2 along it where the marker set has none, so that the Appendix F
    frames are built as usual: the femur's lateral direction (or the tibia's)
    is then the functional axis.

    Parameters
    ----------
    trial : MarkerData
        The motion (functional trial, or the dynamic trial).
    static : MarkerData
        The static trial that defines the cluster frames.
    markerset : MarkerSet
    joint : {"knee", "ankle"}
    centre : str, optional
        Rule placing the centre on the axis (above, :data:`AXIS_CENTRES`).
    width : float, optional
        Joint width, m (default :data:`DEFAULT_WIDTH`).
    cutoff, max_gap, max_cluster_rms
        As in :func:`functional_joint_centre`.
    """
    if joint not in AXIS_CENTRES:
        raise ValueError(f"joint must be 'knee' or 'ankle', got {joint!r}")
    centre = AXIS_CENTRES[joint][0] if centre is None else centre
    if centre not in AXIS_CENTRES[joint]:
        raise ValueError(f"{joint} centre rule must be one of {AXIS_CENTRES[joint]}, got {centre!r}")
    width = DEFAULT_WIDTH[joint] if width is None else float(width)
    lo, hi = PLAUSIBLE_DISTANCES_M[f"{joint} width"]
    if not lo <= width <= hi:
        raise ValueError(f"{joint} width {width!r} m is outside the plausible {lo}–{hi} m (metres expected)")
    poses = _functional_poses(trial, static, markerset, joint, cutoff, max_gap, max_cluster_rms)
    res = sara(*poses)
    n = res.null_direction
    purpose = f"the {joint} centre on its functional axis (centre = {centre!r})"
    if centre == "patella":
        target = _static_mean(static, markerset, "patella", purpose, max_gap)
        rule = f"nearest the patella marker ({'+'.join(markerset.landmarks['patella'])})"
    else:  # heel_toe: the point of the axis nearest the heel-toe line
        heel, toe = (_static_mean(static, markerset, k, purpose, max_gap) for k in ("heel", "toe"))
        (s, _), *_ = np.linalg.lstsq(np.column_stack([n[:3], heel - toe]), heel - res.proximal_local, rcond=None)
        target = res.proximal_local + s * n[:3]
        rule = "nearest the heel–toe line (the foot's sagittal plane)"
    placed = score_nearest(res, *poses, target)
    right = (_static_mean(static, markerset, "r_asis", "the axis' lateral direction", max_gap)
             - _static_mean(static, markerset, "l_asis", "the axis' lateral direction", max_gap))
    n = n if n[:3] @ right > 0 else -n
    rms = float(np.sqrt(np.mean(placed.residual**2)))
    prox, dist = JOINT_SEGMENTS[joint]
    method = (f"SARA axis (Ehrig et al. 2007) {prox}–{dist} on {trial.source}; centre the point of the axis "
              f"{rule} in the static pose; width {width * 1e3:.1f} mm"
              f"{' (default)' if width == DEFAULT_WIDTH[joint] else ''}; RMS residual {rms * 1e3:.1f} mm")
    log.info("%s centre: %s", joint, method)
    return JointCentre(joint, method, placed.proximal_local, placed.distal_local, rms,
                       n[:3] / np.linalg.norm(n[:3]), n[3:] / np.linalg.norm(n[3:]), width)


def functional_joint_centre(
    trial: MarkerData,
    static: MarkerData,
    markerset: MarkerSet,
    joint: str,
    *,
    cutoff: float | None = 6.0,
    max_gap: int = 10,
    max_cluster_rms: float = 0.03,
    knee_on_epicondyles: bool = True,
) -> JointCentre:
    """Hip or knee centre from a functional trial by SCoRE (Eq 5.1, Ehrig et al. 2006).

    The proximal and distal cluster poses (pelvis/femur for the hip,
    femur/tibia for the knee) come from the rigid fit of each cluster to its
    static shape; the result is expressed in those cluster frames and is
    passed to :func:`~hkf.kinematics.calibration.calibrate_static` as ``hip=`` or ``knee=`` with the same static trial.

    Parameters
    ----------
    trial : MarkerData
        Functional trial (star-arc for the hip, flexion-extension for the knee).
    static : MarkerData
        The static trial that defines the cluster frames.
    markerset : MarkerSet
    joint : {"hip", "knee"}
    cutoff : float or None
        Low-pass cutoff in Hz (None: no filtering).
    max_gap : int
        Longest gap filled, frames.
    max_cluster_rms : float
        Largest RMS cluster deformation accepted, m (default 30 mm: skin-mounted
        markers move a few mm; swapped labels or mixed units move far more).
    knee_on_epicondyles : bool
        Knee only (default True): a flexion-extension trial fixes the flexion
        axis but hardly where along it the centre lies, so the centre is moved
        along the axis to the point nearest the static epicondyle midpoint
        (:func:`score_nearest`; the KJC convention of functional-axis methods,
        e.g. Besier et al. 2003). Needs ``lat_epicondyle`` and
        ``med_epicondyle`` in the marker set. The shift is recorded.
    """
    if joint not in ("hip", "knee"):
        raise ValueError(f"joint must be 'hip' or 'knee', got {joint!r}")
    poses = _functional_poses(trial, static, markerset, joint, cutoff, max_gap, max_cluster_rms)
    res = score(*poses)
    method = f"SCoRE (Ehrig et al. 2006, Eq 5.1) on {trial.source}"
    if joint == "knee" and knee_on_epicondyles:
        purpose = "the knee centre along the functional axis (knee_on_epicondyles)"
        names = {name: markerset.require(name, purpose) for name in ("lat_epicondyle", "med_epicondyle")}
        filled = fill_gaps(static, [lab for labs in names.values() for lab in labs], max_gap)
        mid = np.mean([landmark_trajectory(filled, markerset, name).mean(axis=0) for name in names], axis=0)
        moved = score_nearest(res, *poses, mid)
        shift = np.linalg.norm(moved.proximal_local - res.proximal_local)
        method += f", moved {shift * 1e3:.1f} mm along the functional axis to the point nearest the epicondyle midpoint"
        res = moved
    rms = float(np.sqrt(np.mean(res.residual**2)))
    method += f", RMS residual {rms * 1e3:.1f} mm"
    log.info("%s centre: %s", joint, method)
    return JointCentre(joint, method, res.proximal_local, res.distal_local, rms)


def osim_hip_centre(
    osim: str | Path,
    static: MarkerData,
    markerset: MarkerSet,
    *,
    joint: str = "hip_r",
    max_rms: float = 0.01,
    max_gap: int = 10,
) -> JointCentre:
    """The hip centre of a scaled OpenSim model, as a :class:`JointCentre` for :func:`~hkf.kinematics.calibration.calibrate_static`.

    For users whose subject already has an OpenSim model scaled to this static
    trial: the model's pelvis markers (the marker set's pelvis cluster, same
    labels) are rigidly fitted (:func:`rigid_fit`) to their mean static
    positions, which carries the joint's location on the pelvis body into the
    static lab frame. hkf then uses the same hip centre as the OpenSim model.

    Parameters
    ----------
    osim : path
        OpenSim 4 model (:func:`hkf.io.read_osim`).
    static : MarkerData
        The static trial given to :func:`~hkf.kinematics.calibration.calibrate_static`.
    markerset : MarkerSet
    joint : str
        The right hip joint of the model (its parent body carries the pelvis markers).
    max_rms : float
        Largest RMS distance between the model's and the trial's pelvis markers
        after the fit, m (more: the model was not scaled to this trial).

    Raises
    ------
    MarkerError
        A pelvis marker missing from the model or on another body, or a fit
        worse than ``max_rms``.
    """
    geometry = read_osim(osim)
    if joint not in geometry.joints:
        raise MarkerError(f"{geometry.source}: no joint {joint!r} (joints: {sorted(geometry.joints)})")
    body, location = geometry.joints[joint]
    labels = markerset.clusters["pelvis"]
    wrong = [lab for lab in labels if geometry.markers.get(lab, ("",))[0] != body]
    if wrong:
        raise MarkerError(f"{geometry.source}: pelvis cluster markers {wrong} are not markers of body {body!r} "
                          f"(the parent of {joint!r}) in the model")
    filled = fill_gaps(static, labels, max_gap)
    fit = rigid_fit(np.stack([geometry.markers[lab][1] for lab in labels]),
                    np.stack([filled.marker(lab).mean(axis=0) for lab in labels])[None])
    if fit.rms[0] > max_rms:
        raise MarkerError(
            f"{geometry.source}: its pelvis markers {list(labels)} are {fit.rms[0] * 1e3:.1f} mm RMS from those of "
            f"{static.source} (limit {max_rms * 1e3:.0f} mm): was the model scaled to this static trial?"
        )
    centre = fit.rotation[0] @ location + fit.translation[0]
    method = (f"OpenSim model {Path(geometry.source).name} ({joint}), pelvis markers fitted to the static trial "
              f"with {fit.rms[0] * 1e3:.1f} mm RMS")
    log.info("hip centre: %s", method)
    return JointCentre("hip", method, centre, centre, 0.0)
