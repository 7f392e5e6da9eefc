"""Inverse dynamics on the real walking trial against OpenSim's (docs/contract.md §12).

OpenSim's Gait2354 IK coordinates drive the hkf model: same lab frame (X
forward, Y up, Z right), same Z-X-Y hip and pelvis rotations, knee_flexion =
−knee_angle_r, ankle_flexion = ankle_angle_r (subtalar and mtp ignored). The
segment lengths come from the peer's scaled model; its joint centres are
computed here from the .osim (hip offset, knee translation splines, ankle
offset), our pelvis is placed so that the HJCs coincide and the ankle
translations absorb the remaining AJC mismatch (docs/contract.md §2). Coordinates are
low-passed at 6 Hz as in the peer's setup. The right-foot reaction is a
:class:`ForcePlate` on the foot. Stance-phase hip and knee flexion moments
(N·m/kg) must agree with ``opensim_inverse_dynamics.sto``: R² ≥ 0.9.

The same comparison from markers (static + walk → hkf kinematics on a model
built from the static calibration, as ``hkf run`` does) checks the whole
marker-driven path, with the default and with the peer's hip centre.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import CubicSpline
from scipy.signal import butter, filtfilt

from hkf.dynamics import ForcePlate, inverse_dynamics
from hkf.io import read_mot
from hkf.model import build_model
from hkf.urdf_gen.subject import Subject

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "opensim_gait2354_subject01"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"{DATA} not present")


def table(name):
    """labels (time first), (rows, columns) of an OpenSim .mot/.sto file, via hkf.io."""
    series = read_mot(DATA / name)
    return ["time", *series.labels], np.column_stack([series.time_s, series.data])


def rot(axis, angle):
    """(N, 3, 3) rotations about a body axis 0/1/2 (x/y/z)."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.tile(np.eye(3), (len(angle), 1, 1))
    R[:, i, i], R[:, i, j], R[:, j, i], R[:, j, j] = c, -s, s, c
    return R


def opensim_joint_centres(coords):
    """Lab HJC, KJC (tibia origin), AJC and pelvis rotation of the peer's right leg."""
    osim = ET.parse(DATA / "subject01_simbody.osim").getroot()

    def joint(name):
        return osim.find(f".//CustomJoint[@name='{name}']")

    def vec(element):
        return np.array(element.text.split(), float)

    hip_offset = vec(joint("hip_r").find("frames/PhysicalOffsetFrame[@name='pelvis_offset']/translation"))
    ankle_offset = vec(joint("ankle_r").find("frames/PhysicalOffsetFrame[@name='tibia_r_offset']/translation"))
    knee = []
    for axis in ("translation1", "translation2"):  # tibia origin in the femur frame, x and y
        ta = joint("knee_r").find(f"SpatialTransform/TransformAxis[@name='{axis}']")
        spline = ta.find(".//SimmSpline")
        knee.append((CubicSpline(vec(spline.find("x")), vec(spline.find("y"))), float(ta.find(".//scale").text)))
    mass = sum(float(m.text) for m in osim.iter("mass"))

    def knee_offset(theta):
        return np.stack([f(theta) * s for f, s in knee] + [np.zeros_like(theta)], axis=-1)

    rad = {k: np.radians(v) for k, v in coords.items()}
    R_pelvis = rot(2, rad["pelvis_tilt"]) @ rot(0, rad["pelvis_list"]) @ rot(1, rad["pelvis_rotation"])
    hjc = np.stack([coords[f"pelvis_t{c}"] for c in "xyz"], axis=1) + R_pelvis @ hip_offset
    R_femur = R_pelvis @ rot(2, rad["hip_flexion_r"]) @ rot(0, rad["hip_adduction_r"]) @ rot(1, rad["hip_rotation_r"])
    kjc = hjc + np.einsum("nij,nj->ni", R_femur, knee_offset(rad["knee_angle_r"]))
    ajc = kjc + (R_femur @ rot(2, rad["knee_angle_r"])) @ ankle_offset
    lengths = {
        "thigh_length_m": float(np.linalg.norm(knee_offset(0.0))),
        "shank_length_m": float(np.linalg.norm(ankle_offset)),
    }
    return hjc, kjc, ajc, R_pelvis, lengths, mass


def hkf_motion(model, coords, hjc, ajc, R_pelvis, dt):
    """q, v, a of the hkf model following the peer's joint centres and angles."""
    pm = model.pin_model
    q = model.q_from_coordinates(
        {
            "hip_flexion": coords["hip_flexion_r"],
            "hip_adduction": coords["hip_adduction_r"],
            "hip_rotation": coords["hip_rotation_r"],
            "knee_flexion": -coords["knee_angle_r"],
            "ankle_flexion": coords["ankle_angle_r"],
        },
        degrees=True,
        pelvis_quaternion_xyzw=np.array([pin.Quaternion(R).coeffs() for R in R_pelvis]),
    )
    hjc_in_pelvis = pm.jointPlacements[pm.getJointId("hip_flexion")].translation
    q[:, 0:3] = hjc - R_pelvis @ hjc_in_pelvis
    d = pm.createData()
    for k in range(len(q)):  # ankle translations: our AJC onto the peer's
        pin.forwardKinematics(pm, d, q[k])
        tibia, foot = d.oMi[model.body_joint_ids["tibia"]], d.oMi[model.body_joint_ids["foot"]]
        for c, x in zip(("ankle_tx", "ankle_ty", "ankle_tz"), tibia.rotation.T @ (ajc[k] - foot.translation)):
            q[k, model.q_index[c]] = x
    n = len(q)
    step = [pin.difference(pm, q[k], q[k + 1]) / dt for k in range(n - 1)]  # tangent-space differences
    v = np.array([step[0]] + [(step[k - 1] + step[k]) / 2 for k in range(1, n - 1)] + [step[-1]])
    a = [(step[k] - step[k - 1]) / dt for k in range(1, n - 1)]
    a = np.array([a[0]] + a + [a[-1]])
    return q, v, a


def test_stance_hip_and_knee_moments_match_opensim():
    ik_labels, ik = table("subject01_walk1_ik.mot")
    time = ik[:, 0]
    dt = float(np.mean(np.diff(time)))
    b, a = butter(2, 6.0 / (0.5 / dt))
    coords = {name: filtfilt(b, a, ik[:, i]) for i, name in enumerate(ik_labels) if i}
    hjc, _, ajc, R_pelvis, lengths, mass = opensim_joint_centres(coords)
    # Height is not in the peer's files; 1.80 m only sets the segments not given by length.
    model = build_model(Subject(sex="male", height_m=1.80, mass_kg=mass, name="subject01", anthropometrics=lengths))
    q, v, acc = hkf_motion(model, coords, hjc, ajc, R_pelvis, dt)

    grf_labels, grf = table("subject01_walk1_grf.mot")  # 600 Hz, resampled at the IK times

    def columns(prefix):
        return np.stack([np.interp(time, grf[:, 0], grf[:, grf_labels.index(prefix + c)]) for c in "xyz"], axis=1)

    plate = ForcePlate(
        columns("ground_force_v"),
        columns("ground_force_p"),
        columns("ground_torque_"),
        body="foot",
        name="right foot",
    )
    result = inverse_dynamics(model, q, v, acc, [plate])

    id_labels, peer = table("opensim_inverse_dynamics.sto")
    assert np.allclose(peer[:, 0], time, atol=1e-5)
    stance = plate.loaded
    assert 40 <= stance.sum() <= 50  # right heel strike 0.62 s to toe off 1.41 s at 60 Hz
    for ours, theirs, sign in (("hip_flexion", "hip_flexion_r_moment", 1), ("knee_flexion", "knee_angle_r_moment", -1)):
        x = sign * result.coordinate(ours)[stance] / mass
        y = peer[stance, id_labels.index(theirs)] / mass
        r2 = 1 - np.sum((x - y) ** 2) / np.sum((y - y.mean()) ** 2)
        rms = np.sqrt(np.mean((x - y) ** 2))
        assert r2 >= 0.9 and rms <= 0.15, f"{ours}: R² {r2:.3f}, RMS {rms:.3f} N·m/kg"


TRIAL = """name = "walk"
[subject]
sex = "male"
height_m = 1.80
mass_kg = 72.6
geometry_from_static = true
[markers]
static = "{d}/subject01_static.trc"
dynamic = "{d}/subject01_walk1.trc"
markerset = "gait2354"
hip = {hip}
[[force_plates]]
file = "{d}/subject01_walk1_grf.mot"
force = ["ground_force_vx", "ground_force_vy", "ground_force_vz"]
cop = ["ground_force_px", "ground_force_py", "ground_force_pz"]
moment = ["ground_torque_x", "ground_torque_y", "ground_torque_z"]
body = "foot"
"""


@pytest.mark.parametrize("hip, min_r2", [
    # Harrington's HJC is 35 mm anterior of the peer's: the hip moment differs by
    # about GRF × 35 mm, the knee moment hardly (measured R² 0.63 and 0.91)
    ('"harrington2007"', {"knee_flexion": 0.85}),
    # the peer's own HJC: measured hip 0.95, knee 0.90
    ('{{ osim = "{d}/subject01_simbody.osim" }}', {"hip_flexion": 0.9, "knee_flexion": 0.85}),
])
def test_marker_driven_stance_moments_match_opensim(tmp_path, hip, min_r2):
    """Markers → hkf kinematics on a model built from the static calibration → ID (the `hkf run` path)."""
    from hkf.trial import load_trial

    path = tmp_path / "walk.toml"
    path.write_text(TRIAL.format(d=DATA.as_posix(), hip=hip.format(d=DATA.as_posix())))
    trial = load_trial(path)
    pm, cal_hip = trial.model.pin_model, trial.model.subject.hip_centre_m
    assert pm.jointPlacements[pm.getJointId("hip_flexion")].translation == pytest.approx(cal_hip, abs=1e-15)
    kin = trial.kinematics
    result = inverse_dynamics(trial.model, kin.q, kin.v, kin.a, trial.plates)
    id_labels, peer = table("opensim_inverse_dynamics.sto")
    stance = trial.plates[0].loaded & (kin.time_s >= peer[0, 0]) & (kin.time_s <= peer[-1, 0])
    assert 40 <= stance.sum() <= 50
    for ours, theirs, sign in (("hip_flexion", "hip_flexion_r_moment", 1), ("knee_flexion", "knee_angle_r_moment", -1)):
        if ours not in min_r2:
            continue
        x = sign * result.coordinate(ours)[stance] / 72.6
        y = np.interp(kin.time_s[stance], peer[:, 0], peer[:, id_labels.index(theirs)]) / 72.6
        r2 = 1 - np.sum((x - y) ** 2) / np.sum((y - y.mean()) ** 2)
        assert r2 >= min_r2[ours], f"{ours}: R² {r2:.3f}"
