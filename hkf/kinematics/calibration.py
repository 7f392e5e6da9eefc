"""Static-trial calibration: cluster shapes, landmarks and joint centres (docs/contract.md §5).

:func:`calibrate_static` is the calibrated anatomical systems technique: each
segment's cluster shape, and the landmarks and joint centres each cluster
carries, from one static standing trial (m, its lab frame, Y up).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from hkf.frames import MarkerError, Pose, femur_frame, pelvis_frame, tibia_frame
from hkf.io import MarkerData
from hkf.urdf_gen.subject import Subject

from .clusters import cluster_shapes, fit_clusters
from .joint_centres import AXIS_LANDMARKS, JointCentre, bell_hjc, harrington_hjc
from .markersets import LANDMARK_SEGMENT, SEGMENTS, MarkerSet, MarkerSetError, check_distance, landmark_trajectory
from .signal import fill_gaps

log = logging.getLogger(__name__)

_HJC_METHODS = {
    "harrington2007": "Harrington et al. 2007 regression from pelvis width and depth",
    "bell1990": "Bell et al. 1990 regression from pelvis width",
}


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


def calibrate_static(
    static: MarkerData,
    markerset: MarkerSet,
    *,
    hip: str | JointCentre = "harrington2007",
    knee: str | JointCentre = "epicondyles",
    ankle: str | JointCentre = "malleoli",
    max_gap: int = 10,
    max_cluster_rms: float = 0.03,
) -> Calibration:
    """Calibrate a static trial: cluster shapes, landmarks and joint centres (docs/contract.md §5).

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
    refs = cluster_shapes(st, ms, SEGMENTS, max_gap)
    lm = {name: landmark_trajectory(st, ms, name) for name in needs}  # (F, 3) each

    def names(*keys):
        return "–".join("+".join(ms.landmarks[k]) for k in keys)

    check_distance("pelvis width", lm["r_asis"], lm["l_asis"], names("r_asis", "l_asis"), st)
    if ankle == "malleoli":
        check_distance("ankle width", lm["lat_malleolus"], lm["med_malleolus"], names("lat_malleolus", "med_malleolus"),
                      st)
    check_distance("foot length", lm["heel"], lm["toe"], names("heel", "toe"), st)
    if knee == "epicondyles":
        check_distance("knee width", lm["lat_epicondyle"], lm["med_epicondyle"],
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
    def centre(method, lateral: str, medial: str, what: str):
        """(proximal-side, distal-side) centre and its method: the landmark midpoint, or a functional axis."""
        if isinstance(method, str):
            mid = 0.5 * (mean[lateral] + mean[medial])
            return mid, mid, f"{what} midpoint (" + names(lateral, medial) + ")"
        return method.proximal_local, method.distal_local, method.method

    kjc_f, kjc_t, methods["knee_centre"] = centre(knee, "lat_epicondyle", "med_epicondyle", "epicondyle")
    ajc_t, ajc_f, methods["ankle_centre"] = centre(ankle, "lat_malleolus", "med_malleolus", "malleoli")
    methods["femur_lateral"] = (
        "greater trochanter (Appendix F)" if ms.femur_lateral == "greater_trochanter"
        else "lateral epicondyle (the marker set has no greater trochanter; Appendix F uses it)"
        + (", virtual, on the functional knee axis" if ms.femur_lateral in virtual else "")
    )
    methods["virtual_landmarks"] = ", ".join(virtual) + (
        ": centre ± width/2 along the functional axis (SARA), carried by the proximal cluster" if virtual else "none")

    # per-frame joint-centre distances, each centre carried by its own cluster
    fits = fit_clusters(st, ms, refs, SEGMENTS, max_cluster_rms)

    def carried(seg: str, point: np.ndarray) -> np.ndarray:
        return Pose(fits[seg].rotation, fits[seg].translation).to_lab(point)

    check_distance("femur length", carried("pelvis", hjc), carried("femur", kjc_f),
                  f"HJC ({methods['hip_centre']})–KJC ({methods['knee_centre']})", st)
    check_distance("tibia length", carried("tibia", kjc_t), carried("tibia", ajc_t),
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
