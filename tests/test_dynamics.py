"""Inverse dynamics with external and intersegmental wrenches (docs/contract.md §6).

The reference is a Newton–Euler written here, bottom-up foot → tibia → femur →
pelvis (thesis Eq 5.10–5.14 style), from segment kinematics only; wrenches are
added by hand from the raw inputs, not through ``hkf.dynamics``.
"""

import importlib.metadata

import numpy as np
import pinocchio as pin
import pytest

from hkf.dynamics import (
    ForcePlate,
    IntersegmentalPair,
    PointForce,
    assign_force_plate,
    inverse_dynamics,
    rnea_with_wrenches,
)
from hkf.coordinates import COORDINATES
from hkf.model import GRAVITY, build_model

RTOL = 1e-8
N = 12


@pytest.fixture(scope="module")
def model():
    return build_model()


def close(x, ref, rtol=RTOL):
    """Relative agreement, scaled by the reference's largest entry."""
    x, ref = np.asarray(x), np.asarray(ref)
    return np.abs(x - ref).max() <= rtol * max(1.0, np.abs(ref).max())


def random_motion(model, rng, n=N):
    pm = model.pin_model
    q = np.empty((n, pm.nq))
    q[:, 0:3] = rng.uniform(-1, 1, (n, 3))
    quat = rng.normal(size=(n, 4))
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(-1.2, 1.2, (n, len(COORDINATES)))
    for c in ("knee_anterior", "ankle_tx", "ankle_ty", "ankle_tz"):  # translations: a few cm
        q[:, model.q_index[c]] *= 0.03
    return q, rng.normal(size=(n, pm.nv)), 3 * rng.normal(size=(n, pm.nv))


def vectors(rng, n, scale=1.0):
    """(n, 3) random lab vectors."""
    return scale * rng.normal(size=(n, 3))


def lab_point(model, q, body, point):
    """(3,) lab position of a point given in a body frame, at one configuration."""
    d = model.pin_model.createData()
    pin.forwardKinematics(model.pin_model, d, q)
    pin.updateFramePlacements(model.pin_model, d)
    return d.oMf[model.body_frame_ids[body]].act(np.asarray(point, float))


def random_wrenches(model, q, rng):
    """One wrench of every type (plates partly below threshold) and the same loads by hand."""
    n = len(q)

    def rv(scale=1.0):
        return vectors(rng, n, scale)

    fp_force = rv(200)
    fp_force[:, 1] = rng.uniform(-15, 300, n)  # some frames unloaded (< 20 N)
    fp_foot = ForcePlate(fp_force, rv(), rng.normal(size=n) * 5, body="foot")
    fp_tibia = ForcePlate(rv(100) + [0, 300, 0], rv(), rv(3), body="tibia", threshold_n=30.0)
    pf_femur = PointForce("femur", rv(50), rv())
    pf_pelvis = PointForce("pelvis", rv(50), rv())
    tc = IntersegmentalPair.thigh_calf(rv(300), rv())
    hg = IntersegmentalPair.heel_gluteal(rv(200), rv())
    wrenches = [fp_foot, fp_tibia, pf_femur, pf_pelvis, tc, hg]

    by_hand = [[] for _ in range(n)]  # per frame: (body, force, point, couple)
    for k in range(n):
        for fp in (fp_foot, fp_tibia):
            if fp.force_n[k, 1] >= fp.threshold_n:
                couple = np.asarray(fp.free_moment_nm[k], float)
                if couple.ndim == 0:
                    couple = np.array([0.0, couple, 0.0])
                by_hand[k].append((fp.body, fp.force_n[k], fp.cop_m[k], couple))
        for pf in (pf_femur, pf_pelvis):
            by_hand[k].append((pf.body, pf.force_n[k], pf.point_m[k], np.zeros(3)))
        for pair in (tc, hg):
            by_hand[k].append((pair.body_b, pair.force_on_b_n[k], pair.point_m[k], np.zeros(3)))
            by_hand[k].append((pair.body_a, -pair.force_on_b_n[k], pair.point_m[k], np.zeros(3)))
    return wrenches, by_hand


def newton_euler(model, q, v, a, loads):
    """Joint loads (internal, body frame at the origin) at one frame, bottom-up.

    Returns body → (force, moment) of the proximal side on that body's subtree,
    in the body frame at its origin (pelvis: the residual from the lab).
    """
    pm = model.pin_model
    d = pm.createData()
    pin.forwardKinematics(pm, d, q, v, a)
    pin.updateFramePlacements(pm, d)
    g = np.array(GRAVITY)
    out, child = {}, None
    for body in ("foot", "tibia", "femur", "pelvis"):
        fid = model.body_frame_ids[body]
        assert pm.frames[fid].placement.isIdentity()  # body frame = joint frame
        R, o = d.oMf[fid].rotation, d.oMf[fid].translation
        vel = pin.getFrameVelocity(pm, d, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(pm, d, fid, pin.LOCAL_WORLD_ALIGNED)
        w, alpha = vel.angular, acc.angular
        inertia = pm.inertias[pm.frames[fid].parentJoint]
        m, r = inertia.mass, R @ inertia.lever  # CoM offset from the origin, lab axes
        I = R @ inertia.inertia @ R.T  # about the CoM, lab axes
        a_com = acc.linear + np.cross(alpha, r) + np.cross(w, np.cross(w, r))
        # Eq 5.10: force balance; Eq 5.11–5.14: moments about the segment origin.
        force = m * (a_com - g)
        moment = np.cross(r, m * (a_com - g)) + I @ alpha + np.cross(w, I @ w)
        for b, f_ext, p, couple in loads:
            if b == body:
                force -= f_ext
                moment -= np.cross(p - o, f_ext) + couple
        if child is not None:  # the distal subtree pushes back with −(its joint load)
            f_c, m_c, o_c = child
            force += f_c
            moment += m_c + np.cross(o_c - o, f_c)
        child = (force, moment, o)
        out[body] = (R.T @ force, R.T @ moment)
    return out


def test_matches_independent_newton_euler(model):
    rng = np.random.default_rng(0)
    q, v, a = random_motion(model, rng)
    wrenches, by_hand = random_wrenches(model, q, rng)
    res = inverse_dynamics(model, q, v, a, wrenches)
    for k in range(N):
        ref = newton_euler(model, q[k], v[k], a[k], by_hand[k])
        for joint, body in (("pelvis", "pelvis"), ("hip", "femur"), ("knee", "tibia"), ("ankle", "foot")):
            loads = getattr(res, joint)
            assert loads.frame == body
            assert close(loads.force[k], ref[body][0]), (joint, k)
            assert close(loads.moment[k], ref[body][1]), (joint, k)
    assert close(res.pelvis.generalized, np.hstack([res.pelvis.force, res.pelvis.moment]))


def test_without_wrenches_matches_newton_euler_and_plain_rnea(model):
    rng = np.random.default_rng(1)
    q, v, a = random_motion(model, rng, 4)
    res = inverse_dynamics(model, q, v, a)
    d = model.pin_model.createData()
    for k in range(4):
        ref = newton_euler(model, q[k], v[k], a[k], [])
        assert close(res.knee.moment[k], ref["tibia"][1])
        assert close(res.tau[k], pin.rnea(model.pin_model, d, q[k], v[k], a[k]))


@pytest.mark.parametrize("pair_type, body", [("thigh_calf", "tibia"), ("heel_gluteal", "foot")])
def test_intersegmental_pair_changes_knee_by_r_cross_f_only(model, pair_type, body):
    rng = np.random.default_rng(2)
    q, v, a = random_motion(model, rng)
    plate = ForcePlate(rng.normal(size=(N, 3)) * 100 + [0, 600, 0], rng.normal(size=(N, 3)), body="foot")
    force, point = rng.normal(size=(N, 3)) * 300, rng.normal(size=(N, 3))
    pair = getattr(IntersegmentalPair, pair_type)(force, point)
    assert pair.body_b == body
    without = inverse_dynamics(model, q, v, a, [plate], external=True)
    with_pair = inverse_dynamics(model, q, v, a, [plate, pair], external=True)
    assert close(with_pair.hip.force, without.hip.force, 1e-12)
    assert close(with_pair.hip.moment, without.hip.moment, 1e-12)
    assert close(with_pair.pelvis.generalized, without.pelvis.generalized, 1e-12)
    for k in range(N):
        d = model.pin_model.createData()
        pin.framesForwardKinematics(model.pin_model, d, q[k])
        tibia = d.oMf[model.body_frame_ids["tibia"]]
        r = point[k] - tibia.translation  # from the KJC (tibia origin)
        R = tibia.rotation
        assert close(with_pair.knee.moment[k] - without.knee.moment[k], R.T @ np.cross(r, force[k]))
        assert close(with_pair.knee.force[k] - without.knee.force[k], R.T @ force[k])


def motion_subspace_check(pin_model, q, tau, joint_forces):
    """tau_j = S_j^T f_j for every joint, S_j from the joint's LOCAL Jacobian columns."""
    d = pin_model.createData()
    for k in range(len(q)):
        pin.computeJointJacobians(pin_model, d, q[k])
        for j in range(1, pin_model.njoints):
            iv, nvj = pin_model.idx_vs[j], pin_model.nvs[j]
            S = pin.getJointJacobian(pin_model, d, j, pin.LOCAL)[:, iv : iv + nvj]
            assert close(tau[k, iv : iv + nvj], S.T @ joint_forces[k, j]), (pin_model.names[j], k)


def test_generalized_forces_are_motion_subspace_projections(model):
    rng = np.random.default_rng(3)
    q, v, a = random_motion(model, rng)
    wrenches, _ = random_wrenches(model, q, rng)
    tau, f = rnea_with_wrenches(model.pin_model, q, v, a, wrenches)
    motion_subspace_check(model.pin_model, q, tau, f)
    res = inverse_dynamics(model, q, v, a, wrenches)
    assert close(res.tau, tau)
    for joint in ("hip", "knee", "ankle"):
        loads = getattr(res, joint)
        assert close(loads.generalized, np.stack([res.coordinate(c) for c in loads.coordinates], axis=1))
    assert close(res.knee.generalized[:, 0], tau[:, model.v_index["knee_flexion"]])


def legged_robot():
    try:
        import example_robot_data as erd

        return erd.load("solo12").model
    except ImportError:
        pass
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        files = []
    urdf = [f.locate() for f in files if str(f).endswith("robots/solo12.urdf")]
    if not urdf:
        pytest.skip("example-robot-data's solo12 is not installed")
    return pin.buildModelFromUrdf(str(urdf[0]), pin.JointModelFreeFlyer())


def test_same_wrench_code_on_a_legged_robot():
    pm = legged_robot()
    rng = np.random.default_rng(4)
    n = 6
    lower, upper = np.maximum(pm.lowerPositionLimit, -1.0), np.minimum(pm.upperPositionLimit, 1.0)
    q = np.array([pin.randomConfiguration(pm, lower, upper) for _ in range(n)])
    v, a = rng.normal(size=(n, pm.nv)), rng.normal(size=(n, pm.nv))

    def rv(scale=1.0):
        return vectors(rng, n, scale)

    plate_force = rv(5) + [0, 0, 30]  # Z up in this robot's world, but the plate threshold is on lab Y
    plate_force[:, 1] = 40.0
    wrenches = [
        PointForce("FL_FOOT", rv(10), rv(0.3)),
        PointForce("FL_LOWER_LEG", rv(10), rv(0.3)),
        ForcePlate(plate_force, rv(0.3), rv(), body="HR_FOOT"),
        IntersegmentalPair("base_link", "HL_UPPER_LEG", rv(20), rv(0.3)),
    ]
    tau, f = rnea_with_wrenches(pm, q, v, a, wrenches)

    d = pm.createData()
    for k in range(n):
        pin.forwardKinematics(pm, d, q[k])
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        lab = [
            ("FL_FOOT", wrenches[0].force_n[k], wrenches[0].point_m[k], np.zeros(3)),
            ("FL_LOWER_LEG", wrenches[1].force_n[k], wrenches[1].point_m[k], np.zeros(3)),
            ("HR_FOOT", plate_force[k], wrenches[2].cop_m[k], wrenches[2].free_moment_nm[k]),
            ("HL_UPPER_LEG", wrenches[3].force_on_b_n[k], wrenches[3].point_m[k], np.zeros(3)),
            ("base_link", -wrenches[3].force_on_b_n[k], wrenches[3].point_m[k], np.zeros(3)),
        ]
        for body, F, p, M in lab:
            j = pm.frames[pm.getBodyId(body)].parentJoint
            fext[j] += d.oMi[j].actInv(pin.Force(F, np.cross(p, F) + M))
        ref_tau = pin.rnea(pm, d, q[k], v[k], a[k], pin.StdVec_Force(fext))
        assert close(tau[k], ref_tau)
        for j in range(pm.njoints):
            assert close(f[k, j], d.f[j].vector), (pm.names[j], k)
    motion_subspace_check(pm, q, tau, f)


def test_gravity_and_static_pelvis_residual(model):
    pm = model.pin_model
    assert np.array_equal(pm.gravity.linear, [0.0, -9.81, 0.0])
    total_mass = sum(pm.inertias[j].mass for j in range(pm.njoints))
    n = 3
    q = model.q_from_coordinates(
        {"hip_flexion": np.array([0.0, 10, 20]), "knee_flexion": np.array([0.0, 20, 40])}, degrees=True
    )
    z = np.zeros((n, pm.nv))
    res = inverse_dynamics(model, q, z, z)
    assert close(res.pelvis.force, np.tile([0.0, total_mass * 9.81, 0.0], (n, 1)), 1e-12)
    # A tilted pelvis sees the same vertical load, in its own axes.
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5))
    q[:, 3:7] = quat.coeffs()
    res = inverse_dynamics(model, q, z, z)
    assert close(res.pelvis.force, np.tile(quat.matrix().T @ [0.0, total_mass * 9.81, 0.0], (n, 1)), 1e-12)
    assert close(inverse_dynamics(model, q, z, z, gravity=np.zeros(3)).tau, np.zeros((n, pm.nv)))
    assert np.array_equal(pm.gravity.linear, [0.0, -9.81, 0.0])  # the override left the model alone


def test_external_is_minus_internal_and_normalised_views(model):
    rng = np.random.default_rng(5)
    q, v, a = random_motion(model, rng, 4)
    wrenches, _ = random_wrenches(model, q, rng)
    internal = inverse_dynamics(model, q, v, a, wrenches)
    external = inverse_dynamics(model, q, v, a, wrenches, external=True)
    assert external.external and not internal.external
    assert np.array_equal(external.tau, -internal.tau)
    assert np.array_equal(external.knee.moment, -internal.knee.moment)
    pct = internal.percent()
    bw, ht = model.body_weight_n, model.subject.height_m
    assert not pct.external and pct.knee.frame == internal.knee.frame == "tibia"
    assert close(pct.knee.force_pct_bw, 100 * internal.knee.force / bw)
    assert close(pct.knee.moment_pct_bwht, 100 * internal.knee.moment / (bw * ht))
    assert close(pct.coordinate("knee_flexion"), 100 * internal.coordinate("knee_flexion") / (bw * ht))
    assert close(pct.coordinate("knee_anterior"), 100 * internal.coordinate("knee_anterior") / bw)
    assert close(pct.pelvis.generalized_pct[:, :3], 100 * internal.pelvis.force / bw)
    assert external.percent().external


def test_force_plate_threshold_zeroes_low_forces(model):
    rng = np.random.default_rng(6)
    q, v, a = random_motion(model, rng, 4)
    force = np.array([[5.0, -19.0, 2.0], [0, 19.9, 0], [3.0, 20.0, 1.0], [10.0, 500.0, -4.0]])
    cop = rng.normal(size=(4, 3))
    cop[:2] = np.nan  # CoP is meaningless (and ignored) when unloaded
    plate = ForcePlate(force, cop, np.ones(4), body="foot")
    assert plate.loaded.tolist() == [False, False, True, True]
    bare = inverse_dynamics(model, q, v, a)
    res = inverse_dynamics(model, q, v, a, [plate])
    assert np.array_equal(res.tau[:2], bare.tau[:2])
    assert not np.allclose(res.tau[2:], bare.tau[2:])
    point = inverse_dynamics(model, q[2:], v[2:], a[2:], [PointForce("foot", force[2:], cop[2:])])
    # Loaded frames: the plate is a point force plus its free moment about lab Y.
    d_moment = res.ankle.moment[2:] - point.ankle.moment
    for k in range(2):
        d = model.pin_model.createData()
        pin.framesForwardKinematics(model.pin_model, d, q[2 + k])
        R = d.oMf[model.body_frame_ids["foot"]].rotation
        assert close(d_moment[k], -R.T @ [0.0, 1.0, 0.0])


def kneeling(model):
    """Frames: an upright kneel (thigh vertical, knee at 90°, foot plantarflexed), standing, a flat-foot squat."""
    return model.q_from_coordinates(
        {
            "hip_flexion": np.array([0.0, 0.0, 40.0]),
            "knee_flexion": np.array([90.0, 0.0, 80.0]),
            "ankle_flexion": np.array([-30.0, 0.0, 40.0]),
        },
        degrees=True,
        pelvis_position_m=[0.4, 0.9, -0.2],
    )


def test_force_plate_auto_assignment_foot_or_tibia(model):
    q = kneeling(model)
    lm = model.spec.landmarks
    kjc = lab_point(model, q[0], "tibia", np.zeros(3))
    ajc = lab_point(model, q[0], *lm["ankle_joint_centre"])
    below = np.array([0.0, 0.05, 0.0])  # floor 5 cm below the tibial axis
    squat_kjc, squat_ajc = lab_point(model, q[2], "tibia", np.zeros(3)), lab_point(model, q[2], "foot", np.zeros(3))
    sole = lab_point(model, q[2], *lm["heel"])[1] - 0.01  # floor 1 cm below the heel landmark
    squat_heel_line = squat_ajc + (sole - squat_ajc[1]) / (squat_ajc[1] - squat_kjc[1]) * (squat_ajc - squat_kjc)
    cases = [  # (frame, CoP, body)
        (0, 0.5 * (kjc + ajc) - below, "tibia"),  # under the shin
        (0, kjc - below + [0.02, 0, 0], "tibia"),  # under the knee
        (0, lab_point(model, q[0], *lm["toe"]), "foot"),  # toes of a kneel
        (1, lab_point(model, q[1], *lm["heel"]), "foot"),  # standing on the heel
        (1, lab_point(model, q[1], *lm["first_metatarsal_head"]), "foot"),
        (1, lab_point(model, q[1], "foot", [0, lm["heel"][1][1], 0]), "foot"),  # below the AJC, on the tibial axis
        (2, squat_heel_line, "foot"),  # behind the heel, on the tibial axis' extension: segments, not lines
    ]
    frames = [c[0] for c in cases]
    plate = ForcePlate(np.tile([0.0, 400.0, 0.0], (len(cases), 1)), np.stack([c[1] for c in cases]))
    assert assign_force_plate(model, q[frames], plate).tolist() == [c[2] for c in cases]

    q = q[:2]
    plate = ForcePlate(plate.force_n[[0, 3]], plate.cop_m[[0, 3]])
    z = np.zeros((2, model.pin_model.nv))
    auto = inverse_dynamics(model, q, z, z, [plate])
    by_hand = [
        PointForce("tibia", plate.force_n * [[1], [0]], plate.cop_m),
        PointForce("foot", plate.force_n * [[0], [1]], plate.cop_m),
    ]
    assert close(auto.tau, inverse_dynamics(model, q, z, z, by_hand).tau)
    assert close(auto.knee.moment, inverse_dynamics(model, q, z, z, by_hand).knee.moment)
    # Overridden: everything on the foot.
    forced = inverse_dynamics(model, q, z, z, [ForcePlate(plate.force_n, plate.cop_m, body="foot")])
    on_foot = inverse_dynamics(model, q, z, z, [PointForce("foot", plate.force_n, plate.cop_m)])
    assert close(forced.tau, on_foot.tau)
    assert not np.allclose(forced.ankle.moment[0], auto.ankle.moment[0])  # the knee moment is the same either way


def test_clear_errors(model):
    q = kneeling(model)[:2]
    z = np.zeros((2, model.pin_model.nv))
    f, p = np.tile([0.0, 400.0, 0.0], (2, 1)), np.zeros((2, 3))
    with pytest.raises(ValueError, match="no body 'hand'"):
        inverse_dynamics(model, q, z, z, [PointForce("hand", f, p)])
    with pytest.raises(ValueError, match="no body 'patella'"):
        inverse_dynamics(model, q, z, z, [IntersegmentalPair("femur", "patella", f, p)])
    with pytest.raises(ValueError, match="3 frames, but the motion has 2"):
        inverse_dynamics(model, q, z, z, [PointForce("foot", np.vstack([f, f[:1]]), np.zeros((3, 3)))])
    with pytest.raises(ValueError, match="frame counts differ"):
        inverse_dynamics(model, q, z[:1], z)
    with pytest.raises(ValueError, match="frames, 3"):
        PointForce("foot", f[:, :2], p)
    corners = np.array([[0, 0, 0], [0.6, 0, 0], [0.6, 0, 0.4], [0, 0, 0.4]], float)
    inside = np.array([[0.3, 0, 0.2], [0.605, 0, 0.2]])
    ForcePlate(f, inside, corners_m=corners)
    with pytest.raises(ValueError, match=r"plate 2: centre of pressure outside .* frames \[1\]"):
        ForcePlate(f, inside + [[0, 0, 0], [0.1, 0, 0]], corners_m=corners, name="plate 2")
    ForcePlate(f * [[1], [0]], inside + [[0, 0, 0], [1.0, 0, 0]], corners_m=corners)  # unloaded: CoP not checked
    with pytest.raises(ValueError, match=r"frames \[1\]; a plate only pushes"):
        ForcePlate(f * [[1], [-1]], p)
    with pytest.raises(ValueError, match="pelvis quaternion"):
        bad = q.copy()
        bad[:, 3:7] *= 2
        inverse_dynamics(model, bad, z, z)


def test_to_table_holds_every_joint_load_with_its_unit(model):
    rng = np.random.default_rng(8)
    q, v, a = random_motion(model, rng, 3)
    wrenches, _ = random_wrenches(model, q, rng)
    loads = inverse_dynamics(model, q, v, a, wrenches)
    time_s = np.array([0.0, 0.01, 0.02])
    table = loads.to_table(time_s, 100.0, name="trial_id", header={"hkf_source": "test"})
    assert table.name == "trial_id" and table.rate_hz == 100.0 and table.in_degrees is False
    assert table.header["hkf_source"] == "test" and table.header["hkf_loads"].startswith("internal")
    np.testing.assert_array_equal(table.time_s, time_s)
    assert len(table.labels) == 2 * 19 + 4 * 6  # every generalized force in SI and %, then force and moment of each group
    units = dict(zip(table.labels, table.units))
    np.testing.assert_array_equal(table.column("knee_flexion_moment"), loads.coordinate("knee_flexion"))
    np.testing.assert_array_equal(table.column("pelvis_rz_moment"), loads.tau[:, 5])
    np.testing.assert_array_equal(table.column("knee_anterior_force"), loads.coordinate("knee_anterior"))
    np.testing.assert_array_equal(table.column("knee_force_y_tibia"), loads.knee.force[:, 1])
    np.testing.assert_array_equal(table.column("ankle_moment_z_foot"), loads.ankle.moment[:, 2])
    assert (units["knee_flexion_moment"], units["knee_anterior_force"], units["knee_force_y_tibia"]) == ("N·m", "N", "N")
    # normalised columns: 100 × value / (BW × height) for moments, 100 × value / BW for forces
    bw, ht = model.body_weight_n, model.subject.height_m
    np.testing.assert_allclose(table.column("knee_flexion_moment_bwht"), 100 * loads.coordinate("knee_flexion") / (bw * ht))
    np.testing.assert_allclose(table.column("pelvis_ty_force_bw"), 100 * loads.tau[:, 1] / bw)
    assert (units["knee_flexion_moment_bwht"], units["pelvis_ty_force_bw"]) == ("%BW·HT", "%BW")
    assert all(units.values())
    external = inverse_dynamics(model, q, v, a, wrenches, external=True).to_table(time_s, 100.0)
    assert external.header["hkf_loads"].startswith("external")
    np.testing.assert_allclose(external.data, -table.data, atol=1e-9)
