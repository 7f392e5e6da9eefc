"""One patellofemoral mechanism for the optimiser and the tibial free body (docs/contract.md §8/§10).

The knee extensors reach the tibia only through the patellar tendon. Virtual
work: the generalized forces the optimiser assigns to the extensors on every
knee coordinate must equal those of the tendon forces that the tibial free
body applies, computed here independently with Pinocchio's RNEA (an external
force on the tibia, fext in the joint frame).
"""

import numpy as np
import pinocchio as pin
import pytest

from hkf.model import build_model
from hkf.muscles import knee_crossing_lines, moment_arms

KNEE = ("knee_flexion", "knee_adduction", "knee_rotation", "knee_anterior")


@pytest.fixture(scope="module")
def model():
    return build_model(sex="male")


def _generalized_force_of_shank_force(model, q, point_tibia, force_tibia):
    """Generalized forces (nv,) of a force on the tibia at a tibia-frame point: −(RNEA(fext) − RNEA(0)) at rest."""
    pm = model.pin_model
    d = pm.createData()
    zero = np.zeros(pm.nv)
    jid = model.body_joint_ids["tibia"]
    pin.forwardKinematics(pm, d, q)
    # tibia body frame = its joint frame (docs/design.md), so fext is given directly there
    fext = [pin.Force.Zero() for _ in range(pm.njoints)]
    fext[jid] = pin.Force(force_tibia, np.cross(point_tibia, force_tibia))
    return -(pin.rnea(pm, d, q, zero, zero, fext) - pin.rnea(pm, d, q, zero, zero))


@pytest.mark.parametrize("knee_deg", [5.0, 40.0, 90.0, 130.0, 160.0])
def test_extensor_knee_moments_equal_the_tendon_force_moments(model, knee_deg):
    rng = np.random.default_rng(int(knee_deg))
    q = model.q_reference({"knee_flexion": knee_deg, "hip_flexion": 30.0, "knee_adduction": 3.0,
                           "knee_rotation": -20.0}, degrees=True)[None]
    ext = np.flatnonzero(model.muscles.wraps_femoral_sphere)
    tension = np.zeros(model.muscles.n_elements)
    tension[ext] = rng.uniform(50.0, 800.0, ext.size)
    arms = moment_arms(model, q)
    point, force_per_n = knee_crossing_lines(model, q)
    optimiser = arms[0].T @ tension  # (nv,)
    tendon = force_per_n[0, ext].T @ tension[ext]  # (3,) tibia frame, all extensors act at the tuberosity
    assert np.allclose(point[0, ext], point[0, ext[0]])
    free_body = _generalized_force_of_shank_force(model, q[0], point[0, ext[0]], tendon)
    cols = [model.v_index[c] for c in KNEE]
    scale = np.abs(optimiser[cols]).max()
    assert scale > 1.0  # the extensors do load the knee
    assert np.allclose(optimiser[cols], free_body[cols], rtol=0, atol=1e-9 * scale)


@pytest.mark.xfail(strict=True, reason="the fitted patella table (models/patella.csv) gives 0.80 at 10° and 0.94 at 70°, "
                   "against 1.16 and 0.65 measured: its tilt is flat over 45–90°; see docs/validation.md")
def test_tendon_ratio_is_a_share_of_the_quadriceps_force(model):
    """F_tendon / F_quadriceps: > 1 near extension, falling with flexion (Buff et al. 1988:
    1/0.86 = 1.16 at 10°, 1/1.55 = 0.65 at 70°; van Eijden et al. 1986), never negative."""
    deg = np.array([10.0, 70.0, 120.0, 150.0])
    q = model.q_reference({"knee_flexion": np.radians(deg)})
    _, force_per_n = knee_crossing_lines(model, q)
    ext = np.flatnonzero(model.muscles.wraps_femoral_sphere)
    w = model.muscles.pcsa_m2[ext]
    ratio = (np.linalg.norm(force_per_n[:, ext], axis=2) * w).sum(1) / w.sum()
    assert np.all(ratio > 0.2), ratio
    assert 0.85 <= ratio[0] <= 1.45, ratio  # 1.16 ± 25 %
    assert 0.45 <= ratio[1] <= 0.85, ratio  # 0.65 ± 0.2
    assert ratio[1] < ratio[0]
