"""Subject scaling of the source geometry (thesis §5.2.2.2, docs/contract.md §4).

Two methods:

* ``"landmarks"``: per segment, the similarity (rotation, uniform scale,
  translation) that best maps the source landmarks onto the subject's
  (Umeyama 1991) maps every source point of that segment; the fit residual is
  reported per segment (thesis Table 5-2).
* ``"anthropometrics"``: per-segment scale factors along the body axes, from
  measured segment lengths where given, else from stature through de Leva's
  (1996) length/stature ratios for the subject's sex.
"""

from __future__ import annotations

import numpy as np

from .subject import Subject, SubjectError

# Landmarks each segment's similarity is fitted to (docs/contract.md §4). Joint centres
# shared by two segments are taken from the subject so joint spacing stays
# consistent after scaling.
FIT_LANDMARKS = {
    "pelvis": ("right_asis", "left_asis", "right_psis", "left_psis"),
    "femur": ("hip_joint_centre", "greater_trochanter", "lateral_epicondyle", "medial_epicondyle"),
    "tibia": ("tibial_tuberosity", "lateral_malleolus", "medial_malleolus", "knee_joint_centre"),
    "foot": ("heel", "toe", "first_metatarsal_head", "fifth_metatarsal_head"),
}
OPTIONAL_FIT_LANDMARKS = {
    "pelvis": ("pubic_symphysis",),
    "tibia": ("lateral_tibial_plateau", "medial_tibial_plateau"),
}
DONOR_HEIGHT_M = 1.74
DONOR_SEX = "male"
#: Largest RMS landmark fit residual per segment (m): 1.5× the largest of the thesis' Table 5-2
#: (21 mm, a pelvis). Landmarks of one segment that a similarity cannot map within this are refused:
#: a left/right mirror gives 79 mm (pelvis), swapped epicondyles 51 mm, malleoli 42 mm, heel and
#: toe 36 mm; swapped metatarsal heads (29 mm) stay just inside.
MAX_FIT_RESIDUAL_M = 0.030
#: Plausible range of a segment's landmark scale relative to the stature's (height / 1.74 m):
#: outside it the landmarks contradict the stated stature (a unit slip, ×10 or ×0.1, or another subject).
SCALE_RATIO_RANGE = (2.0 / 3.0, 1.5)


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Similarity (s, R, t) minimising Σ|dst − (s R src + t)|² (Umeyama 1991).

    Parameters
    ----------
    src, dst : (n, 3) corresponding points, n ≥ 3 and not collinear.
    """
    src = np.asarray(src, float)
    dst = np.asarray(dst, float)
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    U, D, Vt = np.linalg.svd(cov)
    if D[1] < 1e-12 * max(D[0], 1e-300):
        raise ValueError("similarity fit needs at least 3 non-collinear landmarks")
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    s = np.trace(np.diag(D) @ S) / (xs**2).sum() * len(src)
    t = mu_d - s * R @ mu_s
    return float(s), R, t


def fit_segments(source_lm: dict, subject: Subject) -> tuple[dict, dict]:
    """Per-segment similarities from source to subject landmarks.

    Returns
    -------
    fits : dict body → (s, R, t) mapping source (cadaver, m) to subject coordinates.
    residuals_m : dict body → RMS distance between mapped source and subject
        landmarks (m).

    Raises
    ------
    SubjectError
        Naming the segment: missing landmarks; a scale outside :data:`SCALE_RATIO_RANGE` of
        the stature's (landmarks contradicting ``height_m``); an RMS residual above
        :data:`MAX_FIT_RESIDUAL_M` (mirrored or swapped landmarks).
    """
    given = dict(subject.landmarks)
    if "knee_joint_centre" not in given and {"lateral_epicondyle", "medial_epicondyle"} <= set(given):
        given["knee_joint_centre"] = 0.5 * (given["lateral_epicondyle"] + given["medial_epicondyle"])
    fits, residuals = {}, {}
    for body, names in FIT_LANDMARKS.items():
        missing = [n for n in names if n not in given]
        if missing:
            raise SubjectError(
                f"subject '{subject.name}': landmark scaling of the {body} needs landmarks {missing} "
                f"(required: {list(names)})"
            )
        used = list(names) + [n for n in OPTIONAL_FIT_LANDMARKS.get(body, ()) if n in given]
        src = np.array([source_lm[n] for n in used])
        dst = np.array([given[n] for n in used])
        s, R, t = umeyama(src, dst)
        expected = subject.height_m / DONOR_HEIGHT_M
        lo, hi = SCALE_RATIO_RANGE
        if not lo <= s / expected <= hi:
            raise SubjectError(
                f"subject '{subject.name}': the {body} landmarks {used} are {s:.3g}× the donor's {body}, but the "
                f"stature {subject.height_m:g} m predicts {expected:.3g}× (plausible {lo * expected:.3g}–"
                f"{hi * expected:.3g}×): landmarks not in metres, swapped landmarks, or a stature that is not this subject's"
            )
        error = np.linalg.norm(src @ R.T * s + t - dst, axis=1)
        residuals[body] = float(np.sqrt(np.mean(error**2)))
        if residuals[body] > MAX_FIT_RESIDUAL_M:
            raise SubjectError(
                f"subject '{subject.name}': the {body} landmarks fit the donor's shape with {1e3 * residuals[body]:.0f} mm "
                f"RMS residual (limit {1e3 * MAX_FIT_RESIDUAL_M:.0f} mm; worst {used[int(np.argmax(error))]} "
                f"{1e3 * error.max():.0f} mm): mirrored (left/right) or swapped landmarks, or landmarks from "
                "different frames"
            )
        fits[body] = (s, R, t)
    return fits, residuals


def anthropometric_scale_factors(
    source_lengths_m: dict, subject: Subject, de_leva: dict
) -> dict[str, np.ndarray]:
    """Per-body scale factors (sx, sy, sz) along the body axes.

    Long axes (pelvis y excepted) scale to the measured length when given, else
    to de Leva's length/stature ratio for the subject's sex times stature,
    relative to the same prediction for the donor (male, 1.74 m); the other axes
    scale with stature. The pelvis z axis scales with the inter-ASIS width when
    given. ``source_lengths_m`` holds the donor's thigh, shank, foot and pelvis
    widths (m) keyed like the anthropometrics.
    """
    a = subject.anthropometrics
    s_h = subject.height_m / DONOR_HEIGHT_M

    def predicted(segment: str) -> float:
        sub = de_leva[(subject.sex, segment)]
        don = de_leva[(DONOR_SEX, segment)]
        return (sub.length_m / sub.stature_m * subject.height_m) / (don.length_m / don.stature_m * DONOR_HEIGHT_M)

    def long_axis(key: str, segment: str) -> float:
        return a[key] / source_lengths_m[key] if key in a else predicted(segment)

    pelvis_z = a["pelvis_width_m"] / source_lengths_m["pelvis_width_m"] if "pelvis_width_m" in a else s_h
    return {
        "pelvis": np.array([s_h, s_h, pelvis_z]),
        "femur": np.array([s_h, long_axis("thigh_length_m", "thigh"), s_h]),
        "tibia": np.array([s_h, long_axis("shank_length_m", "shank"), s_h]),
        "foot": np.array([long_axis("foot_length_m", "foot"), s_h, s_h]),
    }
