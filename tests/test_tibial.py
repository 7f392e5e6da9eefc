"""Tibial contact force (docs/contract.md §10) against a hand-built free body of the shank + foot."""

import numpy as np
import pinocchio as pin
import pytest

from hkf.dynamics import PointForce, inverse_dynamics
from hkf.model import GRAVITY, build_model
from hkf.tibial import tibial_contact_force


@pytest.fixture(scope="module")
def model():
    return build_model(sex="male")


def _static_case(model, knee_deg, muscle, tension, load_n):
    q = model.q_reference({"knee_flexion": knee_deg, "hip_flexion": 40.0, "ankle_flexion": 10.0}, degrees=True)[None]
    v = np.zeros((1, model.pin_model.nv))
    a = np.zeros_like(v)
    d = model.pin_model.createData()
    pin.framesForwardKinematics(model.pin_model, d, q[0])
    heel = d.oMf[model.pin_model.getFrameId("lm_heel")].translation
    load = PointForce("foot", np.array([load_n]), heel[None])
    ident = inverse_dynamics(model, q, v, a, wrenches=[load])
    forces = np.zeros((1, model.muscles.n_elements))
    forces[0, model.muscles.names.index(muscle)] = tension
    return q, d, ident, forces, heel


def _tibia(model, d):
    M = d.oMf[model.body_frame_ids["tibia"]]
    return M.rotation, M.translation


def _shank_weight(model):
    pm = model.pin_model
    mass = sum(pm.inertias[model.body_joint_ids[b]].mass for b in ("tibia", "foot"))
    return mass * GRAVITY


@pytest.mark.parametrize("knee_deg", [20.0, 75.0])
def test_single_hamstring_free_body(model, knee_deg):
    """Static shank + foot: contact + muscle + load + weight = 0, muscle along its knee-crossing segment.

    Biceps femoris (long head): a straight pelvis → tibia path that wraps no
    surface (wrapped lines of action: tests/test_wrap_cylinder.py)."""
    load_n = np.array([30.0, 400.0, -20.0])
    q, d, ident, forces, _ = _static_case(model, knee_deg, "Biceps Femoris Longus 1", 600.0, load_n)
    # the element's path: pelvis origin → tibia insertion, written out here from the body-frame points
    (b0, p0), (b1, p1) = model.muscles.paths[model.muscles.names.index("Biceps Femoris Longus 1")]
    assert (b0, b1) == ("pelvis", "tibia")
    world = lambda b, p: d.oMf[model.body_frame_ids[b]].act(p)
    u = world(b0, p0) - world(b1, p1)
    u /= np.linalg.norm(u)
    contact_lab = -(load_n + _shank_weight(model) + 600.0 * u)
    R, _ = _tibia(model, d)
    expected = R.T @ contact_lab
    res = tibial_contact_force(model, q, ident, forces)
    assert res.force_n[0] == pytest.approx(expected, abs=1e-8)
    assert res.compression_n[0] == pytest.approx(-expected[1])
    assert res.ap_shear_n[0] == pytest.approx(expected[0])
    assert res.ml_shear_n[0] == pytest.approx(expected[2])
    assert res.compression_bw[0] == pytest.approx(-expected[1] / model.body_weight_n)


def test_knee_extensor_acts_through_the_patellar_tendon(model):
    """At a patella-table knot the tendon runs from the tuberosity to the tabulated distal pole,
    with the tension that virtual work gives: (−∂l/∂θ by central differences) / (tendon arm)."""
    from hkf.muscles import element_lengths

    knot = 2  # 90°
    theta = np.degrees(model.spec.patella.knee_flexion_rad[knot])
    load_n = np.array([0.0, 300.0, 0.0])
    name = "Vastus Intermedius 1"
    q, d, ident, forces, _ = _static_case(model, theta, name, 1000.0, load_n)
    R, o = _tibia(model, d)
    tt = model.spec.patella.tuberosity_m
    pole = model.spec.patella.distal_m[knot]
    u = R @ (pole - tt) / np.linalg.norm(pole - tt)
    # virtual work of the massless patella, computed here from path lengths and points
    e, iq = model.muscles.names.index(name), model.q_index["knee_flexion"]
    h = 1e-6
    qp, qm = q.copy(), q.copy()
    qp[0, iq] += h
    qm[0, iq] -= h
    arm = -(element_lengths(model, qp)[0, e] - element_lengths(model, qm)[0, e]) / (2 * h)
    femur = d.oMf[model.body_frame_ids["femur"]]
    kjc = femur.act(model.spec.joint_origins_m["knee_flexion"])
    tendon_arm = -femur.rotation[:, 2] @ np.cross(R @ tt + o - kjc, u)  # about the −z flexion axis
    tension = 1000.0 * arm / tendon_arm
    assert 0.2 < arm / tendon_arm < 1.5  # a share of the quadriceps force (Buff et al. 1988: 0.65–1.16)
    contact_lab = -(load_n + _shank_weight(model) + tension * u)
    res = tibial_contact_force(model, q, ident, forces)
    assert res.force_n[0] == pytest.approx(R.T @ contact_lab, abs=1e-3)
    # moment about the tibia origin: RNEA knee moment minus the tendon force's moment
    moment = ident.knee.moment[0] - np.cross(tt, tension * (R.T @ u))
    assert res.residual_moment_nm[0] == pytest.approx(moment, abs=1e-3)


def test_inputs_are_checked(model):
    q, d, ident, forces, _ = _static_case(model, 30.0, "Semimembranosus 1", 100.0, np.zeros(3))
    bad = forces.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match=r"frame\(s\) \[0\]"):
        tibial_contact_force(model, q, ident, bad)
    with pytest.raises(ValueError, match="shape"):
        tibial_contact_force(model, q, ident, forces[:, :10])
    with pytest.raises(ValueError, match="internal"):
        tibial_contact_force(model, q, inverse_dynamics(model, q, np.zeros((1, 19)), np.zeros((1, 19)), external=True), forces)


def test_quiet_standing_tibial_force_is_in_published_range():
    """Quiet standing, half the body weight under the foot near the ankle: 0.4–2 BW, shears < 0.3 BW (docs/contract.md §10)."""
    from hkf.muscle_forces import static_optimization

    for sex in ("male", "female"):
        model = build_model(sex=sex)
        q = model.q_reference({"knee_flexion": 3.0, "hip_flexion": 2.0}, degrees=True)[None]
        d = model.pin_model.createData()
        pin.framesForwardKinematics(model.pin_model, d, q[0])
        ajc = d.oMf[model.body_frame_ids["foot"]].translation
        heel = d.oMf[model.pin_model.getFrameId("lm_heel")].translation
        cop = np.array([ajc[0] + 0.03, heel[1] - 0.02, ajc[2]])  # 3 cm in front of the ankle, on the sole
        grf = PointForce("foot", np.array([[0.0, 0.5 * model.body_weight_n, 0.0]]), cop[None])
        zeros = np.zeros((1, model.pin_model.nv))
        loads = inverse_dynamics(model, q, zeros, zeros, [grf])
        forces = static_optimization(model, q, loads.tau)
        assert forces.solution.feasible[0]
        res = tibial_contact_force(model, q, loads, forces.forces_n)
        assert 0.4 <= res.compression_bw[0] <= 2.0, res.compression_bw
        assert abs(res.ap_shear_bw[0]) < 0.3 and abs(res.ml_shear_bw[0]) < 0.3
