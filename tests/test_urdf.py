"""Subject-scaled URDFs (docs/contract.md §2, §4): loading, joints, masses, landmarks, scaling, bad input."""

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from hkf.cli import main
from hkf.coordinates import COORDINATES, KNEE_ANTERIOR_PER_RAD
from hkf.model import build_model, load_model
from hkf.modeldata import load_donor_model, load_landmarks
from hkf.urdf_gen.build import build_model_spec
from hkf.urdf_gen.subject import Subject, SubjectError

DONOR = load_donor_model()

EXPECTED_AXES = {
    "hip_flexion": (0, 0, 1), "hip_adduction": (1, 0, 0), "hip_rotation": (0, 1, 0),
    "knee_flexion": (0, 0, -1), "knee_adduction": (1, 0, 0), "knee_rotation": (0, 1, 0),
    "knee_anterior": (1, 0, 0), "ankle_tx": (1, 0, 0), "ankle_ty": (0, 1, 0), "ankle_tz": (0, 0, 1),
    "ankle_flexion": (0, 0, 1), "ankle_adduction": (1, 0, 0), "ankle_rotation": (0, 1, 0),
}
DE_LEVA_FRACTIONS = {  # de Leva (1996) Table 4: lower trunk, thigh, shank, foot
    "male": {"pelvis": 0.1117, "femur": 0.1416, "tibia": 0.0433, "foot": 0.0137},
    "female": {"pelvis": 0.1247, "femur": 0.1478, "tibia": 0.0481, "foot": 0.0129},
}


@pytest.fixture(scope="module", params=["male", "female"])
def written(request, tmp_path_factory):
    sex = request.param
    height, mass = (1.80, 82.0) if sex == "male" else (1.62, 58.0)
    path = tmp_path_factory.mktemp(sex) / f"{sex}.urdf"
    assert main(["urdf", "--sex", sex, "--height", str(height), "--mass", str(mass), "-o", str(path)]) == 0
    return sex, height, mass, path


def test_pinocchio_and_yourdfpy_load(written):
    sex, _, _, path = written
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    assert (model.nq, model.nv) == (20, 19)
    assert tuple(model.names)[2:] == COORDINATES
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    movable = [j for j in robot.robot.joints if j.type != "fixed"]
    assert [j.name for j in movable] == list(COORDINATES)
    for j in movable:
        assert tuple(np.round(j.axis).astype(int)) == EXPECTED_AXES[j.name], j.name
    assert robot.base_link == "pelvis"
    limits = {j.name: (j.limit.lower, j.limit.upper) for j in movable}
    assert np.degrees(limits["knee_flexion"]) == pytest.approx((-10, 170))
    assert np.degrees(limits["hip_flexion"]) == pytest.approx((-30, 150))


def test_masses_are_de_leva_fractions(written):
    sex, _, mass, path = written
    m = load_model(path)
    pm = m.pin_model
    body_mass = {b: pm.inertias[m.body_joint_ids[b]].mass for b in m.body_joint_ids}
    for body, frac in DE_LEVA_FRACTIONS[sex].items():
        assert body_mass[body] == pytest.approx(frac * mass, rel=1e-9), body
    assert sum(i.mass for i in pm.inertias) == pytest.approx(sum(DE_LEVA_FRACTIONS[sex].values()) * mass)


def test_gravity_is_minus_y(written):
    m = load_model(written[3])
    assert np.allclose(m.pin_model.gravity.linear, [0, -9.81, 0])


def _fk(m, q):
    d = m.pin_model.createData()
    pin.framesForwardKinematics(m.pin_model, d, q)
    return d


def test_knee_flexion_moves_ankle_posteriorly_and_translation_follows(written):
    m = load_model(written[3])
    q0 = m.neutral_q()
    q1 = m.q_from_coordinates({"knee_flexion": 1.0})
    assert q1[m.q_index["knee_anterior"]] == pytest.approx(0.03 * 1.0 / np.pi)
    femur = m.body_frame_ids["femur"]
    ankle = lambda d: d.oMf[femur].actInv(d.oMf[m.body_frame_ids["foot"]]).translation
    a0, a1 = ankle(_fk(m, q0)), ankle(_fk(m, q1))
    assert a1[0] < a0[0] - 0.2  # posterior by ~L·sin(1 rad)
    q2 = m.q_from_coordinates({"knee_flexion": np.array([0.0, np.pi / 2, np.pi])})
    assert q2[:, m.q_index["knee_anterior"]] == pytest.approx([0.0, 0.015, 0.03])
    # The tibia moves anterior relative to the femur along its own x axis (femoral rollback).
    d = _fk(m, m.q_from_coordinates({"knee_flexion": 0.0}))
    d_t = _fk(m, m.q_from_coordinates({"knee_flexion": 0.5}, ))
    qn = m.q_from_coordinates({"knee_flexion": 0.5}, knee_translation_from_flexion=False)
    d_n = _fk(m, qn)
    tib = m.body_frame_ids["tibia"]
    shift = d_n.oMf[tib].actInv(d_t.oMf[tib]).translation
    assert shift == pytest.approx([KNEE_ANTERIOR_PER_RAD * 0.5, 0, 0], abs=1e-12)
    assert d.oMf[tib].translation == pytest.approx(d.oMf[m.body_frame_ids["femur"]].act(m.spec.joint_origins_m["knee_flexion"]))


def test_positive_angles_follow_spec_signs():
    m = build_model()
    d0 = _fk(m, m.neutral_q())
    knee0 = d0.oMf[m.body_frame_ids["tibia"]].translation
    toe = m.pin_model.getFrameId("lm_toe")
    for name, index, sign in (("hip_flexion", 0, +1), ("hip_adduction", 2, -1)):
        d = _fk(m, m.q_from_coordinates({name: 0.3}))
        assert sign * (d.oMf[m.body_frame_ids["tibia"]].translation - knee0)[index] > 0.05, name
    d = _fk(m, m.q_from_coordinates({"ankle_flexion": 0.3}))
    assert d.oMf[toe].translation[1] > d0.oMf[toe].translation[1] + 0.03  # dorsiflexion lifts the toe
    d = _fk(m, m.q_from_coordinates({"hip_rotation": 0.3}))
    assert d.oMf[toe].translation[2] < d0.oMf[toe].translation[2] - 0.03  # internal rotation: toe medial


def test_neutral_pose_reproduces_scaled_joint_centres():
    s = Subject(sex="female", height_m=1.66, mass_kg=61.0,
                anthropometrics={"thigh_length_m": 0.41, "shank_length_m": 0.395, "foot_length_m": 0.24,
                                 "pelvis_width_m": 0.26})
    m = build_model(s)
    d = _fk(m, m.neutral_q())
    f = lambda name: d.oMf[m.pin_model.getFrameId("lm_" + name)].translation
    hjc, kjc, ajc = f("hip_joint_centre"), f("knee_joint_centre"), f("ankle_joint_centre")
    assert np.linalg.norm(hjc - kjc) == pytest.approx(0.41, abs=1e-3)
    assert np.linalg.norm(kjc - ajc) == pytest.approx(0.395, abs=1e-3)
    assert kjc == pytest.approx(hjc - [0, 0.41, 0], abs=1e-3)  # standing: joint centres stacked on the y axis
    assert ajc == pytest.approx(kjc - [0, 0.395, 0], abs=1e-3)
    assert np.linalg.norm(f("toe") - f("heel")) == pytest.approx(0.24, abs=1e-3)
    assert np.linalg.norm(f("right_asis") - f("left_asis")) == pytest.approx(0.26, abs=1e-3)
    assert d.oMf[m.body_frame_ids["tibia"]].translation == pytest.approx(kjc, abs=1e-9)
    assert d.oMf[m.body_frame_ids["foot"]].translation == pytest.approx(ajc, abs=1e-9)


def test_measured_hip_centre_moves_the_pelvis_geometry_with_it():
    """hip_centre_m: the hip joint sits there and pelvic points keep their offsets from it."""
    base = dict(sex="male", height_m=1.80, mass_kg=75.0, anthropometrics={"pelvis_width_m": 0.27})
    plain = build_model_spec(Subject(**base), DONOR)
    hjc = np.array([-0.06, -0.095, 0.092])
    moved = build_model_spec(Subject(**base, hip_centre_m=hjc), DONOR)
    assert moved.joint_origins_m["hip_flexion"] == pytest.approx(hjc, abs=1e-15)
    shift = hjc - plain.joint_origins_m["hip_flexion"]
    assert np.linalg.norm(shift) > 0.01
    for pa, pb in zip(plain.muscles.paths, moved.muscles.paths):
        for (body, a), (_, b) in zip(pa, pb):
            assert b == pytest.approx(a + shift if body == "pelvis" else a, abs=1e-12)
    assert moved.landmarks["right_asis"][1] == pytest.approx(plain.landmarks["right_asis"][1] + shift, abs=1e-12)
    assert moved.inertias["pelvis"].mass_kg == pytest.approx(plain.inertias["pelvis"].mass_kg)
    assert any("hip_centre_m" in n for n in moved.notes)
    m = build_model(Subject(**base, hip_centre_m=hjc))
    assert m.pin_model.jointPlacements[m.pin_model.getJointId("hip_flexion")].translation == pytest.approx(hjc)


@pytest.mark.parametrize("hip, message", [
    ([0.0, -0.09], "3 finite numbers"),
    ([-60.0, -90.0, 90.0], "not a right hip centre"),  # mm given as m
    ([-0.06, -0.09, -0.09], "not a right hip centre"),  # the left hip
])
def test_bad_hip_centre_is_refused(hip, message):
    with pytest.raises(SubjectError, match=message):
        Subject(sex="male", height_m=1.8, mass_kg=75.0, hip_centre_m=hip)


def test_hip_centre_in_subject_toml(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('sex = "female"\nheight_m = 1.65\nmass_kg = 60.0\nhip_centre_m = [-0.055, -0.085, 0.088]\n')
    s = Subject.from_toml(path)
    assert s.hip_centre_m == pytest.approx([-0.055, -0.085, 0.088])
    assert Subject(**s.to_dict()).hip_centre_m == pytest.approx(s.hip_centre_m)
    with pytest.raises(SubjectError, match="not both"):
        Subject(sex="male", height_m=1.8, mass_kg=75.0, hip_centre_m=[-0.05, -0.09, 0.09],
                landmarks={"right_asis": [0.0, 1.0, 0.12]})


def _zxy(R):
    return np.arctan2(-R[0, 1], R[1, 1]), np.arcsin(R[2, 1]), np.arctan2(-R[2, 0], R[2, 2])


def _pose_q(m, frames):
    """q of a measured pose from body frames (R, o): Z-X-Y decomposition written here independently."""
    q = m.neutral_q()
    R_p, o_p = frames["pelvis"]
    q[:3] = o_p
    q[3:7] = pin.Quaternion(R_p).coeffs()
    for prox, dist, names, sz in (("pelvis", "femur", ("hip_flexion", "hip_adduction", "hip_rotation"), 1),
                                  ("femur", "tibia", ("knee_flexion", "knee_adduction", "knee_rotation"), -1),
                                  ("tibia", "foot", ("ankle_flexion", "ankle_adduction", "ankle_rotation"), 1)):
        z, x, y = _zxy(frames[prox][0].T @ frames[dist][0])
        for n, v in zip(names, (sz * z, x, y)):
            q[m.q_index[n]] = v
    return q


def _landmark_subject(transform):
    s, R, t = transform
    lm = {k: s * R @ p + t for k, (_, p) in load_landmarks().items()}
    return Subject(sex="male", height_m=1.74 * s, mass_kg=80.0, landmarks=lm, name="lm_subject"), lm


@pytest.mark.parametrize("scale", [1.0, 1.08])
def test_landmark_scaling_reproduces_landmarks_at_measured_pose(scale):
    R = pin.rpy.rpyToMatrix(0.1, -0.2, 0.7)
    subject, lm = _landmark_subject((scale, R, np.array([0.3, 0.9, -0.2])))
    spec = build_model_spec(subject, DONOR)
    assert max(spec.fit_residuals_m.values()) < 1e-9
    m = build_model(subject)
    from hkf.urdf_gen.geometry import segment_frames

    q = _pose_q(m, segment_frames(lm))
    # the measured pose has the knee translation of its own (cadaver) flexion; compare to 1 mm
    d = _fk(m, q)
    patella = {k for k, (seg, _) in load_landmarks().items() if seg == 3}  # moves with flexion: patella table
    for name, p in lm.items():
        if name in patella:
            continue
        got = d.oMf[m.pin_model.getFrameId("lm_" + name)].translation
        assert np.linalg.norm(got - p) < 1e-3, name


def test_scaling_to_donor_landmarks_is_identity():
    subject, _ = _landmark_subject((1.0, np.eye(3), np.zeros(3)))
    by_landmarks = build_model_spec(subject, DONOR)
    generic = build_model_spec(Subject(sex="male", height_m=1.74, mass_kg=80.0), DONOR)
    for name, (body, p) in generic.landmarks.items():
        assert by_landmarks.landmarks[name][0] == body
        assert by_landmarks.landmarks[name][1] == pytest.approx(p, abs=1e-12), name
    for pa, pb in zip(generic.muscles.paths, by_landmarks.muscles.paths):
        assert [b for b, _ in pa] == [b for b, _ in pb]
        assert np.allclose([p for _, p in pa], [p for _, p in pb], atol=1e-12)
    for k in generic.scale_factors:
        assert generic.scale_factors[k] == pytest.approx(np.ones(3))


def test_landmark_residuals_reported_per_segment():
    subject, lm = _landmark_subject((1.0, np.eye(3), np.zeros(3)))
    rng = np.random.default_rng(0)
    subject.landmarks = {k: v + rng.normal(0, 0.002, 3) for k, v in subject.landmarks.items()}
    spec = build_model_spec(subject, DONOR)
    assert set(spec.fit_residuals_m) == {"pelvis", "femur", "tibia", "foot"}
    assert all(0.0005 < r < 0.005 for r in spec.fit_residuals_m.values())


def test_sidecar_round_trip(written):
    m = load_model(written[3])
    spec = build_model_spec(m.subject, DONOR)
    assert m.muscles.n_elements == 161
    assert np.allclose(m.muscles.pcsa_m2, spec.muscles.pcsa_m2)
    for pa, pb in zip(m.muscles.paths, spec.muscles.paths):
        assert np.allclose([p for _, p in pa], [p for _, p in pb])


@pytest.mark.parametrize(
    "args, message",
    [
        (["--sex", "male", "--height", "1.8", "--mass", "-70"], "mass_kg"),
        (["--sex", "male", "--height", "180", "--mass", "70"], "height is in metres"),
        (["--sex", "other", "--height", "1.8", "--mass", "70"], "sex must be one of"),
        (["--sex", "male", "--mass", "70"], "--height"),
    ],
)
def test_bad_subject_input_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "x.urdf"
    assert main(["urdf", *args, "-o", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_missing_landmark_is_named(tmp_path, capsys):
    lm = {k: p for k, (_, p) in load_landmarks().items() if k != "greater_trochanter"}
    toml = tmp_path / "s.toml"
    rows = "\n".join(f"{k} = [{p[0]}, {p[1]}, {p[2]}]" for k, p in lm.items())
    toml.write_text(f'sex = "male"\nheight_m = 1.74\nmass_kg = 80.0\n[landmarks]\n{rows}\n')
    out = tmp_path / "out" / "x.urdf"
    assert main(["urdf", "--subject", str(toml), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "greater_trochanter" in err and "femur" in err
    assert not (tmp_path / "out").exists()
