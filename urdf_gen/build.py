"""Build a subject's :class:`ModelSpec` from the generic source model (docs/contract.md §3–4).

The source ("donor") model is given, not read: :func:`hkf.modeldata.load_donor_model`
loads it from ``models/``. urdf_gen imports nothing of hkf but its leaf modules
:mod:`hkf.errors`, :mod:`hkf.frames` and :mod:`hkf.coordinates`.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from ..coordinates import BODY_LINKS, FLEXION_SIGN, JOINT_CENTRE_COORDINATES, JOINT_ROTATIONS, JOINT_SEGMENTS
from .geometry import segment_frames, to_body, zxy_angles
from .inertia import de_leva_inertia
from .scaling import anthropometric_scale_factors, fit_segments
from .spec import ModelSpec, MuscleGeometry, PatellaSpec, WrapCylinder
from .subject import Subject

log = logging.getLogger(__name__)

JOINT_CENTRES = ("hip_joint_centre", "knee_joint_centre", "ankle_joint_centre")


def _distance_to_line(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    u = (b - a) / np.linalg.norm(b - a)
    d = p - a
    return float(np.linalg.norm(d - (d @ u) * u))


def _wrap_cylinders(sources, segment_body: dict, landmarks: dict, scale_factors: dict,
                    element_names: list) -> list[WrapCylinder]:
    """The wrap cylinders of ``wrap_surfaces.csv`` in the subject's body frames.

    Centre and axis follow the scaled (or the subject's own) landmarks; the
    radius scales like the cross-section perpendicular to the axis: with the
    body's axis scale factors S and the unit axis a, by √(det S · |S⁻¹a|)
    (√(s_x s_y) for an axis along z, s for a uniform scale).
    """
    out = []
    for src in sources:
        body = segment_body[src.segment]
        axis = landmarks[src.axis_to][1] - landmarks[src.axis_from][1]
        axis = axis / np.linalg.norm(axis)
        s = np.asarray(scale_factors[body], float)
        elements = [i for i, n in enumerate(element_names) if any(n.startswith(m) for m in src.muscles)]
        unmatched = [m for m in src.muscles if not any(n.startswith(m) for n in element_names)]
        if unmatched:
            raise ValueError(f"wrap surface '{src.name}': no muscle element named {unmatched}")
        out.append(WrapCylinder(
            name=src.name, body=body, centre_m=landmarks[src.centre_landmark][1], axis=axis,
            radius_m=src.radius_m * float(np.sqrt(np.prod(s) * np.linalg.norm(axis / s))),
            sense=src.sense, elements=elements,
        ))
    return out


def build_model_spec(subject: Subject, donor) -> ModelSpec:
    """Scale the generic model ``donor`` to ``subject``.

    Landmark scaling (per-segment Umeyama similarity) is used when the subject
    has landmarks, anthropometric scaling otherwise (docs/contract.md §4). The returned spec
    holds every point in the subject's body frames (m).

    Parameters
    ----------
    subject : the subject's sex, stature, mass and optional measurements.
    donor : the source model (:class:`hkf.modeldata.DonorModel`: muscles,
        landmarks, patella table, wrap surfaces, de Leva table, segment codes),
        points in the cadaver frame, m.

    Raises
    ------
    hkf.urdf_gen.subject.SubjectError
        For a landmark set missing what the landmark method needs.
    """
    muscles, source, patella, wrap_sources = donor.muscles, donor.landmarks, donor.patella, donor.wrap_surfaces
    segment_body = donor.segment_names
    replaced = {  # (partition, via index) taken over by a wrap surface
        (muscles.partition_names.index(part), k)
        for part, first, last in (w.replaces_vias for w in wrap_sources if w.replaces_vias)
        for k in range(first - 1, last)
    }
    de_leva = donor.de_leva
    src_lm = {k: p for k, (_, p) in source.items()}
    lm_body = {k: segment_body[s] for k, (s, _) in source.items()}

    if subject.landmarks:
        method = "landmarks"
        fits, residuals = fit_segments(src_lm, subject)
        scale_factors = {b: np.full(3, fits[b][0]) for b in BODY_LINKS}

        def place(body: str, p: np.ndarray) -> np.ndarray:
            s, R, t = fits["tibia" if body == "patella" else body]
            return s * (R @ p) + t

        mapped = {k: place(lm_body[k], p) for k, p in src_lm.items()}
        given = subject.landmarks
        mapped["hip_joint_centre"] = given["hip_joint_centre"]
        mapped["knee_joint_centre"] = given.get(
            "knee_joint_centre", 0.5 * (given["lateral_epicondyle"] + given["medial_epicondyle"])
        )
        mapped["ankle_joint_centre"] = given.get(
            "ankle_joint_centre", 0.5 * (given["lateral_malleolus"] + given["medial_malleolus"])
        )
        frames = segment_frames(mapped)

        def in_body(body: str, p: np.ndarray) -> np.ndarray:
            frame_body = "tibia" if body == "patella" else body
            return to_body(frames[frame_body], place(body, p))

    else:
        method = "anthropometrics"
        residuals = {}
        frames = segment_frames(src_lm)
        source_lengths = {
            "thigh_length_m": np.linalg.norm(src_lm["hip_joint_centre"] - src_lm["knee_joint_centre"]),
            "shank_length_m": np.linalg.norm(src_lm["knee_joint_centre"] - src_lm["ankle_joint_centre"]),
            "foot_length_m": np.linalg.norm(src_lm["toe"] - src_lm["heel"]),
            "pelvis_width_m": np.linalg.norm(src_lm["right_asis"] - src_lm["left_asis"]),
        }
        scale_factors = anthropometric_scale_factors(source_lengths, subject, de_leva)
        # A measured hip centre: scale the pelvis about it, not about mid-ASIS, so
        # the hip joint sits where it was measured and the pelvic attachments keep
        # their (scaled) donor position relative to it.
        shift = {body: np.zeros(3) for body in BODY_LINKS}
        if subject.hip_centre_m is not None:
            donor_hjc = scale_factors["pelvis"] * to_body(frames["pelvis"], src_lm["hip_joint_centre"])
            shift["pelvis"] = subject.hip_centre_m - donor_hjc
            log.info("pelvis scaled about the measured hip centre, %s mm from the scaled donor's",
                     np.round(1e3 * shift["pelvis"], 1))

        def in_body(body: str, p: np.ndarray) -> np.ndarray:
            frame_body = "tibia" if body == "patella" else body
            return scale_factors[frame_body] * to_body(frames[frame_body], p) + shift[frame_body]


    # Patella-segment landmarks move with knee flexion: they live in the patella table.
    landmarks = {k: (lm_body[k], in_body(lm_body[k], p)) for k, p in src_lm.items() if lm_body[k] != "patella"}
    if method == "landmarks":
        for k in JOINT_CENTRES:  # the subject's own joint centres, shared by both segments
            landmarks[k] = (lm_body[k], to_body(frames[lm_body[k]], mapped[k]))
    hjc_pelvis = in_body("pelvis", src_lm["hip_joint_centre"]) if method == "anthropometrics" else to_body(
        frames["pelvis"], mapped["hip_joint_centre"]
    )
    kjc_femur = landmarks["knee_joint_centre"][1]
    ajc_tibia = landmarks["ankle_joint_centre"][1]

    # Patella (docs/contract.md §8): distal pole on a circle of the patellar-tendon length
    # about the tuberosity, at the table's tendon angles; the patella-segment
    # attachments of Appendix A are re-expressed in the patella frame at 0°.
    tuberosity = landmarks["tibial_tuberosity"][1]
    pole0 = in_body("patella", src_lm["distal_patella"])
    planar = np.hypot(*(pole0 - tuberosity)[:2])
    alpha = patella.tendon_angle_rad
    distal = np.array([
        pole0 if i == 0 else [tuberosity[0] - planar * np.sin(a), tuberosity[1] + planar * np.cos(a), pole0[2]]
        for i, a in enumerate(alpha)
    ])
    patella_spec = PatellaSpec(
        knee_flexion_rad=patella.knee_flexion_rad,
        distal_m=distal,
        tilt_rad=patella.tilt_rad,
        tuberosity_m=tuberosity,
    )

    paths = []
    for i in range(muscles.n_elements):
        pid = muscles.partition_of_element[i]
        pts = [(muscles.origin_segment[i], muscles.origin_m[i])]
        pts += [v for k, v in enumerate(muscles.via_points[pid]) if (pid, k) not in replaced]
        pts.append((muscles.insertion_segment[i], muscles.insertion_m[i]))
        path = []
        for code, p in pts:
            body = segment_body[int(code)]
            q = in_body(body, p)
            if body == "patella":
                q = q - distal[0]
            path.append((body, q))
        paths.append(path)
    wraps = np.array([p[-1][0] == "patella" for p in paths])
    pcsa = muscles.element_pcsa_m2
    pid = muscles.partition_of_element
    geometry = MuscleGeometry(
        names=muscles.element_names,
        partition_names=muscles.partition_names,
        muscle_names=muscles.muscle_names,
        partition_index=pid,
        muscle_index=muscles.muscle_of_element,
        paths=paths,
        wraps_femoral_sphere=wraps,
        pcsa_m2=pcsa,
        fibre_length_m=muscles.fibre_length_m[pid] * float(np.mean(scale_factors["femur"])),
        pennation_rad=muscles.pennation_rad[pid],
        tendon_pcsa_m2=muscles.tendon_pcsa_m2[pid] / muscles.elements_per_partition[pid],
    )

    ends = {
        "pelvis": (None, None),
        "thigh": (np.zeros(3), kjc_femur),
        "shank": (np.zeros(3), ajc_tibia),
        "foot": (landmarks["heel"][1], landmarks["toe"][1]),
    }
    midh = np.array([hjc_pelvis[0], hjc_pelvis[1], 0.0])  # midline is z = 0 (origin mid-ASIS)
    ends["pelvis"] = (midh, midh)
    inertias = de_leva_inertia(subject.sex, subject.mass_kg, subject.height_m, ends, de_leva)

    femur_lm = {k: landmarks[k][1] for k in ("lateral_epicondyle", "medial_epicondyle", "trochlear_groove")}
    radius = _distance_to_line(femur_lm["trochlear_groove"], femur_lm["lateral_epicondyle"], femur_lm["medial_epicondyle"])
    notes = [
        "PCSA is not scaled with the subject (the thesis kept the donor's PCSA); fibre lengths scale with the femur.",
        "Inertia: de Leva (1996) Table 4 by sex; pelvis = lower trunk (OMPH–MIDH).",
    ]
    if subject.hip_centre_m is not None:
        notes.append("Pelvis scaled about the subject's measured hip centre (hip_centre_m), "
                     "so its landmarks, e.g. the ASISs, move with it off the frame's axes.")
    # Joint angles of the measured pose (the cadaver's, or the subject's static
    # trial): Appendix F frames make e.g. tibial torsion appear as knee rotation,
    # so synthetic motions start from these off-sagittal angles, not from zero.
    reference = {}
    for joint, (prox, dist) in JOINT_SEGMENTS.items():
        z, x, y = zxy_angles(frames[prox][0].T @ frames[dist][0])
        reference.update(zip(JOINT_ROTATIONS[joint], (FLEXION_SIGN[joint] * z, x, y)))
    log.info("built %s model for %s (%s scaling)", subject.sex, subject.name, method)
    return ModelSpec(
        subject=subject,
        scaling_method=method,
        scale_factors=scale_factors,
        fit_residuals_m=residuals,
        joint_origins_m={JOINT_CENTRE_COORDINATES[joint]: centre
                         for joint, centre in (("hip", hjc_pelvis), ("knee", kjc_femur), ("ankle", ajc_tibia))},
        inertias=inertias,
        landmarks=landmarks,
        muscles=geometry,
        patella=patella_spec,
        wrap_centre_m=landmarks["wrap_sphere_centre"][1],
        wrap_radius_m=radius,
        reference_pose_rad=reference,
        notes=notes,
        wrap_cylinders=_wrap_cylinders(wrap_sources, segment_body, landmarks, scale_factors, muscles.element_names),
    )


def with_tibial_torsion(spec: ModelSpec, ankle_frame_rotation: np.ndarray) -> ModelSpec:
    """The model with the subject's tibial torsion: the ankle rotations turned by ``ankle_frame_rotation``
    and the donor tibia twisted to match.

    A model aligned at the knee (the tibia frame turned so that a static trial's knee is the donor's,
    :func:`hkf.kinematics.align_knee_to_model`) has the donor's torsion between knee and ankle,
    while the subject's malleoli, and so the ankle axes, are turned by A = ``ankle_frame_rotation``
    (3, 3; the malleolar tibia frame in the aligned one) against the donor's. Torsion is a twist of
    the shaft, so tibia points turn by the share s of A (rotation vector s·log A) with s = 0 at the
    knee centre (tibia origin) and 1 at the ankle centre, linear in height along the tibia y axis
    between them, about the point of the knee–ankle line at their height: the condyles and the
    hamstring insertions stay congruent with the femur, the malleoli and the retromalleolar via
    points follow the subject's ankle. Muscle points, tibia landmarks, the tibia wrap cylinders and
    the patellar tuberosity and pole are twisted; the foot and its attachments move with the
    ankle frame. Inertia is kept (a turn about the long axis barely changes it). Units: m, rad.
    """
    A = np.asarray(ankle_frame_rotation, float)
    if A.shape != (3, 3) or not np.allclose(A @ A.T, np.eye(3), atol=1e-9) or np.linalg.det(A) < 0:
        raise ValueError(f"ankle_frame_rotation must be a (3, 3) rotation matrix, got {A!r}")
    rotvec = Rotation.from_matrix(A).as_rotvec()
    ajc = np.asarray(spec.joint_origins_m[JOINT_CENTRE_COORDINATES["ankle"]], float)  # tibia frame, origin at the KJC

    def twist(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, float)
        s = np.clip(p[..., 1] / ajc[1], 0.0, 1.0)[..., None]
        centre = s * ajc
        return centre + Rotation.from_rotvec(s * rotvec).apply((p - centre).reshape(-1, 3)).reshape(p.shape)

    m = spec.muscles
    paths = [[(body, twist(p) if body == "tibia" else p) for body, p in path] for path in m.paths]
    landmarks = {k: (body, twist(p) if body == "tibia" else p) for k, (body, p) in spec.landmarks.items()}
    cylinders = []
    for c in spec.wrap_cylinders:
        if c.body == "tibia":
            s = float(np.clip(c.centre_m[1] / ajc[1], 0.0, 1.0))
            c = replace(c, centre_m=twist(c.centre_m), axis=Rotation.from_rotvec(s * rotvec).apply(c.axis))
        cylinders.append(c)
    patella = replace(spec.patella, distal_m=twist(spec.patella.distal_m), tuberosity_m=twist(spec.patella.tuberosity_m))
    angle = np.degrees(np.linalg.norm(rotvec))
    notes = [n for n in spec.notes if not n.startswith("Tibial torsion:")] + [
        f"Tibial torsion: ankle frame turned {angle:.1f}° against the donor's (rotation vector "
        f"{np.round(rotvec, 4).tolist()} rad in the tibia frame), tibia points twisted along the shaft."]
    return replace(spec, muscles=replace(m, paths=paths), landmarks=landmarks, wrap_cylinders=cylinders,
                   patella=patella, ankle_frame_rotation=A, notes=notes)
