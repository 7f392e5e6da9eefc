"""Kinematics from motion capture: markers to the model's q, v, a (SPEC §5).

Pipeline, one plain function per step, vectorised over frames:

1. :func:`fill_gaps` -- cubic-spline fill of short NaN runs (at most ``max_gap``
   frames, default 10); longer runs, and runs at either end of the trial, are
   refused with a message naming marker and frames.
2. :func:`butterworth` -- 2nd-order 6 Hz low-pass applied forward and backward
   (zero lag), as in the thesis (§3.2.4, §5.2.3).
3. :func:`calibrate` -- static trial: the shape of each segment's marker
   cluster, and the landmarks and joint centres carried by each cluster
   (calibrated anatomical systems technique). Joint centres: SCoRE (Eq 5.1,
   :func:`functional_joint_centre`) or, without a functional trial, the
   Harrington et al. (2007) hip regression and the epicondyle midpoint for the
   knee; or the hip centre of a scaled OpenSim model (:func:`osim_hip_centre`).
   Marker sets without epicondyles or malleoli: knee and ankle centres on
   functional axes (SARA, :func:`functional_axis`) with virtual landmarks on
   them. The method used is recorded. :meth:`Calibration.subject` gives the subject
   model the calibrated lengths and hip centre.
4. :func:`segment_poses` -- dynamic trial: least-squares rigid fit of each
   cluster (:func:`rigid_fit`), landmarks reconstructed from it, segment frames
   of Appendix F with the origins of SPEC §1 (:mod:`hkf.frames`).
5. :func:`model_coordinates` -- Z-X-Y Cardan angles (Eq 5.9), knee rollback
   law, ankle translations and the pelvis free-flyer pose: q of shape (F, 20).
6. :func:`tangent_derivatives` -- v and a (F, 19) by central differences in
   Pinocchio's tangent space.

:func:`kinematics_from_markers` runs all of them.

Frames and signs (SPEC §1, §2, docs/design.md): lab frame right-handed, Y up;
body frames x anterior, y superior, z right. Rotation matrices ``R`` map body
coordinates to lab coordinates (columns are the body axes). Relative rotations
are D = R_prox^T R_dist = Rz(θz) Rx(θx) Ry(θy); positive angles are flexion /
adduction / internal rotation (hip, knee) and dorsiflexion / adduction /
internal rotation (ankle) for the right leg; knee flexion is -θz because the
knee_flexion axis is -z.

Segment landmarks (canonical names in marker-set TOML files):

=============  =========================================================
pelvis         ``r_asis``, ``l_asis``, ``mid_psis``
femur          ``greater_trochanter``, ``lat_epicondyle``, ``med_epicondyle``
tibia          ``lat_malleolus``, ``med_malleolus``, ``patella`` (static pose only)
foot           ``heel``, ``toe``
=============  =========================================================
"""

from __future__ import annotations

import importlib.resources
import logging
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline
from scipy.signal import butter, filtfilt
from scipy.spatial.transform import Rotation

# Appendix F frames and Cardan angles live in hkf.frames (shared with hkf.urdf_gen); re-exported here.
from hkf.frames import (
    MarkerError, Pose, cardan_zxy, femur_frame, foot_frame, frame_runs, pelvis_frame, tibia_frame,
)
from hkf.errors import HkfError
from hkf.io import MarkerData, TimeSeries, read_osim
from hkf.coordinates import (
    ANKLE_FRAME_JOINT, ANKLE_TRANSLATIONS, BODY_LINKS, COORDINATES, FLEXION_SIGN, JOINT_CENTRE_COORDINATES, JOINT_SEGMENTS, JOINTS,
    KNEE_TRANSLATION, NQ, NV, PELVIS_Q_LABELS, Q_INDEX, ROTATIONAL_COORDINATES, TRANSLATIONAL_COORDINATES, V_INDEX,
    apply_knee_rollback,
)
from hkf.urdf_gen.subject import Subject

__all__ = [
    "SEGMENTS",
    "LANDMARK_SEGMENT",
    "MarkerError",
    "MarkerSetError",
    "MarkerSet",
    "load_markerset",
    "butterworth",
    "effective_cutoff",
    "fill_gaps",
    "RigidFit",
    "rigid_fit",
    "Pose",
    "pelvis_frame",
    "femur_frame",
    "tibia_frame",
    "foot_frame",
    "cardan_zxy",
    "harrington_hjc",
    "bell_hjc",
    "ScoreResult",
    "score",
    "score_nearest",
    "sara",
    "JointCentre",
    "AXIS_CENTRES",
    "DEFAULT_WIDTH",
    "functional_joint_centre",
    "functional_axis",
    "osim_hip_centre",
    "Calibration",
    "calibrate",
    "SegmentPoses",
    "segment_poses",
    "joint_angles",
    "model_coordinates",
    "tangent_derivatives",
    "ModelKinematics",
    "model_kinematics",
    "kinematics_from_markers",
]

log = logging.getLogger(__name__)

#: The segments that carry marker clusters: the model's rigid bodies.
SEGMENTS = BODY_LINKS
#: Segment that carries each landmark.
LANDMARK_SEGMENT = {
    "r_asis": "pelvis", "l_asis": "pelvis", "mid_psis": "pelvis",
    "greater_trochanter": "femur", "lat_epicondyle": "femur", "med_epicondyle": "femur",
    "lat_malleolus": "tibia", "med_malleolus": "tibia",
    "heel": "foot", "toe": "foot",
    "patella": "tibia",  # static pose only: places a functional knee axis' centre (functional_axis)
}

_HJC_METHODS = {
    "harrington2007": "Harrington et al. 2007 regression from pelvis width and depth",
    "bell1990": "Bell et al. 1990 regression from pelvis width",
}
# Plausible adult distances (m); a value 1000x off means the file's units are wrong.
_PLAUSIBLE = {
    "pelvis width": (0.15, 0.45),
    "knee width": (0.05, 0.18),
    "ankle width": (0.03, 0.13),
    "foot length": (0.10, 0.40),
    "femur length": (0.25, 0.60),
    "tibia length": (0.25, 0.60),
}


class MarkerSetError(HkfError):
    """A marker set is malformed or lacks a landmark that the chosen method needs."""


# ------------------------------------------------------------------ helpers


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) pairs, stop exclusive, of the True runs of a 1-D mask."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


# --------------------------------------------------------------- marker sets


@dataclass(frozen=True)
class MarkerSet:
    """Which marker is which landmark, and which markers form each segment's cluster.

    Attributes
    ----------
    name : str
        Marker-set name.
    landmarks : dict of str to tuple of str
        Landmark (canonical name, see module docstring) -> marker labels whose
        mean is the landmark.
    clusters : dict of str to tuple of str
        Segment -> at least three markers fixed to it (a technical cluster).
    femur_lateral : str
        Landmark giving the femur's lateral direction: ``greater_trochanter``
        as in Appendix F, or ``lat_epicondyle`` where the set has no trochanter.
    description : str
        Free text from the file.
    source : str
        The TOML file.
    """

    name: str
    landmarks: dict[str, tuple[str, ...]]
    clusters: dict[str, tuple[str, ...]]
    femur_lateral: str
    description: str = ""
    source: str = ""

    def require(self, landmark: str, purpose: str) -> tuple[str, ...]:
        """Marker labels of a landmark; MarkerSetError naming it and its purpose if absent."""
        try:
            return self.landmarks[landmark]
        except KeyError:
            raise MarkerSetError(
                f"marker set {self.name!r} ({self.source}) has no landmark {landmark!r}, needed for {purpose}"
            ) from None


def load_markerset(name: str | Path) -> MarkerSet:
    """Load a marker set: a shipped name (``"gait2354"``, ``"generic_cluster"``) or a TOML path.

    Shipped sets live in ``models/markersets/NAME.toml`` (package ``hkf.models``).
    The file has ``name``, ``description``, ``femur_lateral``, a ``[landmarks]``
    table (landmark = label or list of labels) and a ``[clusters]`` table
    (segment = list of at least three labels) for each of pelvis, femur, tibia, foot.

    Raises
    ------
    MarkerSetError
        Unknown landmark or segment, short cluster, bad femur_lateral (naming the key and file).
    """
    path = Path(name)
    if path.suffix == ".toml":
        text, source = path.read_text(encoding="utf-8"), str(path)
    else:
        folder = importlib.resources.files("hkf.models") / "markersets"
        res = folder / f"{name}.toml"
        if not res.is_file():
            shipped = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))
            raise FileNotFoundError(f"no shipped marker set {name!r}; shipped: {shipped}")
        text, source = res.read_text(encoding="utf-8"), f"hkf.models/markersets/{name}.toml"
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MarkerSetError(f"{source}: {exc}") from None

    def labels(value, key: str) -> tuple[str, ...]:
        items = (value,) if isinstance(value, str) else tuple(value) if isinstance(value, list) else ()
        if not items or not all(isinstance(s, str) and s for s in items):
            raise MarkerSetError(f"{source}: {key} must be a marker label or a list of labels, got {value!r}")
        return items

    landmarks = {}
    for key, value in raw.get("landmarks", {}).items():
        if key not in LANDMARK_SEGMENT:
            raise MarkerSetError(f"{source}: [landmarks] {key!r} is not one of {sorted(LANDMARK_SEGMENT)}")
        landmarks[key] = labels(value, f"[landmarks] {key}")
    clusters = {}
    for key, value in raw.get("clusters", {}).items():
        if key not in SEGMENTS:
            raise MarkerSetError(f"{source}: [clusters] {key!r} is not one of {SEGMENTS}")
        clusters[key] = labels(value, f"[clusters] {key}")
        if len(set(clusters[key])) < 3:
            raise MarkerSetError(f"{source}: [clusters] {key} needs at least three distinct markers")
    missing = [s for s in SEGMENTS if s not in clusters]
    if missing:
        raise MarkerSetError(f"{source}: [clusters] lacks {missing}")
    lateral = raw.get("femur_lateral", "greater_trochanter")
    if lateral not in ("greater_trochanter", "lat_epicondyle"):
        raise MarkerSetError(f"{source}: femur_lateral {lateral!r} is neither greater_trochanter nor lat_epicondyle")
    return MarkerSet(raw.get("name", path.stem), landmarks, clusters, lateral, raw.get("description", ""), source)


# ----------------------------------------------------------- signal processing


def butterworth(data: np.ndarray, rate: float, cutoff: float = 6.0, order: int = 2, axis: int = 0) -> np.ndarray:
    """Zero-lag low-pass: Butterworth (``scipy.signal.butter``) run forward and backward (``filtfilt``).

    The two passes square the magnitude response and cancel the phase: gain 1
    at DC, exactly 0.5 (-6 dB) at ``cutoff``, zero phase lag at every
    frequency. The -3 dB point of the combined filter is lower than ``cutoff``
    (:func:`effective_cutoff`: 4.87 Hz for 6 Hz at 60 Hz sampling, 4.83 Hz at 100 Hz).

    Parameters
    ----------
    data : array_like
        Samples, finite (fill gaps first), along ``axis``.
    rate : float
        Sampling rate in Hz.
    cutoff : float
        Design cutoff of each pass in Hz (default 6 Hz).
    order : int
        Order of each pass (default 2).
    axis : int
        Time axis.
    """
    arr = np.asarray(data, dtype=float)
    if not 0 < cutoff < rate / 2:
        raise ValueError(f"cutoff {cutoff} Hz must lie between 0 and the Nyquist frequency {rate / 2} Hz")
    if not np.isfinite(arr).all():
        raise ValueError("butterworth: data contain NaN or inf; fill gaps first (fill_gaps)")
    b, a = butter(order, cutoff, fs=rate)
    if arr.shape[axis] <= 3 * max(len(a), len(b)):
        raise ValueError(f"butterworth: {arr.shape[axis]} samples are too few for filtfilt")
    return filtfilt(b, a, arr, axis=axis)


def effective_cutoff(cutoff: float, rate: float, order: int = 2) -> float:
    """-3 dB frequency (Hz) of :func:`butterworth` (two passes of a digital Butterworth).

    The bilinear design has |H|² = 1 / (1 + (tan(πf/fs) / tan(πfc/fs))^(2n)); the
    two passes give |H|², which is 1/√2 where tan(πf/fs) = tan(πfc/fs)·(√2 - 1)^(1/2n).
    """
    return rate / np.pi * np.arctan(np.tan(np.pi * cutoff / rate) * (np.sqrt(2.0) - 1.0) ** (1.0 / (2 * order)))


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
    data, t, n = markers.data.copy(), markers.time, len(markers.time)
    problems, filled = [], 0
    for label in labels:
        j = markers.labels.index(label)
        missing = np.isnan(data[:, j]).any(axis=1)
        if not missing.any():
            continue
        bad = []
        for a, b in _runs(missing):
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


# ------------------------------------------------------------------ rigid fit


@dataclass(frozen=True)
class RigidFit:
    """Least-squares rigid motion of a cluster: measured ≈ rotation @ reference + translation.

    Attributes
    ----------
    rotation : ndarray, shape (F, 3, 3)
    translation : ndarray, shape (F, 3), m
    rms : ndarray, shape (F,)
        Root-mean-square marker residual per frame, m.
    residual : ndarray, shape (F, n)
        Residual distance of each marker, m.
    """

    rotation: np.ndarray
    translation: np.ndarray
    rms: np.ndarray
    residual: np.ndarray


def rigid_fit(reference: np.ndarray, measured: np.ndarray) -> RigidFit:
    """Kabsch / Umeyama (1991) least-squares rotation and translation, vectorised over frames.

    Minimises sum_i |R r_i + t - m_i|² with R a proper rotation: with the
    centred cross-covariance H = sum_i (r_i - r̄)(m_i - m̄)^T = U S V^T,
    R = V diag(1, 1, det(V U^T)) U^T and t = m̄ - R r̄.

    Parameters
    ----------
    reference : ndarray, shape (n, 3)
        Marker positions in the reference (cluster) frame, n >= 3 not collinear.
    measured : ndarray, shape (F, n, 3)
        The same markers, per frame.
    """
    ref = np.asarray(reference, dtype=float)
    meas = np.asarray(measured, dtype=float)
    c_ref, c_meas = ref.mean(axis=0), meas.mean(axis=1)
    h = np.einsum("ni,fnj->fij", ref - c_ref, meas - c_meas[:, None, :])
    u, _, vt = np.linalg.svd(h)
    v, ut = np.swapaxes(vt, 1, 2), np.swapaxes(u, 1, 2)
    d = np.ones((len(meas), 3))
    d[:, 2] = np.sign(np.linalg.det(v @ ut))
    rot = (v * d[:, None, :]) @ ut
    trans = c_meas - rot @ c_ref
    residual = np.linalg.norm(np.einsum("fij,nj->fni", rot, ref) + trans[:, None, :] - meas, axis=2)
    return RigidFit(rot, trans, np.sqrt(np.mean(residual**2, axis=1)), residual)


# ---------------------------------------------------------------- joint centres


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
    """A functional joint centre in the cluster frames of a static trial (input to :func:`calibrate`).

    Attributes
    ----------
    joint : {"hip", "knee", "ankle"}
    method : str
        How it was found (recorded in the outputs).
    proximal_local, distal_local : ndarray, shape (3,)
        The centre in the proximal and distal cluster frames, m (cluster
        frames are those of :func:`calibrate` on the same static trial, i.e.
        its lab frame, Y up).
    rms_residual : float
        RMS distance between the two segment-fixed estimates over the trial, m.
    axis_proximal, axis_distal : ndarray, shape (3,), optional
        Unit functional axis (:func:`functional_axis`) in the same two frames,
        pointing to the subject's right (lateral for the right leg).
    width : float, optional
        Joint width (m) along the axis: :func:`calibrate` puts virtual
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


def _cluster_reference(static: MarkerData, markerset: MarkerSet, segments, max_gap: int) -> dict[str, np.ndarray]:
    """Mean static position (n, 3) of each cluster's markers: the cluster frames are the static lab frame."""
    labels = [lab for seg in segments for lab in markerset.clusters[seg]]
    filled = fill_gaps(static, labels, max_gap)
    refs = {}
    for seg in segments:
        ref = np.stack([filled.marker(lab).mean(axis=0) for lab in markerset.clusters[seg]])
        spread = np.linalg.svd(ref - ref.mean(axis=0), compute_uv=False)
        if spread[1] < 1e-3:
            raise MarkerError(
                f"{static.source}: cluster {seg} {markerset.clusters[seg]} is collinear in the static trial"
            )
        refs[seg] = ref
    return refs


def _cluster_fits(trial: MarkerData, markerset: MarkerSet, refs: dict, segments, max_rms: float) -> dict[str, RigidFit]:
    fits = {}
    for seg in segments:
        labels = markerset.clusters[seg]
        fit = rigid_fit(refs[seg], np.stack([trial.marker(lab) for lab in labels], axis=1))
        bad = np.flatnonzero(fit.rms > max_rms)
        if bad.size:
            worst = labels[int(np.argmax(fit.residual[bad].max(axis=0)))]
            raise MarkerError(
                f"{trial.source}: cluster {seg} {labels} departs from its static shape by up to "
                f"{fit.rms.max() * 1e3:.1f} mm RMS (limit {max_rms * 1e3:.0f} mm) at frames "
                f"{frame_runs(bad, trial.time)}; worst marker {worst} (swapped labels, or units "
                f"differing from the static trial: {trial.source_units!r} here)"
            )
        fits[seg] = fit
    return fits


def _prepare(trial: MarkerData, labels, cutoff: float | None, max_gap: int) -> MarkerData:
    """Gap-fill the given markers and low-pass them (cutoff None: no filter)."""
    sub = fill_gaps(trial, labels, max_gap)
    idx = [sub.labels.index(lab) for lab in labels]
    data = sub.data.copy()
    if cutoff is not None:
        data[:, idx] = butterworth(data[:, idx], trial.rate, cutoff)
    return sub.replace_data(data)


def _functional_poses(trial: MarkerData, static: MarkerData, markerset: MarkerSet, joint: str,
                      cutoff: float | None, max_gap: int, max_cluster_rms: float) -> tuple[Pose, Pose]:
    """Proximal and distal cluster poses of a joint over a trial, in the static trial's cluster frames."""
    prox, dist = JOINT_SEGMENTS[joint]
    refs = _cluster_reference(static, markerset, (prox, dist), max_gap)
    trial = _prepare(trial, markerset.clusters[prox] + markerset.clusters[dist], cutoff, max_gap)
    fits = _cluster_fits(trial, markerset, refs, (prox, dist), max_cluster_rms)
    return Pose(fits[prox].rotation, fits[prox].translation), Pose(fits[dist].rotation, fits[dist].translation)


def _static_mean(static: MarkerData, markerset: MarkerSet, name: str, purpose: str, max_gap: int) -> np.ndarray:
    """Mean static position (3,) of a landmark, m."""
    labels = markerset.require(name, purpose)
    return _landmark(fill_gaps(static, labels, max_gap), markerset, name).mean(axis=0)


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
    :func:`calibrate` puts virtual epicondyles or malleoli at the centre ±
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
    lo, hi = _PLAUSIBLE[f"{joint} width"]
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
    passed to :func:`calibrate` as ``hip=`` or ``knee=`` with the same static trial.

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
        mid = np.mean([_landmark(filled, markerset, name).mean(axis=0) for name in names], axis=0)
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
    """The hip centre of a scaled OpenSim model, as a :class:`JointCentre` for :func:`calibrate`.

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
        The static trial given to :func:`calibrate`.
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


# --------------------------------------------------------------- calibration


@dataclass(frozen=True)
class Calibration:
    """Static-trial calibration: cluster shapes and the points each cluster carries.

    Cluster frames are the lab frame of the static trial: a segment-fixed point
    is stored by its mean static position and carried into a dynamic frame by
    the rigid fit of its segment's cluster.

    Attributes
    ----------
    markerset : MarkerSet
    reference : dict of str to ndarray (n, 3)
        Static shape of each segment's cluster, m.
    points : dict of str to dict of str to ndarray (3,)
        Per segment, the points it carries (static lab position, m): landmarks
        needed for the frames and the joint centres ``hjc`` (pelvis), ``kjc``
        (femur and tibia: the femoral and tibial copies, equal at the static
        pose for the epicondyle method), ``ajc`` (tibia and foot).
    joint_offsets : dict of str to ndarray (3,)
        From the static segment frames, for a subject model: ``hip`` = HJC in
        the pelvis frame, ``knee`` = KJC in the femur frame, ``ankle`` = AJC in
        the tibia frame (the last two lie on -y), m.
    lengths : dict of str to float
        Static pelvis width, femur length (HJC-KJC), tibia length (KJC-AJC), foot length, m.
    methods : dict of str to str
        How each joint centre and frame was defined.
    source : str
        The static trial's file.
    """

    markerset: MarkerSet
    reference: dict[str, np.ndarray]
    points: dict[str, dict[str, np.ndarray]]
    joint_offsets: dict[str, np.ndarray]
    lengths: dict[str, float]
    methods: dict[str, str]
    source: str

    def subject(self, subject: Subject) -> Subject:
        """``subject`` with this calibration's geometry, for a model consistent with these frames.

        Sets ``anthropometrics`` thigh_length_m (HJC–KJC), shank_length_m
        (KJC–AJC), pelvis_width_m (inter-ASIS) and ``hip_centre_m`` (the HJC in
        the static pelvis frame). With them the anthropometric model's hip,
        knee and ankle joints sit at this calibration's joint centres, so
        :func:`model_coordinates` needs ankle translations only for soft-tissue
        motion and the knee rollback. Values ``subject`` already states are
        kept (and logged). Foot length is not set: the marker set's heel–toe
        points need not be the model's.
        """
        if subject.landmarks:
            raise ValueError(f"subject {subject.name!r} is scaled by its landmarks; the static calibration's "
                             "lengths and hip centre apply to anthropometric scaling only")
        measured = {
            "thigh_length_m": self.lengths["femur"],
            "shank_length_m": self.lengths["tibia"],
            "pelvis_width_m": self.lengths["pelvis_width"],
        }
        kept = sorted(k for k in measured if k in subject.anthropometrics)
        if subject.hip_centre_m is not None:
            kept.append("hip_centre_m")
        if kept:
            log.info("%s: keeping the subject's own %s over the static calibration's", subject.name, kept)
        hip = self.joint_offsets["hip"] if subject.hip_centre_m is None else subject.hip_centre_m
        return replace(subject, anthropometrics={**measured, **subject.anthropometrics}, hip_centre_m=hip)


def _landmark(markers: MarkerData, markerset: MarkerSet, name: str) -> np.ndarray:
    return np.mean([markers.marker(lab) for lab in markerset.landmarks[name]], axis=0)


def _check_length(what: str, a: np.ndarray, b: np.ndarray, names: str, markers: MarkerData) -> None:
    lo, hi = _PLAUSIBLE[what]
    dist = np.linalg.norm(a - b, axis=-1)
    bad = np.flatnonzero((dist < lo) | (dist > hi))
    if bad.size:
        raise MarkerError(
            f"{markers.source}: {what} {names} is {np.median(dist[bad]):.4g} m at frames "
            f"{frame_runs(bad, markers.time)}, outside the plausible {lo}–{hi} m; the file states units "
            f"{markers.source_units!r}: are they right?"
        )


def calibrate(
    static: MarkerData,
    markerset: MarkerSet,
    *,
    hip: str | JointCentre = "harrington2007",
    knee: str | JointCentre = "epicondyles",
    ankle: str | JointCentre = "malleoli",
    max_gap: int = 10,
    max_cluster_rms: float = 0.03,
) -> Calibration:
    """Calibrate a static trial: cluster shapes, landmarks and joint centres (SPEC §5).

    Parameters
    ----------
    static : MarkerData
        Static standing trial with every cluster marker and landmark.
    markerset : MarkerSet
    hip : {"harrington2007", "bell1990"} or JointCentre
        Hip centre: a regression from the pelvis landmarks (:func:`harrington_hjc`,
        :func:`bell_hjc`) or a SCoRE result from :func:`functional_joint_centre`.
    knee : {"epicondyles"} or JointCentre
        Knee centre: the midpoint of the femoral epicondyles, a SCoRE result
        (:func:`functional_joint_centre`) or a functional axis
        (:func:`functional_axis`).
    ankle : {"malleoli"} or JointCentre
        Ankle centre: the malleoli midpoint or a functional axis (:func:`functional_axis`).
        For a functional axis whose landmarks (epicondyles, malleoli) the
        marker set lacks, virtual ones are placed at the centre ± width/2
        along the axis, carried by the proximal segment's cluster, and used
        by the Appendix F frames like measured ones (recorded in
        ``methods["virtual_landmarks"]``).
    max_gap : int
        Longest gap filled in the static trial, frames.
    max_cluster_rms : float
        Largest RMS cluster deformation accepted within the static trial, m.

    Raises
    ------
    MarkerSetError
        The marker set lacks a landmark needed by a frame or a chosen method.
    MarkerError
        Markers absent, long gaps, or distances implausible for the stated units.
    """
    ms = markerset
    for joint, spec, default in (("knee", knee, "epicondyles"), ("ankle", ankle, "malleoli")):
        if not (isinstance(spec, JointCentre) and spec.joint == joint or isinstance(spec, str) and spec == default):
            raise ValueError(f"{joint} must be {default!r} or a {joint} JointCentre, got {spec!r}")
    virtual = {}  # functional-axis landmarks the set lacks: centre ± width/2 along the axis (static lab)
    for jc in (knee, ankle):
        if isinstance(jc, JointCentre) and jc.axis_proximal is not None:
            for name, sign in zip(AXIS_LANDMARKS[jc.joint], (0.5, -0.5)):
                if name not in ms.landmarks:
                    virtual[name] = jc.proximal_local + sign * jc.width * jc.axis_proximal
    needs = {}  # landmark -> purpose, method-specific first
    hint = ('; without such markers place the {0} on a functional axis: functional_axis(), '
            'trial key {0} = {{ axis = "sara", trial = "dynamic" }}')
    if knee == "epicondyles":
        needs |= dict.fromkeys(AXIS_LANDMARKS["knee"], "the knee centre (epicondyle midpoint)" + hint.format("knee"))
    if isinstance(hip, str):
        if hip not in _HJC_METHODS:
            raise ValueError(f"hip must be one of {sorted(_HJC_METHODS)} or a hip JointCentre, got {hip!r}")
        needs |= {"r_asis": _HJC_METHODS[hip], "l_asis": _HJC_METHODS[hip]}
        if hip == "harrington2007":
            needs["mid_psis"] = _HJC_METHODS[hip] + " (pelvis depth)"
    elif hip.joint != "hip":
        raise ValueError(f"hip must be a hip JointCentre, got one for the {hip.joint}")
    for name in ("r_asis", "l_asis", "mid_psis"):
        needs.setdefault(name, "the pelvis frame (Appendix F)")
    needs.setdefault(ms.femur_lateral, "the femur frame (Appendix F)")
    if ankle == "malleoli":
        needs |= dict.fromkeys(AXIS_LANDMARKS["ankle"], "the tibia frame and the ankle centre (malleoli midpoint)"
                               + hint.format("ankle"))
    needs.setdefault("lat_malleolus", "the tibia frame (Appendix F)")
    needs |= {"heel": "the foot frame (Appendix F)", "toe": "the foot frame (Appendix F)"}
    for name in virtual:
        needs.pop(name, None)

    def by_purpose(items: dict) -> str:  # "a, b (purpose); c (purpose)"
        purposes = {}
        for name, what in items.items():
            purposes.setdefault(needs[name], []).append(what)
        return "; ".join(f"{', '.join(whats)} (for {purpose})" for purpose, whats in purposes.items())

    lacking = {name: repr(name) for name in needs if name not in ms.landmarks}
    if lacking:
        raise MarkerSetError(f"marker set {ms.name!r} ({ms.source}) has no landmark {by_purpose(lacking)}")
    absent = {name: [lab for lab in ms.landmarks[name] if lab not in static.labels] for name in needs}
    absent = {name: f"{name} {labs}" for name, labs in absent.items() if labs}
    if absent:
        raise MarkerError(f"{static.source}: markers not in the file: {by_purpose(absent)}")

    labels = {lab for seg in SEGMENTS for lab in ms.clusters[seg]}
    labels |= {lab for name in needs for lab in ms.landmarks[name]}
    st = fill_gaps(static, sorted(labels), max_gap)
    refs = _cluster_reference(st, ms, SEGMENTS, max_gap)
    lm = {name: _landmark(st, ms, name) for name in needs}  # (F, 3) each

    def names(*keys):
        return "–".join("+".join(ms.landmarks[k]) for k in keys)

    _check_length("pelvis width", lm["r_asis"], lm["l_asis"], names("r_asis", "l_asis"), st)
    if ankle == "malleoli":
        _check_length("ankle width", lm["lat_malleolus"], lm["med_malleolus"], names("lat_malleolus", "med_malleolus"),
                      st)
    _check_length("foot length", lm["heel"], lm["toe"], names("heel", "toe"), st)
    if knee == "epicondyles":
        _check_length("knee width", lm["lat_epicondyle"], lm["med_epicondyle"],
                      names("lat_epicondyle", "med_epicondyle"), st)

    mean = {name: p.mean(axis=0) for name, p in lm.items()} | virtual
    pelvis = pelvis_frame(*(mean[k][None] for k in ("r_asis", "l_asis", "mid_psis")))
    up = pelvis.rotation[0, :, 1]
    if up[1] < np.cos(np.radians(45)):
        raise MarkerError(
            f"{static.source}: in the static trial the pelvis superior axis points along {np.round(up, 2)} "
            f"in the lab, not up (+Y): is the file Y-up (read it with up_axis=...), and are "
            f"{names('r_asis', 'l_asis', 'mid_psis')} labelled right?"
        )
    methods = {}
    if isinstance(hip, str):
        width = float(np.linalg.norm(mean["r_asis"] - mean["l_asis"]))
        depth = float(-pelvis.to_body(mean["mid_psis"][None])[0, 0])
        offset = harrington_hjc(width, depth) if hip == "harrington2007" else bell_hjc(width)
        hjc = pelvis.to_lab(offset)[0]
        methods["hip_centre"] = f"{_HJC_METHODS[hip]} (PW {width * 1e3:.0f} mm, PD {depth * 1e3:.0f} mm)"
    else:
        hjc = hip.proximal_local
        methods["hip_centre"] = hip.method
    if isinstance(knee, str):
        kjc_f = kjc_t = 0.5 * (mean["lat_epicondyle"] + mean["med_epicondyle"])
        methods["knee_centre"] = "epicondyle midpoint (" + names("lat_epicondyle", "med_epicondyle") + ")"
    else:
        kjc_f, kjc_t = knee.proximal_local, knee.distal_local
        methods["knee_centre"] = knee.method
    if isinstance(ankle, str):
        ajc_t = ajc_f = 0.5 * (mean["lat_malleolus"] + mean["med_malleolus"])
        methods["ankle_centre"] = "malleoli midpoint (" + names("lat_malleolus", "med_malleolus") + ")"
    else:
        ajc_t, ajc_f = ankle.proximal_local, ankle.distal_local
        methods["ankle_centre"] = ankle.method
    methods["femur_lateral"] = (
        "greater trochanter (Appendix F)" if ms.femur_lateral == "greater_trochanter"
        else "lateral epicondyle (the marker set has no greater trochanter; Appendix F uses it)"
        + (", virtual, on the functional knee axis" if ms.femur_lateral in virtual else "")
    )
    methods["virtual_landmarks"] = ", ".join(virtual) + (
        ": centre ± width/2 along the functional axis (SARA), carried by the proximal cluster" if virtual else "none")

    # per-frame joint-centre distances, each centre carried by its own cluster
    fits = _cluster_fits(st, ms, refs, SEGMENTS, max_cluster_rms)

    def carried(seg: str, point: np.ndarray) -> np.ndarray:
        return Pose(fits[seg].rotation, fits[seg].translation).to_lab(point)

    _check_length("femur length", carried("pelvis", hjc), carried("femur", kjc_f),
                  f"HJC ({methods['hip_centre']})–KJC ({methods['knee_centre']})", st)
    _check_length("tibia length", carried("tibia", kjc_t), carried("tibia", ajc_t),
                  f"KJC ({methods['knee_centre']})–AJC ({methods['ankle_centre']})", st)

    femur = femur_frame(hjc[None], kjc_f[None], mean[ms.femur_lateral][None])
    tibia = tibia_frame(kjc_t[None], ajc_t[None], mean["lat_malleolus"][None])
    points = {
        "pelvis": {"hjc": hjc, "r_asis": mean["r_asis"], "l_asis": mean["l_asis"], "mid_psis": mean["mid_psis"]},
        "femur": {"kjc": kjc_f, ms.femur_lateral: mean[ms.femur_lateral]},
        "tibia": {"kjc": kjc_t, "ajc": ajc_t, "lat_malleolus": mean["lat_malleolus"]},
        "foot": {"ajc": ajc_f, "heel": mean["heel"], "toe": mean["toe"]},
    }
    for name, point in virtual.items():  # reconstructed in dynamic trials like the landmarks above
        points[LANDMARK_SEGMENT[name]][name] = point
    lengths = {
        "pelvis_width": float(np.linalg.norm(mean["r_asis"] - mean["l_asis"])),
        "femur": float(np.linalg.norm(hjc - kjc_f)),
        "tibia": float(np.linalg.norm(kjc_t - ajc_t)),
        "foot": float(np.linalg.norm(mean["heel"] - mean["toe"])),
    }
    offsets = {
        "hip": pelvis.to_body(hjc[None])[0],
        "knee": femur.to_body(kjc_f[None])[0],
        "ankle": tibia.to_body(ajc_t[None])[0],
    }
    log.info("%s: calibrated; hip %s; knee %s; ankle %s", static.source, methods["hip_centre"],
             methods["knee_centre"], methods["ankle_centre"])
    return Calibration(ms, refs, points, offsets, lengths, methods, static.source)


# ----------------------------------------------------------- dynamic trials


@dataclass(frozen=True)
class SegmentPoses:
    """Segment frames over a trial (Appendix F orientations, SPEC §1 origins).

    Attributes
    ----------
    time : ndarray, shape (F,)
        s.
    rate : float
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

    time: np.ndarray
    rate: float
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
        From :func:`calibrate`.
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
    trial = _prepare(trial, sorted(labels), cutoff, max_gap)
    fits = _cluster_fits(trial, ms, calibration.reference, SEGMENTS, max_cluster_rms)
    p = {}
    for seg in SEGMENTS:
        carrier = Pose(fits[seg].rotation, fits[seg].translation)
        for name, local in calibration.points[seg].items():
            key = name if name in LANDMARK_SEGMENT or name == "hjc" else f"{name}_{seg}"  # kjc_femur, ...
            p[key] = _landmark(trial, ms, name) if name in direct else carrier.to_lab(local)
    if "r_asis" in direct and "l_asis" in direct:
        _check_length("pelvis width", p["r_asis"], p["l_asis"],
                      "–".join("+".join(ms.landmarks[k]) for k in ("r_asis", "l_asis")), trial)
    methods = dict(calibration.methods)
    methods["gaps"] = f"cubic spline through valid samples, gaps of at most {max_gap} frames"
    methods["filter"] = (
        "none" if cutoff is None else
        f"2nd-order Butterworth {cutoff:g} Hz forward-backward on markers (zero lag, -3 dB at "
        f"{effective_cutoff(cutoff, trial.rate):.2f} Hz)"
    )
    methods["reconstructed"] = ", ".join(
        n for seg in SEGMENTS for n in calibration.points[seg] if n in LANDMARK_SEGMENT and n not in direct
    ) or "none"
    return SegmentPoses(
        time=trial.time,
        rate=trial.rate,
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
      (:func:`hkf.coordinates.apply_knee_rollback`, SPEC §2).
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
    q = np.zeros((len(poses.time), pm.nq))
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


def tangent_derivatives(model, q: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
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
    rate : float
        Sampling rate, Hz.
    """
    pm = getattr(model, "pin_model", model)
    n = len(q)
    if n < 3:
        raise ValueError(f"tangent_derivatives needs at least 3 frames, got {n}")
    h = 1.0 / rate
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
class ModelKinematics:
    """Model kinematics of a trial, ready for ``pinocchio.rnea(model, data, q[k], v[k], a[k])``.

    Attributes
    ----------
    time : ndarray, shape (F,)
        s.
    rate : float
        Hz.
    q : ndarray, shape (F, 20)
        Configuration (free-flyer position m, quaternion x y z w, then
        :data:`hkf.coordinates.COORDINATES` in rad or m).
    v, a : ndarray, shape (F, 19)
        Tangent-space velocities and accelerations (:func:`tangent_derivatives`).
    poses : SegmentPoses
        The measured segment frames behind q.
    methods : dict of str to str
        Joint-centre methods, filter, gap filling, differentiation.
    """

    time: np.ndarray
    rate: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    poses: SegmentPoses
    methods: dict[str, str] = field(default_factory=dict)

    def coordinates(self, degrees: bool = True) -> dict[str, np.ndarray]:
        """The 13 joint coordinates by name (F,): rotations in degrees (or rad), translations in m."""
        scale = 180.0 / np.pi if degrees else 1.0
        return {n: self.q[:, Q_INDEX[n]] * (1.0 if n in TRANSLATIONAL_COORDINATES else scale) for n in COORDINATES}

    def to_series(self) -> TimeSeries:
        """Pelvis pose and joint coordinates as a table in degrees (for :func:`hkf.io.write_sto`)."""
        named = self.coordinates(degrees=True)
        return TimeSeries(
            time=self.time,
            labels=PELVIS_Q_LABELS + COORDINATES,
            data=np.column_stack([self.q[:, :len(PELVIS_Q_LABELS)]] + [named[n] for n in COORDINATES]),
            rate=self.rate,
            units=("m",) * 3 + ("",) * 4 + tuple("m" if n in TRANSLATIONAL_COORDINATES else "deg" for n in COORDINATES),
            in_degrees=True,
            header={f"hkf_{key}": value for key, value in self.methods.items()},
            name="hkf_coordinates",
            source=self.poses.source,
        )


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
    """Static + dynamic marker trials to q, v, a of the model (SPEC §5).

    :func:`calibrate` (static), :func:`segment_poses` (gaps, 6 Hz zero-lag
    filter, rigid fits, Appendix F frames), :func:`model_coordinates` and
    :func:`tangent_derivatives`. Parameters as in those functions;
    ``markerset`` may be a shipped name or a TOML path. The measured tibia
    frame is used as it is; trial files (:mod:`hkf.trial`) also turn it to
    the model's knee with :func:`align_knee_to_model` (``knee_alignment``).
    """
    ms = load_markerset(markerset) if isinstance(markerset, (str, Path)) else markerset
    cal = calibrate(static, ms, hip=hip, knee=knee, ankle=ankle, max_gap=max_gap, max_cluster_rms=max_cluster_rms)
    return model_kinematics(segment_poses(trial, cal, cutoff=cutoff, max_gap=max_gap,
                                          max_cluster_rms=max_cluster_rms), model)


def model_kinematics(poses: SegmentPoses, model) -> ModelKinematics:
    """q (:func:`model_coordinates`), v and a (:func:`tangent_derivatives`) of measured segment poses."""
    q = model_coordinates(poses, model)
    v, a = tangent_derivatives(model, q, poses.rate)
    methods = dict(poses.methods)
    methods["derivatives"] = ("central differences in the tangent space (pin.difference), "
                              "second-order one-sided at the ends, of the filtered, unwrapped q")
    return ModelKinematics(poses.time, poses.rate, q, v, a, poses, methods)
