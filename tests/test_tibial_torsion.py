"""Subject tibial torsion (``knee_alignment = "static_torsion"``): the knee aligned to the donor, the
ankle on the subject's malleoli, the donor tibia twisted between them.

The data are made by Pinocchio forward kinematics of a "true" subject model whose tibia carries an
extra torsion; hkf's kinematics must recover that subject's coordinates from the measured frames
(pelvis, femur, foot and the malleolar tibia frame) alone, and the twisted tibia must keep the knee
where the donor's was and put the malleoli where the subject's are.
"""

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from hkf import kinematics as K
from hkf.frames import Pose
from hkf.model import HkfModel, build_model
from hkf.muscles import element_lengths, path_moment_arms
from hkf.testing import random_configurations
from hkf.urdf_gen.build import with_tibial_torsion

TORSION_DEG = 17.0  # the subject's malleoli turned externally against the donor's, about the tibia axis


@pytest.fixture(scope="module")
def models():
    donor = build_model()
    A = Rotation.from_euler("y", -TORSION_DEG, degrees=True).as_matrix()  # right leg: external = -y
    subject = HkfModel.from_spec(with_tibial_torsion(donor.spec, A))
    return donor, subject, A


def _body_frames(model, q):
    """World rotation (F, 3, 3) and origin (F, 3) of each body, by Pinocchio FK."""
    out = {b: ([], []) for b in ("pelvis", "femur", "tibia", "foot")}
    data = model.pin_model.createData()
    for qk in q:
        pin.framesForwardKinematics(model.pin_model, data, qk)
        for body, fid in model.body_frame_ids.items():
            out[body][0].append(data.oMf[fid].rotation.copy())
            out[body][1].append(data.oMf[fid].translation.copy())
    return {b: (np.array(r), np.array(o)) for b, (r, o) in out.items()}


def _measured_poses(model, q, A):
    """What markers give for the true subject: its pelvis, femur and foot frames, and the Appendix F
    (malleolar) tibia frame, which is the subject's tibia turned by its torsion A."""
    f = _body_frames(model, q)
    poses = {b: Pose(*f[b]) for b in ("pelvis", "femur", "foot")}
    R_t, o_t = f["tibia"]
    poses["tibia"] = Pose(R_t @ A, o_t)
    n = len(q)
    return K.SegmentPoses(np.arange(n) / 100.0, 100.0, poses["pelvis"], poses["femur"], poses["tibia"],
                          poses["foot"], {}, {}, "synthetic")


def test_the_subjects_coordinates_are_recovered_from_the_malleolar_frame(models):
    donor, subject, A = models
    ref = donor.spec.reference_pose_rad
    # static trial: the subject stands with the donor's knee adduction and rotation, knee extended
    q_static = subject.q_from_coordinates({"knee_adduction": np.full(5, ref["knee_adduction"]),
                                           "knee_rotation": np.full(5, ref["knee_rotation"])})
    q_true = random_configurations(subject, 40, seed=4)
    static = _measured_poses(subject, q_static, A)
    dynamic = _measured_poses(subject, q_true, A)

    aligned = K.align_knee_to_model(dynamic, static, ref, keep_malleolar_ankle=True)
    np.testing.assert_allclose(aligned.ankle_frame_rotation, A, atol=1e-12)
    q = K.model_coordinates(aligned, subject, unwrap=False)  # independent random frames: no unwrapping
    sign = np.sign(np.einsum("fi,fi->f", q[:, 3:7], q_true[:, 3:7]))[:, None]  # q and -q: one rotation
    np.testing.assert_allclose(q[:, 3:7] * sign, q_true[:, 3:7], atol=1e-9)
    np.testing.assert_allclose(np.delete(q, range(3, 7), axis=1), np.delete(q_true, range(3, 7), axis=1), atol=1e-9)

    # the donor model cannot take these poses: its ankle frame is not the subject's
    with pytest.raises(ValueError, match="tibial torsion"):
        K.model_coordinates(aligned, donor, unwrap=False)
    # default alignment: the ankle angles take up the torsion instead (they differ from the truth)
    q_default = K.model_coordinates(K.align_knee_to_model(dynamic, static, ref), donor, unwrap=False)
    ankle = [donor.q_index[n] for n in ("ankle_flexion", "ankle_adduction", "ankle_rotation")]
    assert np.abs(q_default[:, ankle] - q_true[:, ankle]).max() > np.radians(5)


def test_the_twist_keeps_the_knee_and_turns_the_malleoli(models):
    donor, subject, A = models
    ajc = donor.spec.joint_origins_m["ankle_tx"]
    for name in ("lateral_malleolus", "medial_malleolus"):
        body, p = donor.spec.landmarks[name]
        body2, p2 = subject.spec.landmarks[name]
        assert body == body2 == "tibia"
        s = np.clip(p[1] / ajc[1], 0, 1)
        turned = Rotation.from_rotvec(s * Rotation.from_matrix(A).as_rotvec()).apply(p - s * ajc) + s * ajc
        np.testing.assert_allclose(p2, turned, atol=1e-12)
        assert s > 0.95  # at the malleoli the whole torsion
    # near the knee (the plateau, 2-3 cm below the KJC) a point moves by at most s * angle * radius
    for name in ("lateral_tibial_plateau", "medial_tibial_plateau"):
        _, p = donor.spec.landmarks[name]
        _, p2 = subject.spec.landmarks[name]
        radius = np.hypot(p[0], p[2])
        bound = abs(p[1] / ajc[1]) * np.radians(TORSION_DEG) * radius
        assert np.linalg.norm(p2 - p) <= bound + 1e-12
        assert bound < 2e-3
    # foot geometry is the donor's in the foot frame; femur geometry untouched
    for name, (body, p) in donor.spec.landmarks.items():
        if body in ("foot", "femur", "pelvis"):
            np.testing.assert_array_equal(subject.spec.landmarks[name][1], p)


def test_moment_arms_of_the_twisted_model_are_minus_the_length_gradient(models):
    _, subject, _ = models
    q = random_configurations(subject, 3, seed=9, knee_flexion_deg=(5.0, 120.0))
    arms = path_moment_arms(subject, q)  # -dl/dq of the path (moment_arms routes extensors via the tendon)
    h = 1e-6
    for name in ("ankle_flexion", "ankle_adduction", "ankle_rotation", "knee_flexion", "knee_rotation"):
        iv = subject.v_index[name]
        dq = np.zeros(subject.pin_model.nv)
        dq[iv] = h
        plus = np.array([pin.integrate(subject.pin_model, qk, dq) for qk in q])
        minus = np.array([pin.integrate(subject.pin_model, qk, -dq) for qk in q])
        fd = -(element_lengths(subject, plus) - element_lengths(subject, minus)) / (2 * h)
        np.testing.assert_allclose(arms[:, :, iv], fd, atol=1e-6)
