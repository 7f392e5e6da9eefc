"""Functional knee and ankle axes (SARA, hkf.kinematics.functional_axis) for marker sets without
epicondyles or malleoli: synthetic hinges with known axes, an independent nonlinear fit, virtual
landmarks, the trial-file keys, refusals, and the Grand Challenge 4 files when present."""

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares, minimize
from scipy.spatial.transform import Rotation

from hkf import io
from hkf import kinematics as K
from hkf.coordinates import ROTATIONAL_COORDINATES
from hkf.errors import HkfError
from hkf.frames import pelvis_frame

RATE = 100.0
NOISE = 1e-3  # m, standard deviation per coordinate
log = logging.getLogger(__name__)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


# A right leg in the static pose (lab = static frame, m; x anterior, y up, z right). HJC, KJC and
# AJC are collinear, so with the knee axis perpendicular to that line the Appendix F femur and
# tibia frames differ by a rotation about their common y only (the tibial torsion of the ankle axis).
PELVIS = {"R_ASIS": (0.0, 1.0, 0.125), "L_ASIS": (0.0, 1.0, -0.125), "R_PSIS": (-0.16, 1.03, 0.045),
          "L_PSIS": (-0.16, 1.03, -0.045), "SACR": (-0.18, 1.05, 0.0)}
_pelvis = pelvis_frame(*(np.array(PELVIS[k], float)[None] for k in ("R_ASIS", "L_ASIS")),
                         np.mean([PELVIS["R_PSIS"], PELVIS["L_PSIS"]], axis=0)[None])
_depth = -_pelvis.to_body(np.mean([PELVIS["R_PSIS"], PELVIS["L_PSIS"]], axis=0)[None])[0, 0]
HJC = _pelvis.to_lab(K.harrington_hjc(0.25, _depth))[0]  # where calibrate's default regression puts it
DOWN = -_pelvis.rotation[0, :, 1]
KJC, AJC = HJC + 0.40 * DOWN, HJC + 0.80 * DOWN
KNEE_AXIS = unit(np.cross(DOWN, Rotation.from_rotvec(0.09 * DOWN).apply(_pelvis.rotation[0, :, 0])))  # right, ⟂ DOWN
ANKLE_AXIS = unit(Rotation.from_rotvec(-0.35 * DOWN).apply(KNEE_AXIS) + 0.15 * DOWN)  # external, lateral end down
ANTERIOR = unit(np.cross(KNEE_AXIS, DOWN))
# the heel–toe line: perpendicular to the ankle axis and to its offset from the AJC, so the axis'
# point nearest it is the AJC
FOOT_LONG = unit(ANTERIOR - (ANTERIOR @ ANKLE_AXIS) * ANKLE_AXIS)
FOOT_DOWN = unit(np.cross(FOOT_LONG, ANKLE_AXIS))
FOOT_DOWN *= np.sign(FOOT_DOWN @ DOWN)
MARKERS = {
    "pelvis": PELVIS,
    "femur": {"TH1": HJC + (0.06, -0.15, 0.08), "TH2": HJC + (0.02, -0.25, 0.12), "TH3": HJC + (0.07, -0.30, 0.03)},
    "tibia": {"SH1": KJC + (0.06, -0.10, 0.07), "SH2": KJC + (0.02, -0.22, 0.10), "SH3": KJC + (0.07, -0.17, 0.0),
              "PAT": KJC + 0.05 * ANTERIOR},  # the patella: its projection on the knee axis is the KJC
    "foot": {"HEEL": AJC + 0.05 * FOOT_DOWN - 0.07 * FOOT_LONG, "TOE": AJC + 0.05 * FOOT_DOWN + 0.16 * FOOT_LONG,
             "FT1": AJC + (0.05, -0.02, 0.05), "FT2": AJC + (0.08, -0.04, -0.03)},
}
MARKERSET = K.MarkerSet(
    name="hinge", femur_lateral="lat_epicondyle", source="test",
    landmarks={"r_asis": ("R_ASIS",), "l_asis": ("L_ASIS",), "mid_psis": ("R_PSIS", "L_PSIS"), "patella": ("PAT",),
               "heel": ("HEEL",), "toe": ("TOE",)},
    clusters={"pelvis": ("R_ASIS", "L_ASIS", "R_PSIS", "L_PSIS", "SACR"), "femur": ("TH1", "TH2", "TH3"),
              "tibia": ("SH1", "SH2", "SH3"), "foot": ("HEEL", "TOE", "FT1", "FT2")},
)


def about(point, rotation):
    """4x4 transforms (F, 4, 4): rotation ``rotation`` (F, 3, 3) about ``point``."""
    g = np.tile(np.eye(4), (len(rotation), 1, 1))
    g[:, :3, :3] = rotation
    g[:, :3, 3] = point - rotation @ point
    return g


def motion(n, knee_deg=(5, 65), ankle_deg=(-15, 15)):
    """Knee and ankle hinge angles (rad) and segment transforms (F, 4, 4) from the static pose."""
    t = np.arange(n)[:, None] / RATE
    wave = lambda f, phase=0.0: np.sin(2 * np.pi * f * t + phase)[:, 0]
    pelvis = about(np.zeros(3), Rotation.from_rotvec(0.05 * np.column_stack([wave(0.4), wave(0.3, 1), wave(0.5, 2)])
                                                      + [0, 0.3, 0]).as_matrix())
    pelvis[:, :3, 3] += np.column_stack([0.8 * t[:, 0], 0.02 * wave(0.9), 0.03 * wave(0.45)])
    hip = Rotation.from_rotvec(np.column_stack([0.08 * wave(0.45, 1), 0.1 * wave(0.6), 0.45 * wave(0.5)])).as_matrix()
    flexion = np.radians(np.mean(knee_deg) + 0.5 * np.ptp(knee_deg) * wave(0.8, 0.3))
    dorsi = np.radians(np.mean(ankle_deg) + 0.5 * np.ptp(ankle_deg) * wave(0.7, 1.1))
    femur = pelvis @ about(HJC, hip)
    tibia = femur @ about(KJC, Rotation.from_rotvec(-flexion[:, None] * KNEE_AXIS).as_matrix())  # flexion: about -z
    foot = tibia @ about(AJC, Rotation.from_rotvec(dorsi[:, None] * ANKLE_AXIS).as_matrix())
    return flexion, dorsi, {"pelvis": pelvis, "femur": femur, "tibia": tibia, "foot": foot}


def trial(transforms, rng, source, labels=None):
    """Noisy MarkerData of MARKERS moved by per-segment transforms."""
    names, xyz = [], []
    for seg, markers in MARKERS.items():
        for lab, p in markers.items():
            if labels is None or lab in labels:
                names.append(lab)
                xyz.append(transforms[seg][:, :3, :3] @ np.asarray(p, float) + transforms[seg][:, :3, 3])
    xyz = np.stack(xyz, axis=1) + rng.normal(scale=NOISE, size=(len(xyz[0]), len(names), 3))
    return io.MarkerData(np.arange(len(xyz)) / RATE, tuple(names), xyz, RATE, "m", source, "m")


@pytest.fixture(scope="module")
def hinge():
    rng = np.random.default_rng(5)
    still = {seg: np.tile(np.eye(4), (20, 1, 1)) for seg in MARKERS}
    flexion, dorsi, moving = motion(600)
    return trial(still, rng, "static"), trial(moving, rng, "walk"), flexion, dorsi


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(abs(unit(a) @ unit(b)), -1, 1)))


def hinge_fit(static, moving, proximal, distal, guess):
    """Independent brute-force axis: each distal marker, seen in the proximal cluster frame, moves
    on a circle about the axis (constant distance to it and constant position along it).
    Nonlinear least squares (scipy) over the axis direction (2 angles), its position (2 offsets)
    and each marker's radius and height. Returns (point on the axis, unit direction), static frame."""
    ref = np.stack([static.marker(lab).mean(axis=0) for lab in MARKERSET.clusters[proximal]])
    fit = K.rigid_fit(ref, np.stack([moving.marker(lab) for lab in MARKERSET.clusters[proximal]], axis=1))
    pts = [np.einsum("fji,fj->fi", fit.rotation, moving.marker(lab) - fit.translation)
           for lab in MARKERSET.clusters[distal] if lab not in MARKERSET.clusters[proximal]]
    e1 = unit(np.cross(guess[1], [1.0, 0.0, 0.0]))
    e2 = np.cross(guess[1], e1)

    def axis(x):
        d = Rotation.from_rotvec(x[0] * e1 + x[1] * e2).apply(guess[1])
        return guess[0] + x[2] * e1 + x[3] * e2, d

    def residuals(x):
        c, d = axis(x)
        out = []
        for i, p in enumerate(pts):
            along = (p - c) @ d
            radial = np.linalg.norm(p - c - along[:, None] * d, axis=1)
            out += [radial - x[4 + 2 * i], along - x[5 + 2 * i]]
        return np.concatenate(out)

    x0 = np.zeros(4 + 2 * len(pts))
    c0, d0 = axis(x0)
    for i, p in enumerate(pts):
        along = (p - c0) @ d0
        x0[4 + 2 * i] = np.linalg.norm(p - c0 - along[:, None] * d0, axis=1).mean()
        x0[5 + 2 * i] = along.mean()
    return axis(least_squares(residuals, x0).x)


def nearest_on_line(point, direction, target_point, target_direction=None):
    """Brute force (scipy.optimize.minimize): the point of a line nearest a point or another line."""
    def dist(x):
        q = target_point + (x[1] * target_direction if target_direction is not None else 0.0)
        return np.sum((point + x[0] * direction - q) ** 2)
    x = minimize(dist, np.zeros(2), method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14}).x
    return point + x[0] * direction


# ------------------------------------------------------------------ SARA and the centre rules


def test_sara_recovers_a_known_knee_axis_and_the_patella_rule_its_centre(hinge):
    """Pure hinge, 1 mm noise, 5–65° of flexion while the thigh also moves: the SARA axis is
    within 1° of the true one and of an independent nonlinear circle fit, and the centre (the
    axis point nearest the patella marker) within 2 mm of the true KJC."""
    static, walk, _, _ = hinge
    knee = K.functional_axis(walk, static, MARKERSET, "knee")
    brute = hinge_fit(static, walk, "femur", "tibia", (KJC + (0.03, 0.02, -0.02), unit(KNEE_AXIS + (0.1, 0.05, 0))))
    err_true, err_brute = angle_deg(knee.axis_proximal, KNEE_AXIS), angle_deg(knee.axis_proximal, brute[1])
    centre_err = np.linalg.norm(knee.proximal_local - KJC)
    brute_centre = nearest_on_line(*brute, static.marker("PAT").mean(axis=0))
    log.info("knee SARA: axis %.2f° from true, %.2f° from the nonlinear fit; centre %.2f mm from true, "
             "%.2f mm from the nonlinear fit's", err_true, err_brute, 1e3 * centre_err,
             1e3 * np.linalg.norm(knee.proximal_local - brute_centre))
    assert err_true < 1.0 and err_brute < 1.0 and angle_deg(brute[1], KNEE_AXIS) < 1.0
    assert centre_err < 2e-3 and np.linalg.norm(knee.distal_local - KJC) < 2e-3
    assert np.linalg.norm(knee.proximal_local - brute_centre) < 2e-3
    assert knee.axis_proximal @ KNEE_AXIS > 0  # oriented to the subject's right
    assert knee.width == K.DEFAULT_WIDTH["knee"] and "SARA" in knee.method and "patella" in knee.method
    assert knee.rms_residual < 3e-3


@pytest.mark.slow
def test_sara_ankle_axis_and_the_heel_toe_rule(hinge):
    """Ankle hinge, externally rotated and tilted (lateral end down), ±15°: axis within 1.5° of
    the true one and of the nonlinear fit; centre within 3 mm of the true axis' point nearest the
    heel–toe line (found by brute force)."""
    static, walk, _, _ = hinge
    ankle = K.functional_axis(walk, static, MARKERSET, "ankle", width=0.065)
    brute = hinge_fit(static, walk, "tibia", "foot", (AJC + (0.02, 0.01, 0.02), unit(ANKLE_AXIS + (0.1, 0, 0.05))))
    heel, toe = static.marker("HEEL").mean(axis=0), static.marker("TOE").mean(axis=0)
    true_centre = nearest_on_line(AJC, ANKLE_AXIS, heel, toe - heel)
    err_true, err_brute = angle_deg(ankle.axis_proximal, ANKLE_AXIS), angle_deg(ankle.axis_proximal, brute[1])
    centre_err = np.linalg.norm(ankle.proximal_local - true_centre)
    log.info("ankle SARA: axis %.2f° from true, %.2f° from the nonlinear fit; centre %.2f mm from true",
             err_true, err_brute, 1e3 * centre_err)
    assert err_true < 1.5 and err_brute < 1.5
    assert centre_err < 3e-3 and np.linalg.norm(ankle.distal_local - true_centre) < 3e-3
    assert ankle.width == 0.065 and "heel–toe" in ankle.method


def test_sara_refuses_segments_that_do_not_rotate(hinge):
    static, _, _, _ = hinge
    with pytest.raises(ValueError, match="do not rotate"):
        K.functional_axis(static, static, MARKERSET, "knee", cutoff=None)
    with pytest.raises(ValueError, match="centre rule"):
        K.functional_axis(static, static, MARKERSET, "knee", centre="score")
    with pytest.raises(ValueError, match="width 88.0 m"):
        K.functional_axis(static, static, MARKERSET, "knee", width=88)


# ------------------------------------------------------------ virtual landmarks, frames, q


def test_virtual_landmarks_give_the_appendix_f_frames_and_the_hinge_angles(hinge):
    """Virtual epicondyles and malleoli at the centre ± width/2 on the axes, carried by the
    femur and tibia clusters: the femur frame's z is the knee axis, so knee flexion is the
    hinge angle (0.4° RMS, 1.5° at most, with 1 mm marker noise), with no adduction, and the knee rotation the constant tibial
    torsion of the ankle axis."""
    static, walk, flexion, _ = hinge
    knee = K.functional_axis(walk, static, MARKERSET, "knee")
    ankle = K.functional_axis(walk, static, MARKERSET, "ankle")
    cal = K.calibrate_static(static, MARKERSET, knee=knee, ankle=ankle)
    femur, tibia = cal.points["femur"], cal.points["tibia"]
    np.testing.assert_allclose(femur["lat_epicondyle"] - femur["med_epicondyle"], K.DEFAULT_WIDTH["knee"]
                               * knee.axis_proximal, atol=1e-12)
    np.testing.assert_allclose(tibia["lat_malleolus"] - tibia["med_malleolus"], K.DEFAULT_WIDTH["ankle"]
                               * ankle.axis_proximal, atol=1e-12)
    np.testing.assert_allclose(cal.points["foot"]["ajc"], ankle.distal_local)
    assert cal.methods["knee_centre"] == knee.method and cal.methods["ankle_centre"] == ankle.method
    assert cal.methods["virtual_landmarks"].startswith("lat_epicondyle, med_epicondyle, lat_malleolus, med_malleolus")
    assert "virtual" in cal.methods["femur_lateral"]
    poses = K.segment_poses(walk, cal)
    assert "lat_epicondyle" in poses.methods["reconstructed"] and "lat_malleolus" in poses.methods["reconstructed"]
    angles = np.degrees(K.joint_angles(poses))[20:-20]  # away from the filter's ends
    names = list(ROTATIONAL_COORDINATES)
    tibia_z = unit(ANKLE_AXIS - (ANKLE_AXIS @ DOWN) * DOWN)  # D = Rz(-flexion) Ry(torsion)
    torsion = np.degrees(np.arctan2(np.cross(KNEE_AXIS, tibia_z) @ -DOWN, KNEE_AXIS @ tibia_z))
    err = angles[:, names.index("knee_flexion")] - np.degrees(flexion[20:-20])
    log.info("knee flexion from virtual landmarks: RMS error %.2f°, max %.2f°; knee rotation %.1f° (torsion %.1f°)",
             np.sqrt(np.mean(err**2)), np.abs(err).max(), angles[:, names.index("knee_rotation")].mean(), torsion)
    assert np.sqrt(np.mean(err**2)) < 0.4 and np.abs(err).max() < 1.5  # 1 mm noise, 6 Hz filter: 0.24°, 0.76°
    assert np.abs(angles[:, names.index("knee_adduction")]).max() < 1.5
    np.testing.assert_allclose(angles[:, names.index("knee_rotation")], torsion, atol=1.5)


# ------------------------------------------------------------------------------- refusals


def test_without_epicondyles_or_a_functional_option_the_error_names_markers_and_the_option(hinge):
    """One line naming what is missing and pointing at knee = { axis = "sara", ... }."""
    static, _, _, _ = hinge
    with pytest.raises(K.MarkerSetError) as err:  # the set has no epicondyle or malleolus landmarks
        K.calibrate_static(static, MARKERSET)
    msg = str(err.value)
    assert "\n" not in msg
    for name in ("'lat_epicondyle'", "'med_epicondyle'", "'lat_malleolus'", "'med_malleolus'",
                 'knee = { axis = "sara"', 'ankle = { axis = "sara"'):
        assert name in msg
    # a set that names epicondyle and malleolus markers the file does not have
    named = dataclasses.replace(MARKERSET, landmarks={**MARKERSET.landmarks, "lat_epicondyle": ("RKneeLat",),
                                                      "med_epicondyle": ("RKneeMed",),
                                                      "lat_malleolus": ("RAnkleLat",), "med_malleolus": ("RAnkleMed",)})
    with pytest.raises(K.MarkerError) as err:
        K.calibrate_static(static, named)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("static: markers not in the file")
    for name in ("['RKneeLat']", "['RKneeMed']", "['RAnkleLat']", "['RAnkleMed']", 'knee = { axis = "sara"'):
        assert name in msg
    assert isinstance(err.value, HkfError)


# ---------------------------------------------------------------------------- trial file


def test_trial_file_knee_and_ankle_axes_on_the_dynamic_trial(hinge, tmp_path):
    """[markers] knee/ankle = { axis = "sara", ... }: the model's knee follows the hinge and the
    methods reach the outputs' header (hkf_knee_centre, hkf_ankle_centre)."""
    from hkf.trial import TrialError, load_trial

    static, walk, flexion, _ = hinge
    io.write_trc(tmp_path / "static.trc", static)
    io.write_trc(tmp_path / "walk.trc", walk)
    (tmp_path / "hinge.toml").write_text(
        'name = "hinge"\nfemur_lateral = "lat_epicondyle"\n'
        + "".join(f"[{table}]\n" + "".join(f"{k} = {json.dumps(list(v))}\n" for k, v in getattr(MARKERSET, table).items())
                  for table in ("landmarks", "clusters")))
    body = ('name = "hinge"\n[subject]\nsex = "male"\nheight_m = 1.75\nmass_kg = 70.0\n'
            '[markers]\nstatic = "static.trc"\ndynamic = "walk.trc"\nmarkerset = "hinge.toml"\n')
    (tmp_path / "trial.toml").write_text(body + 'knee = { axis = "sara", trial = "dynamic", centre = "patella" }\n'
                                         'ankle = { axis = "sara", trial = "walk.trc", width_m = 0.065 }\n')
    trial = load_trial(tmp_path / "trial.toml")
    methods = trial.kinematics.methods
    assert methods["knee_centre"].startswith("SARA") and "walk.trc" in methods["knee_centre"]
    assert methods["ankle_centre"].startswith("SARA") and "65.0 mm" in methods["ankle_centre"]
    header = trial.kinematics.to_series().header
    assert header["hkf_ankle_centre"] == methods["ankle_centre"]
    flex = trial.kinematics.coordinates()["knee_flexion"][20:-20]
    assert np.abs(flex - np.degrees(flexion[20:-20])).max() < 1.5
    (tmp_path / "bad.toml").write_text(body + 'ankle = { axis = "sara", centre = "patella" }\n')
    with pytest.raises(TrialError, match=r"\[markers\] ankle: .*centre rule must be one of \('heel_toe',\)"):
        load_trial(tmp_path / "bad.toml")
    (tmp_path / "none.toml").write_text(body)
    with pytest.raises(K.MarkerSetError, match='no landmark .*knee = { axis = "sara"'):
        load_trial(tmp_path / "none.toml")


# ------------------------------------------------------------ Grand Challenge 4 (optional)

GC4 = Path(__file__).resolve().parents[2] / "shared" / "data" / "gc4_jw_gait"


@pytest.mark.slow
@pytest.mark.skipif(not (GC4 / "jw_ngait_og3.c3d").is_file(), reason="Grand Challenge 4 data (../shared) absent")
def test_gc4_knee_and_ankle_axes_from_the_gait_trial():
    """Subject JW has no epicondyle or malleolus markers: the gait trial's own motion gives the
    axes, and the frames give a plausible gait (knee flexion range 55–75°, extension within 10°)."""
    static = io.read_c3d(GC4 / "jw_1legstand1.c3d", up_axis="z").markers
    static = io.MarkerData(static.time_s[:120], static.labels, static.data[:120], static.rate_hz, "m", static.source,
                           static.source_units)
    walk = io.read_c3d(GC4 / "jw_ngait_og3.c3d", up_axis="z").markers
    ms = K.load_markerset("gc4_uf")
    with pytest.raises(K.MarkerSetError, match="lat_epicondyle"):
        K.calibrate_static(static, ms)
    knee, ankle = (K.functional_axis(walk, static, ms, joint) for joint in ("knee", "ankle"))
    cal = K.calibrate_static(static, ms, knee=knee, ankle=ankle)
    assert 0.33 < cal.lengths["femur"] < 0.45 and 0.35 < cal.lengths["tibia"] < 0.47
    flexion = np.degrees(K.joint_angles(K.segment_poses(walk, cal))[:, 3])
    assert 55 < np.ptp(flexion) < 75 and -10 < flexion.min() < 10
