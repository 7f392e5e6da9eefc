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


@pytest.fixture(scope="module")
def squat_frames(model):
    """Three static frames (knee 20°, 60°, 100°), half the body weight on the heel–forefoot line."""
    from hkf.muscle_forces import static_optimization
    from hkf.muscles import muscle_geometry

    knees = np.array([20.0, 60.0, 100.0])
    q = model.q_reference({"knee_flexion": knees, "hip_flexion": 0.8 * knees, "ankle_flexion": 0.3 * knees},
                          degrees=True)
    d = model.pin_model.createData()
    cops = []
    for qi in q:
        pin.framesForwardKinematics(model.pin_model, d, qi)
        ajc = d.oMf[model.body_frame_ids["foot"]].translation
        heel = d.oMf[model.pin_model.getFrameId("lm_heel")].translation
        cops.append([ajc[0] + 0.04, heel[1] - 0.02, ajc[2]])
    grf = PointForce("foot", np.tile([0.0, 0.5 * model.body_weight_n, 0.0], (3, 1)), np.array(cops))
    zeros = np.zeros((3, model.pin_model.nv))
    loads = inverse_dynamics(model, q, zeros, zeros, [grf])
    forces = static_optimization(model, q, loads.tau)
    return q, loads, forces, muscle_geometry(model, q)


def test_compression_range_brackets_the_optimum_and_its_minimum_is_a_solution(model, squat_frames):
    from hkf.tibial import compression_range

    q, loads, forces, geometry = squat_frames
    assert forces.solution.feasible.all()
    r = compression_range(model, loads, forces, geometry)
    so = tibial_contact_force(model, q, loads, forces.forces_n, geometry=geometry).compression_n
    assert r.feasible.all()
    assert np.all(r.min_n <= so + 1e-6) and np.all(so <= r.max_n + 1e-6)
    assert np.all(r.max_n - r.min_n > 10.0)  # redundant muscles: a range, not a point
    # The minimising tensions are a solution of the same problem (equilibrium, bounds, Eq 5.19 pairs) ...
    F = r.min_forces_n
    ub = model.muscles.max_force_n(forces.specific_tension_n_per_cm2)
    np.testing.assert_allclose(np.einsum("fnd,fn->fd", forces.moment_arms_m, F), forces.solution.tau_nm, atol=1e-5)
    assert np.all(F >= -1e-7) and np.all(F <= ub + 1e-6)
    a = F / ub
    i, ref = forces.solution.activation_pairs.T
    t = forces.solution.pair_tolerance
    assert np.all(a[:, i] <= (1 + t) * a[:, ref] + 1e-7) and np.all(a[:, i] >= (1 - t) * a[:, ref] - 1e-7)
    # ... whose compression the free body of tibial_contact_force confirms.
    np.testing.assert_allclose(tibial_contact_force(model, q, loads, F, geometry=geometry).compression_n, r.min_n,
                               atol=1e-6)


def test_compression_minimum_agrees_with_an_independent_qp_solver(model, squat_frames):
    """OSQP on the same feasible set (activations a = F/UB, a tiny quadratic term) finds the HiGHS minimum."""
    import osqp
    from scipy import sparse

    from hkf.tibial import compression_range

    q, loads, forces, geometry = squat_frames
    r = compression_range(model, loads, forces, geometry)
    ub = model.muscles.max_force_n(forces.specific_tension_n_per_cm2)
    n = len(ub)
    i, ref = forces.solution.activation_pairs.T
    t = forces.solution.pair_tolerance
    k = len(i)
    rows = np.r_[np.arange(k), np.arange(k), k + np.arange(k), k + np.arange(k)]
    cols = np.r_[i, ref, i, ref]
    vals = np.r_[np.ones(k), -(1 + t) * np.ones(k), -np.ones(k), (1 - t) * np.ones(k)]
    pairs = sparse.csc_matrix((vals, (rows, cols)), shape=(2 * k, n))
    for f in range(len(q)):
        c = np.zeros(n)
        c[geometry.knee_elements] = geometry.knee_force_per_n[f, :, 1]
        c *= ub  # compression per unit activation, N
        tau = forces.solution.tau_nm[f]
        A = sparse.vstack([sparse.csc_matrix(forces.moment_arms_m[f].T * ub), pairs, sparse.identity(n)], format="csc")
        lower = np.r_[tau, np.full(2 * k, -np.inf), np.zeros(n)]
        upper = np.r_[tau, np.zeros(2 * k), np.ones(n)]
        solver = osqp.OSQP()
        solver.setup(sparse.identity(n, format="csc") * 1e-3, c, A, lower, upper, eps_abs=1e-9, eps_rel=1e-9,
                     max_iter=200000, verbose=False)
        a = solver.solve().x
        qp_min = -loads.knee.force[f, 1] + c @ a
        assert qp_min == pytest.approx(r.min_n[f], abs=2.0)  # N; the 1e-3 quadratic term moves it by < 1 N


def test_compression_range_reports_frames_the_muscles_cannot_balance(model, squat_frames):
    from dataclasses import replace

    from hkf.tibial import compression_range

    q, loads, forces, geometry = squat_frames
    tau = forces.solution.tau_nm.copy()
    tau[1, forces.balanced.index("knee_flexion")] = -1e5  # far beyond every extensor together
    strained = replace(forces, solution=replace(forces.solution, tau_nm=tau))
    r = compression_range(model, loads, strained, geometry)
    assert r.feasible.tolist() == [True, False, True]
    assert np.isnan(r.min_n[1]) and np.isnan(r.max_n[1]) and np.isnan(r.min_forces_n[1]).all()
