"""hkf.kinematics on synthetic data: filters, gaps, rigid fits, SCoRE, frames, round trip to q, v, a."""

import dataclasses
import importlib.resources
import logging

import numpy as np
import pinocchio as pin
import pytest
from scipy.signal import butter, freqz
from scipy.spatial.transform import Rotation

from hkf import io
from hkf import kinematics as K
from hkf.coordinates import COORDINATES, JOINTS, KNEE_ANTERIOR_PER_RAD, ROTATIONAL_COORDINATES
from hkf.frames import cardan_zxy

RATE = 100.0
log = logging.getLogger(__name__)


# ------------------------------------------------------------ a design model


def design_model(hjc, kjc, ajc):
    """Pinocchio model with the joint structure of docs/design.md (free-flyer + 13 joints)."""
    joint = {
        ("R", (1, 0, 0)): pin.JointModelRX, ("R", (0, 1, 0)): pin.JointModelRY, ("R", (0, 0, 1)): pin.JointModelRZ,
        ("P", (1, 0, 0)): pin.JointModelPX, ("P", (0, 1, 0)): pin.JointModelPY, ("P", (0, 0, 1)): pin.JointModelPZ,
    }
    offsets = {"hip_flexion": hjc, "knee_flexion": kjc, "ankle_tx": ajc}
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0]), np.zeros(3))
    parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
    model.appendBodyToJoint(parent, pin.Inertia.FromBox(10.0, 0.15, 0.2, 0.3), pin.SE3.Identity())
    for j in JOINTS:
        name, kind, axis = j.name, "R" if j.kind == "revolute" else "P", j.axis
        jm = pin.JointModelRevoluteUnaligned(np.array(axis, float)) if axis == (0, 0, -1) else joint[kind, axis]()
        placement = pin.SE3(np.eye(3), np.asarray(offsets.get(name, np.zeros(3)), float))
        parent = model.addJoint(parent, jm, placement, name)
        if name in ("hip_rotation", "knee_anterior", "ankle_rotation"):
            model.appendBodyToJoint(parent, pin.Inertia.FromBox(5.0, 0.1, 0.4, 0.1), pin.SE3.Identity())
    return model


# Body-fixed marker positions (m) for the generic_cluster marker set; landmarks sit
# where Appendix F makes the measured frames coincide with the model's body frames.
PW, PD = 0.25, 0.16
HJC = K.harrington_hjc(PW, PD)
KJC = np.array([0.0, -0.42, 0.0])
AJC = np.array([0.0, -0.40, 0.0])
def body_markers(kjc, ajc):
    """Marker positions per body (joint name of the body frame) for the generic_cluster set."""
    kjc, ajc = np.asarray(kjc, float), np.asarray(ajc, float)
    return {
        "root_joint": {
            "R_ASIS": (0, 0, PW / 2), "L_ASIS": (0, 0, -PW / 2), "R_PSIS": (-PD, 0, 0.045),
            "L_PSIS": (-PD, 0, -0.045), "PELVIS_1": (-0.18, 0.05, 0.05), "PELVIS_2": (-0.17, 0.08, -0.06),
            "PELVIS_3": (-0.2, 0.0, 0.0), "PELVIS_4": (-0.15, 0.1, 0.02),
        },
        "hip_rotation": {
            "R_GT": (0, -0.02, 0.07), "R_LAT_EPI": kjc + (0, 0, 0.045), "R_MED_EPI": kjc - (0, 0, 0.045),
            "R_THIGH_1": (0.02, -0.2, 0.08), "R_THIGH_2": (0.05, -0.25, 0.06), "R_THIGH_3": (0.0, -0.3, 0.09),
            "R_THIGH_4": (0.04, -0.15, 0.07),
        },
        "knee_anterior": {
            "R_LAT_MAL": ajc + (0, 0, 0.035), "R_MED_MAL": ajc - (0, 0, 0.035),
            "R_SHANK_1": (0.03, -0.1, 0.05), "R_SHANK_2": (0.05, -0.2, 0.02), "R_SHANK_3": (0.02, -0.15, 0.06),
            "R_SHANK_4": (0.04, -0.25, 0.05),
        },
        "ankle_rotation": {
            "R_HEEL": (-0.05, -0.04, 0), "R_TOE": (0.15, -0.04, 0),
            "R_FOOT_1": (0.0, -0.02, 0.04), "R_FOOT_2": (0.08, -0.03, 0.04), "R_FOOT_3": (0.08, -0.02, -0.03),
            "R_FOOT_4": (-0.04, -0.03, 0.03),
        },
    }


BODY_MARKERS = body_markers(KJC, AJC)
STATIC_ONLY = ("R_ASIS", "L_ASIS", "R_PSIS", "L_PSIS", "R_GT", "R_LAT_EPI", "R_MED_EPI", "R_LAT_MAL", "R_MED_MAL",
               "R_HEEL", "R_TOE")


def markers_on_model(model, q, labels=None, source="synthetic", markers=BODY_MARKERS):
    """MarkerData of body-fixed markers for configurations q (F, nq)."""
    data = model.createData()
    labels = [lab for body in markers.values() for lab in body] if labels is None else list(labels)
    xyz = np.empty((len(q), len(labels), 3))
    for k, qk in enumerate(q):
        pin.forwardKinematics(model, data, qk)
        for body, points in markers.items():
            placement = data.oMi[model.getJointId(body)]
            for lab, local in points.items():
                if lab in labels:
                    xyz[k, labels.index(lab)] = placement.act(np.asarray(local, float))
    return io.MarkerData(np.arange(len(q)) / RATE, tuple(labels), xyz, RATE, "m", source, "m")


def smooth_trajectory(model, n, rng):
    """q (n, nq): smooth random motion of pelvis and joints, knee_anterior by the rollback law."""
    t = np.arange(n)[:, None] / RATE
    def wave(m, amp):
        return amp * np.sin(2 * np.pi * rng.uniform(0.3, 1.2, m) * t + rng.uniform(0, 2 * np.pi, m))
    q = np.zeros((n, model.nq))
    q[:, :3] = np.array([0.5, 0.95, 0.1]) + wave(3, 0.1)
    q[:, 3:7] = Rotation.from_rotvec(np.array([0.1, 0.8, -0.1]) + wave(3, 0.4)).as_quat()
    lo = np.radians([-20, -20, -30, 5, -8, -20, 0, 0, 0, -30, -15, -20])
    hi = np.radians([100, 20, 30, 150, 8, 20, 0, 0, 0, 30, 15, 20])
    rot = [i for i, n_ in enumerate(COORDINATES) if n_ != "knee_anterior"]
    q[:, [7 + i for i in rot]] = (lo + hi) / 2 + wave(12, (hi - lo) / 2)
    q[:, 7 + 7:7 + 10] = wave(3, 0.01)  # ankle translations, m
    q[:, 7 + 6] = KNEE_ANTERIOR_PER_RAD * q[:, 7 + 3]
    return q


def static_configuration(model):
    """Standing pose of the static trial: pelvis placed and turned, every joint at 0."""
    q = pin.neutral(model)
    q[:3] = [0.3, 0.95, -0.2]
    q[3:7] = Rotation.from_rotvec([0.05, 0.4, 0.02]).as_quat()
    return q


def static_and_dynamic(model, markers, n=150, seed=3):
    """Static trial (20 frames) and a dynamic trial without the STATIC_ONLY markers."""
    q_static = np.tile(static_configuration(model), (20, 1))
    static = markers_on_model(model, q_static, source="static", markers=markers)
    q = smooth_trajectory(model, n, np.random.default_rng(seed))
    dynamic_labels = [lab for body in markers.values() for lab in body if lab not in STATIC_ONLY]
    return static, markers_on_model(model, q, dynamic_labels, source="dynamic", markers=markers), q


@pytest.fixture(scope="module")
def synthetic():
    model = design_model(HJC, KJC, AJC)
    static, dynamic, q = static_and_dynamic(model, BODY_MARKERS)
    return model, K.load_markerset("generic_cluster"), static, dynamic, q


def test_knee_alignment_turns_the_tibia_once_to_the_model_reference(synthetic):
    """align_knee_to_model: one constant rotation of the tibia frame, after which the static trial's
    knee adduction and rotation are the model's reference ones and its flexion is unchanged; the
    femur→foot rotation (what the markers fix) is untouched, so the ankle takes up the turn."""
    model, ms, static, dynamic, _ = synthetic
    cal = K.calibrate_static(static, ms)
    measured_static = K.segment_poses(static, cal, cutoff=None)
    measured = K.segment_poses(dynamic, cal, cutoff=None)
    reference = {"knee_adduction": np.radians(-1.8), "knee_rotation": np.radians(-27.9)}
    aligned = K.align_knee_to_model(measured, measured_static, reference)
    aligned_static = K.align_knee_to_model(measured_static, measured_static, reference)
    turn = np.einsum("fji,fjk->fik", measured.tibia.rotation, aligned.tibia.rotation)
    np.testing.assert_allclose(turn, np.broadcast_to(turn[0], turn.shape), atol=1e-12)  # one rotation for the trial
    np.testing.assert_allclose(turn[0] @ turn[0].T, np.eye(3), atol=1e-12)
    before, after = K.joint_angles(measured_static), K.joint_angles(aligned_static)
    knee = [ROTATIONAL_COORDINATES.index(n) for n in ("knee_flexion", "knee_adduction", "knee_rotation")]
    np.testing.assert_allclose(after[:, knee[1]], reference["knee_adduction"], atol=1e-9)
    np.testing.assert_allclose(after[:, knee[2]], reference["knee_rotation"], atol=1e-9)
    np.testing.assert_allclose(after[:, knee[0]], before[:, knee[0]], atol=1e-9)
    femur_to_foot = lambda p: np.einsum("fji,fjk->fik", p.femur.rotation, p.foot.rotation)
    np.testing.assert_allclose(femur_to_foot(aligned), femur_to_foot(measured), atol=1e-12)
    assert "rotation -0.0 → -27.9°" in aligned.methods["knee_alignment"]


# ------------------------------------------------------------------ filters


def test_butterworth_gain_phase_and_effective_cutoff():
    t = np.arange(0, 20, 1 / RATE)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    for freq, gain in ((6.0, 0.5), (1.5, None)):
        out = K.butterworth(np.sin(2 * np.pi * freq * t), RATE)
        # project the steady part on sin/cos: the in-phase part is the gain, the quadrature part the lag
        s, c = np.sin(2 * np.pi * freq * t[mid]), np.cos(2 * np.pi * freq * t[mid])
        in_phase, quad = 2 * np.mean(out[mid] * s), 2 * np.mean(out[mid] * c)
        if gain is not None:
            assert in_phase == pytest.approx(gain, abs=1e-3)  # |H(fc)|² = 1/2: -6 dB at the design cutoff
        assert abs(quad) < 1e-4  # zero phase lag
    np.testing.assert_allclose(K.butterworth(np.full(200, 3.0), RATE), 3.0)  # DC gain 1
    b, a = butter(2, 6.0, fs=RATE)
    fe = K.effective_cutoff(6.0, RATE)
    _, h = freqz(b, a, worN=[fe], fs=RATE)
    assert abs(h[0]) ** 2 == pytest.approx(1 / np.sqrt(2), rel=1e-9)
    assert 4.8 < fe < 4.9 and 4.8 < K.effective_cutoff(6.0, 60.0) < 4.9
    with pytest.raises(ValueError, match="fill gaps first"):
        K.butterworth(np.r_[np.zeros(50), np.nan], RATE)


# --------------------------------------------------------------------- gaps


def _trial(n=100):
    t = np.arange(n) / RATE
    xyz = np.stack([np.sin(t), np.cos(t), t], axis=1)
    return io.MarkerData(t, ("M1", "M2"), np.stack([xyz, 2 * xyz], axis=1), RATE, "m", "gaps.trc", "m")


def test_fill_gaps_short_filled_long_refused():
    trial = _trial()
    holed = trial.data.copy()
    holed[40:46, 0, 1] = np.nan
    filled = K.fill_gaps(trial.replace_data(holed), max_gap=10)
    np.testing.assert_allclose(filled.data, trial.data, atol=1e-6)
    holed[60:75, 1] = np.nan
    holed[0:2, 1] = np.nan
    with pytest.raises(K.MarkerError) as err:
        K.fill_gaps(trial.replace_data(holed), max_gap=10)
    msg = str(err.value)
    assert "gaps.trc" in msg and "nothing was interpolated" in msg
    assert "M2: frames 0–1 (t = 0.000–0.010 s): 2 frames at the start" in msg
    assert "frames 60–74 (t = 0.600–0.740 s): 15 frames longer than max_gap=10" in msg
    assert "M1" not in msg  # its short gap was fine
    with pytest.raises(K.MarkerError, match=r"markers \['M3'\] are not in the file"):
        K.fill_gaps(trial, ["M3"])


# -------------------------------------------------------- rigid fit, Cardan


def test_rigid_fit_recovers_motion_and_avoids_reflections():
    rng = np.random.default_rng(0)
    ref = rng.normal(size=(4, 3)) * 0.1
    rot = Rotation.random(50, random_state=1).as_matrix()
    trans = rng.normal(size=(50, 3))
    fit = K.rigid_fit(ref, np.einsum("fij,nj->fni", rot, ref) + trans[:, None])
    np.testing.assert_allclose(fit.rotation, rot, atol=1e-12)
    np.testing.assert_allclose(fit.translation, trans, atol=1e-12)
    assert fit.rms.max() < 1e-12
    pose = K.Pose(fit.rotation, fit.translation)
    local = rng.normal(size=(50, 3))
    np.testing.assert_allclose(pose.to_body(pose.to_lab(local)), local, atol=1e-12)
    np.testing.assert_allclose(pose.to_lab(local[0]), np.einsum("fij,j->fi", rot, local[0]) + trans, atol=1e-12)
    mirrored = K.rigid_fit(ref, (ref * [1, 1, -1])[None])  # best proper rotation, not the reflection
    np.testing.assert_allclose(np.linalg.det(mirrored.rotation), 1.0)
    assert mirrored.rms[0] > 1e-3


def test_cardan_zxy_inverts_rz_rx_ry():
    rng = np.random.default_rng(1)
    ang = rng.uniform([-3, -1.5, -3], [3, 1.5, 3], size=(200, 3))  # θz, θx, θy
    d = Rotation.from_euler("ZXY", ang).as_matrix()  # intrinsic Z-X-Y = Rz Rx Ry
    np.testing.assert_allclose(cardan_zxy(d), ang, atol=1e-12)


def test_hip_regressions_state_their_coefficients():
    np.testing.assert_allclose(K.harrington_hjc(0.25, 0.16), [-0.0483, -0.0859, 0.0898], atol=1e-12)
    np.testing.assert_allclose(K.bell_hjc(0.25), [-0.0475, -0.075, 0.09], atol=1e-12)


# -------------------------------------------------------------------- SCoRE


def test_score_star_arc_recovers_hip_centre_within_1mm():
    """Camomilla et al. (2006) star-arc: 8 planar arcs then circumduction, 1 mm marker noise."""
    rng = np.random.default_rng(7)
    ms = K.load_markerset("generic_cluster")
    pelvis_local = np.array([BODY_MARKERS["root_joint"][lab] for lab in ms.clusters["pelvis"]], float)
    femur_local = np.array([BODY_MARKERS["hip_rotation"][lab] for lab in ms.clusters["femur"]], float)
    arcs = [np.sin(np.pi * np.linspace(0, 1, 200))[:, None] * np.radians(30) * [np.cos(p), 0, np.sin(p)]
            for p in np.arange(8) * np.pi / 4]
    phase = np.linspace(0, 2 * np.pi, 400)[:, None]
    rotvec = np.concatenate(arcs + [np.radians(25) * np.hstack([np.cos(phase), 0 * phase, np.sin(phase)])])
    n = len(rotvec)
    t = np.arange(n)[:, None] / RATE
    r_p = Rotation.from_rotvec(0.05 * np.sin(0.5 * t) * [1, 1, 0] + [0, 0.3, 0]).as_matrix()
    o_p = np.array([0.2, 0.95, 0.0]) + 0.02 * np.sin(0.7 * t) * [1, 0.5, 1]
    r_f = r_p @ Rotation.from_rotvec(rotvec).as_matrix()
    hjc_lab = o_p + r_p @ HJC

    def trial(rp, op, rf, of, source):
        xyz = np.concatenate([np.einsum("fij,nj->fni", rp, pelvis_local) + op[:, None],
                              np.einsum("fij,nj->fni", rf, femur_local) + of[:, None]], axis=1)
        xyz += rng.normal(scale=1e-3, size=xyz.shape)
        return io.MarkerData(np.arange(len(rp)) / RATE, ms.clusters["pelvis"] + ms.clusters["femur"],
                             xyz, RATE, "m", source, "m")

    still = np.zeros(200, dtype=int)  # a 2 s static trial in the first pose
    static = trial(r_p[still], o_p[still], r_p[still], hjc_lab[still], "static")
    functional = trial(r_p, o_p, r_f, hjc_lab, "star_arc")
    centre = K.functional_joint_centre(functional, static, ms, "hip")
    # cluster frames are the static lab frame: both estimates should sit on the static HJC
    assert np.linalg.norm(centre.proximal_local - hjc_lab[0]) < 1e-3
    assert np.linalg.norm(centre.distal_local - hjc_lab[0]) < 1e-3
    assert "SCoRE" in centre.method and centre.rms_residual < 3e-3


def test_knee_score_on_a_flexion_trial_is_placed_on_the_axis_at_the_epicondyles(synthetic, tmp_path):
    """A pure flexion-extension trial (the thesis' knee trial) fixes SCoRE's axis but not
    where along it the centre is; with 1 mm noise the least-squares point wanders tens of mm."""
    design, ms, static, _, _ = synthetic
    rng = np.random.default_rng(11)
    t = np.arange(600) / RATE
    q = np.tile(static_configuration(design), (len(t), 1))
    q[:, 7 + COORDINATES.index("knee_flexion")] = np.radians(45) * (1 - np.cos(2 * np.pi * 0.5 * t))
    clusters = [lab for body in BODY_MARKERS.values() for lab in body if lab not in STATIC_ONLY]
    trial = markers_on_model(design, q, clusters, markers=BODY_MARKERS)
    trial = trial.replace_data(trial.data + rng.normal(scale=1e-3, size=trial.data.shape))
    data = design.createData()
    pin.forwardKinematics(design, data, static_configuration(design))
    true_kjc = data.oMi[design.getJointId("knee_flexion")].translation  # = the epicondyle midpoint here

    loose = K.functional_joint_centre(trial, static, ms, "knee", knee_on_epicondyles=False)
    placed = K.functional_joint_centre(trial, static, ms, "knee")
    log.info("pure-flexion knee SCoRE error: least squares %.1f mm, on the axis at the epicondyles %.2f mm",
             1e3 * np.linalg.norm(loose.proximal_local - true_kjc), 1e3 * np.linalg.norm(placed.proximal_local - true_kjc))
    assert np.linalg.norm(loose.proximal_local - true_kjc) > 0.02
    assert np.linalg.norm(placed.proximal_local - true_kjc) < 2e-3
    assert np.linalg.norm(placed.distal_local - true_kjc) < 2e-3
    assert "along the functional axis" in placed.method
    # the move is along the axis: the fit barely changes (an axis known to a few tenths of a
    # degree, followed ~80 mm, parts the two estimates by under 1 mm more)
    assert placed.rms_residual < loose.rms_residual + 1e-3

    no_epicondyles = tmp_path / "set.toml"
    text = (importlib.resources.files("hkf.models") / "markersets" / "generic_cluster.toml").read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith(("lat_epicondyle", "med_epicondyle"))]
    no_epicondyles.write_text("\n".join(lines))
    with pytest.raises(K.MarkerSetError, match="lat_epicondyle"):
        K.functional_joint_centre(trial, static, K.load_markerset(no_epicondyles), "knee")


# --------------------------------------------------------------- round trip


def test_round_trip_markers_to_coordinates(synthetic):
    model, ms, static, dynamic, q_true = synthetic
    kin = K.kinematics_from_markers(static, dynamic, ms, model, cutoff=None)
    q = kin.q
    assert q.shape == (150, 20) and kin.v.shape == kin.a.shape == (150, 19)
    np.testing.assert_allclose(q[:, :3], q_true[:, :3], atol=1e-9)
    np.testing.assert_allclose(np.abs(np.einsum("fi,fi->f", q[:, 3:7], q_true[:, 3:7])), 1.0, atol=1e-12)
    np.testing.assert_allclose(q[:, 7:], q_true[:, 7:], atol=1e-9)  # rad and m
    assert "Harrington" in kin.methods["hip_centre"] and "epicondyle" in kin.methods["knee_centre"]
    assert kin.methods["filter"] == "none" and "R_ASIS" not in kin.methods["reconstructed"]
    assert "lat_epicondyle" not in kin.methods["reconstructed"].split(", ")  # unused with a trochanter
    assert "greater_trochanter" in kin.methods["reconstructed"]
    cal = K.calibrate_static(static, ms)
    np.testing.assert_allclose(cal.joint_offsets["hip"], HJC, atol=1e-12)
    np.testing.assert_allclose(cal.joint_offsets["knee"], KJC, atol=1e-12)
    np.testing.assert_allclose(cal.joint_offsets["ankle"], AJC, atol=1e-12)
    # ready for RNEA, named views in degrees
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], kin.v[k], kin.a[k]) for k in range(0, 150, 30)])
    assert tau.shape == (5, 19) and np.isfinite(tau).all()
    named = kin.coordinates()
    np.testing.assert_allclose(named["knee_flexion"], np.degrees(q_true[:, 10]), atol=1e-7)
    np.testing.assert_allclose(named["ankle_ty"], q_true[:, 15], atol=1e-9)


def test_round_trip_on_the_hkf_model():
    """The same round trip on hkf.model's generic model, its HJC given as a known centre."""
    from hkf.model import build_model

    hkf_model = build_model()
    pm = hkf_model.pin_model
    placement = {n: pm.jointPlacements[pm.getJointId(n)].translation for n in ("knee_flexion", "ankle_tx")}
    static, dynamic, q_true = static_and_dynamic(pm, body_markers(placement["knee_flexion"], placement["ankle_tx"]))
    data = pm.createData()
    pin.forwardKinematics(pm, data, static_configuration(pm))
    hjc = data.oMi[pm.getJointId("hip_flexion")].translation.copy()
    hip = K.JointCentre("hip", "model HJC", hjc, hjc, 0.0)
    kin = K.kinematics_from_markers(static, dynamic, "generic_cluster", hkf_model, hip=hip, cutoff=None)
    np.testing.assert_allclose(kin.q[:, 7:], q_true[:, 7:], atol=1e-9)
    assert kin.methods["hip_centre"] == "model HJC"


def test_subject_model_from_the_calibration_places_its_joints_at_the_measured_centres(synthetic):
    """Calibration.subject → build_model: the model's hip, knee and ankle joints are the
    calibration's, so markers of the design model come back as its exact motion."""
    from hkf.model import build_model
    from hkf.urdf_gen.subject import Subject

    design, ms, static, dynamic, q_true = synthetic
    cal = K.calibrate_static(static, ms)
    subject = cal.subject(Subject(sex="female", height_m=1.70, mass_kg=62.0))
    assert subject.anthropometrics == pytest.approx(
        {"thigh_length_m": 0.42, "shank_length_m": 0.40, "pelvis_width_m": PW}, abs=1e-12)
    model = build_model(subject)
    pm = model.pin_model
    for joint, expected in (("hip_flexion", HJC), ("knee_flexion", KJC), ("ankle_tx", AJC)):
        np.testing.assert_allclose(pm.jointPlacements[pm.getJointId(joint)].translation, expected, atol=1e-12)
    kin = K.kinematics_from_markers(static, dynamic, ms, model, cutoff=None)
    np.testing.assert_allclose(kin.q[:, 7:], q_true[:, 7:], atol=1e-9)  # ankle translations included
    # what the subject states is kept; a landmark-scaled subject is refused
    own = cal.subject(Subject(sex="female", height_m=1.70, mass_kg=62.0, anthropometrics={"thigh_length_m": 0.40}))
    assert own.anthropometrics["thigh_length_m"] == 0.40
    with pytest.raises(ValueError, match="landmarks"):
        cal.subject(Subject(sex="male", height_m=1.8, mass_kg=80.0, landmarks={"heel": [0.0, 0.0, 0.0]}))


def write_osim(path, markers, hip, version="40000"):
    """A minimal OpenSim 4 model: pelvis markers and the hip_r location on the pelvis body (m)."""
    marker_xml = "".join(
        f'<Marker name="{name}"><socket_parent_frame>/bodyset/pelvis</socket_parent_frame>'
        f'<location>{" ".join(str(float(x)) for x in p)}</location></Marker>' for name, p in markers.items())
    path.write_text(
        f'<?xml version="1.0"?><OpenSimDocument Version="{version}"><Model name="m">'
        '<BodySet><objects><Body name="pelvis"/><Body name="femur_r"/></objects></BodySet>'
        '<JointSet><objects><CustomJoint name="hip_r"><socket_parent_frame>pelvis_offset</socket_parent_frame>'
        '<frames><PhysicalOffsetFrame name="pelvis_offset"><socket_parent>/bodyset/pelvis</socket_parent>'
        f'<translation>{" ".join(str(float(x)) for x in hip)}</translation></PhysicalOffsetFrame></frames></CustomJoint>'
        f'</objects></JointSet><MarkerSet><objects>{marker_xml}</objects></MarkerSet></Model></OpenSimDocument>')
    return path


def test_osim_hip_centre_carries_the_models_hip_into_the_static_trial(synthetic, tmp_path):
    """An OpenSim pelvis frame placed and turned differently from Appendix F's: the hip
    centre it holds comes back in the pelvis frame, and errors name what is wrong."""
    _, ms, static, _, _ = synthetic
    true_hjc = np.array([-0.072, -0.068, 0.0855])  # pelvis frame (Appendix F), m
    R0 = Rotation.from_rotvec([0.1, -0.3, 0.2]).as_matrix()  # OpenSim body frame in ours
    d0 = np.array([-0.1, 0.02, 0.0])

    def in_osim(p):
        return R0.T @ (np.asarray(p, float) - d0)

    markers = {lab: in_osim(BODY_MARKERS["root_joint"][lab]) for lab in ms.clusters["pelvis"]}
    osim = write_osim(tmp_path / "m.osim", markers, in_osim(true_hjc))
    hip = K.osim_hip_centre(osim, static, ms)
    assert "m.osim (hip_r)" in hip.method
    cal = K.calibrate_static(static, ms, hip=hip)
    np.testing.assert_allclose(cal.joint_offsets["hip"], true_hjc, atol=1e-12)
    assert cal.methods["hip_centre"] == hip.method

    missing = dict(markers)
    missing.pop("PELVIS_3")
    with pytest.raises(K.MarkerError, match="PELVIS_3"):
        K.osim_hip_centre(write_osim(tmp_path / "missing.osim", missing, in_osim(true_hjc)), static, ms)
    unscaled = {lab: 1.2 * p for lab, p in markers.items()}
    with pytest.raises(K.MarkerError, match="scaled to this static trial"):
        K.osim_hip_centre(write_osim(tmp_path / "unscaled.osim", unscaled, in_osim(true_hjc)), static, ms)
    with pytest.raises(K.MarkerError, match="no joint 'hip_l'"):
        K.osim_hip_centre(osim, static, ms, joint="hip_l")
    with pytest.raises(io.LabFileError, match="not an OpenSim 4 model"):
        K.osim_hip_centre(write_osim(tmp_path / "old.osim", markers, true_hjc, version="30000"), static, ms)


def test_tangent_derivatives_exact_for_constant_twist(synthetic):
    model = synthetic[0]
    v0 = np.random.default_rng(2).normal(size=model.nv)
    v0[12] = KNEE_ANTERIOR_PER_RAD * v0[9]
    q0 = pin.neutral(model)
    q = np.array([pin.integrate(model, q0, v0 * k / RATE) for k in range(40)])
    v, a = K.tangent_derivatives(model, q, RATE)
    np.testing.assert_allclose(v, np.tile(v0, (40, 1)), atol=1e-9)
    np.testing.assert_allclose(a, 0.0, atol=1e-6)
    # a sinusoidal joint: second-order accurate
    t = np.arange(200) / RATE
    qs = np.tile(q0, (200, 1))
    qs[:, 7] = 0.5 * np.sin(2 * np.pi * t)
    v, a = K.tangent_derivatives(model, qs, RATE)
    np.testing.assert_allclose(v[:, 6], np.pi * np.cos(2 * np.pi * t), atol=2e-2)
    np.testing.assert_allclose(a[2:-2, 6], -2 * np.pi**2 * np.sin(2 * np.pi * t[2:-2]), atol=0.3)


def test_model_structure_is_checked(synthetic):
    _, ms, static, dynamic, _ = synthetic
    poses = K.segment_poses(dynamic, K.calibrate_static(static, ms), cutoff=None)
    wrong = design_model(HJC, KJC, AJC)
    jid = wrong.getJointId("knee_flexion")
    wrong.joints[jid] = pin.JointModelRZ()  # +z instead of -z
    wrong.joints[jid].setIndexes(jid, 10, 9)
    with pytest.raises(ValueError, match="knee_flexion.*revolute"):
        K.model_coordinates(poses, wrong)


def test_coordinates_write_to_sto(synthetic, tmp_path):
    model, ms, static, dynamic, q_true = synthetic
    kin = K.kinematics_from_markers(static, dynamic, ms, model, cutoff=None)
    back = io.read_sto(io.write_sto(tmp_path / "q.sto", kin.to_series()))
    assert back.in_degrees is True and "knee_flexion" in back.labels
    np.testing.assert_allclose(back.column("hip_flexion"), np.degrees(q_true[:, 7]), atol=1e-6)


# ----------------------------------------------------------- refusals


def test_missing_cluster_marker_is_named(synthetic):
    model, ms, static, dynamic, _ = synthetic
    keep = [i for i, lab in enumerate(dynamic.labels) if lab != "R_THIGH_2"]
    short = io.MarkerData(dynamic.time_s, tuple(dynamic.labels[i] for i in keep), dynamic.data[:, keep],
                          RATE, "m", "dynamic", "m")
    with pytest.raises(K.MarkerError, match=r"dynamic: cluster markers \['R_THIGH_2'\] are not in the file"):
        K.kinematics_from_markers(static, short, ms, model)


def test_long_gap_is_refused_naming_marker_and_frames(synthetic):
    model, ms, static, dynamic, _ = synthetic
    holed = dynamic.data.copy()
    holed[30:50, dynamic.labels.index("R_SHANK_1")] = np.nan
    with pytest.raises(K.MarkerError, match=r"R_SHANK_1: frames 30–49 \(t = 0.300–0.490 s\): 20 frames longer"):
        K.kinematics_from_markers(static, dynamic.replace_data(holed), ms, model)


def test_mm_m_confusion_is_refused(synthetic):
    _, ms, static, dynamic, _ = synthetic
    in_mm = io.MarkerData(static.time_s, static.labels, 1000 * static.data, RATE, "m", "static_mm.trc", "m")
    with pytest.raises(K.MarkerError, match=r"static_mm.trc: pelvis width R_ASIS–L_ASIS is 250 m at frames "
                                            r"0–19 .*states units 'm': are they right"):
        K.calibrate_static(in_mm, ms)
    dyn_mm = io.MarkerData(dynamic.time_s, dynamic.labels, 1000 * dynamic.data, RATE, "m", "dyn_mm.trc", "m")
    with pytest.raises(K.MarkerError, match=r"dyn_mm.trc: cluster pelvis .* at frames 0–149"):
        K.segment_poses(dyn_mm, K.calibrate_static(static, ms))


def test_z_up_file_read_as_y_up_is_refused(synthetic):
    _, ms, static, _, _ = synthetic
    z_up = static.replace_data(static.data @ io.lab_rotation("z"))  # lab -> Z-up source coordinates
    with pytest.raises(K.MarkerError, match=r"pelvis superior axis points along .* is the file Y-up"):
        K.calibrate_static(z_up, ms)
    K.calibrate_static(z_up.replace_data(z_up.data @ io.lab_rotation("z").T), ms)  # converted back: accepted


def test_marker_set_lacking_a_landmark_for_the_method(synthetic):
    _, ms, static, _, _ = synthetic
    no_med = dataclasses.replace(ms, landmarks={k: v for k, v in ms.landmarks.items() if k != "med_epicondyle"})
    with pytest.raises(K.MarkerSetError, match=r"no landmark 'med_epicondyle' \(for the knee centre "
                                               r"\(epicondyle midpoint\); without such markers place the knee on a "
                                               r"functional axis"):
        K.calibrate_static(static, no_med)
    no_psis = dataclasses.replace(ms, landmarks={k: v for k, v in ms.landmarks.items() if k != "mid_psis"})
    with pytest.raises(K.MarkerSetError, match=r"'mid_psis' \(for Harrington et al. 2007"):
        K.calibrate_static(static, no_psis)


def test_marker_set_files(tmp_path):
    for name in ("gait2354", "generic_cluster"):
        ms = K.load_markerset(name)
        assert set(ms.clusters) == set(K.SEGMENTS)
    assert K.load_markerset("gait2354").femur_lateral == "lat_epicondyle"
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[landmarks]\nknee = "K"\n[clusters]\npelvis = ["a", "b", "c"]\n')
    with pytest.raises(K.MarkerSetError, match=r"bad.toml: \[landmarks\] 'knee' is not one of"):
        K.load_markerset(bad)
    with pytest.raises(FileNotFoundError, match="shipped"):
        K.load_markerset("nonexistent")


def _write_c3d_markers(path, markers, prefix=""):
    """Markers only, mm, in the file's own (here Y-up) frame, labels prefixed like Vicon's."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [markers.rate_hz]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(prefix + lab for lab in markers.labels)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, len(markers.labels), len(markers.time_s)))
    points[:3] = 1e3 * markers.data.transpose(2, 1, 0)
    c["data"]["points"] = points
    c.write(str(path))
    return path


def test_trial_file_with_functional_hip_and_knee_trials(tmp_path):
    """[markers] hip/knee = { functional = ... }: SCoRE on star-arc and knee trials named in the
    trial TOML (TRC and C3D files, the C3D labels with a Vicon-style prefix), a model from the
    calibration, and the motion recovered."""
    from hkf.cli import main
    from hkf.trial import load_trial

    design = design_model(HJC, KJC, AJC)
    static, dynamic, q_true = static_and_dynamic(design, BODY_MARKERS, n=120)
    clusters = [lab for body in BODY_MARKERS.values() for lab in body if lab not in STATIC_ONLY]

    def functional(joint_angles):
        q = np.tile(static_configuration(design), (len(joint_angles["t"]), 1))
        for name, values in joint_angles.items():
            if name != "t":
                q[:, 7 + COORDINATES.index(name)] = values
        q[:, 7 + COORDINATES.index("knee_anterior")] = 0.0  # a fixed centre for SCoRE to find
        return markers_on_model(design, q, clusters, markers=BODY_MARKERS)

    t = np.arange(400) / RATE
    hip = functional({"t": t, "hip_flexion": 0.5 * np.sin(2 * np.pi * 0.5 * t),
                      "hip_adduction": 0.3 * np.cos(2 * np.pi * 0.5 * t), "hip_rotation": 0.2 * np.sin(2 * np.pi * t)})
    knee = functional({"t": t, "knee_flexion": 0.8 + 0.7 * np.sin(2 * np.pi * 0.5 * t),
                       "knee_adduction": 0.1 * np.sin(2 * np.pi * 0.75 * t),
                       "knee_rotation": 0.25 * np.cos(2 * np.pi * 0.5 * t)})
    for name, m in (("static.trc", static), ("hip.trc", hip)):
        io.write_trc(tmp_path / name, m)
    _write_c3d_markers(tmp_path / "dynamic.c3d", dynamic, prefix="S01:")
    _write_c3d_markers(tmp_path / "knee.c3d", knee, prefix="S01:")
    (tmp_path / "trial.toml").write_text(
        'name = "functional"\n[subject]\nsex = "female"\nheight_m = 1.70\nmass_kg = 62.0\n'
        'geometry_from_static = true\n[markers]\nstatic = "static.trc"\ndynamic = "dynamic.c3d"\n'
        'markerset = "generic_cluster"\nprefix = "S01:"\nhip = { functional = "hip.trc" }\n'
        'knee = { functional = "knee.c3d" }\nknee_alignment = "none"\n'  # the round trip of the measured frames
        '[options]\ncutoff_hz = 40.0\n')
    trial = load_trial(tmp_path / "trial.toml")
    methods = trial.kinematics.methods
    assert methods["hip_centre"].startswith("SCoRE") and "hip.trc" in methods["hip_centre"]
    assert methods["knee_centre"].startswith("SCoRE") and "knee.c3d" in methods["knee_centre"]
    pm = trial.model.pin_model
    # SCoRE runs on the functional trials filtered at the trial's cutoff (40 Hz here), which
    # bends their rigid motion by a few 1e-8 m
    for joint, expected in (("hip_flexion", HJC), ("knee_flexion", KJC), ("ankle_tx", AJC)):
        np.testing.assert_allclose(pm.jointPlacements[pm.getJointId(joint)].translation, expected, atol=1e-6)
    # 40 Hz low-pass of a <1.2 Hz motion sampled at 100 Hz: the coordinates come back within
    # 0.5 mrad and 0.1 mm (measured 0.24 mrad, 0.03 mm)
    q, rotations = trial.kinematics.q[10:-10, 7:], [i for i, n in enumerate(COORDINATES) if n in ROTATIONAL_COORDINATES]
    translations = [i for i in range(13) if i not in rotations]
    np.testing.assert_allclose(q[:, rotations], q_true[10:-10, 7:][:, rotations], atol=5e-4)
    np.testing.assert_allclose(q[:, translations], q_true[10:-10, 7:][:, translations], atol=1e-4)
    assert main(["id", str(tmp_path / "trial.toml"), "-o", str(tmp_path / "out")]) == 0
    header = io.read_sto(tmp_path / "out" / "functional_no_contact_joint_loads.sto").header
    assert header["hkf_hip_centre"] == methods["hip_centre"]
