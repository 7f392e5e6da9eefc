"""Wrap cylinders of the muscle paths (docs/contract.md §8, models/wrap_surfaces.csv).

The shortest path over one side of a cylinder, its exact (envelope-theorem)
derivatives including the reaction on the moving cylinder, continuity across
the wrap / no-wrap transition, the model data and the sidecar round trip.
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hkf.model import build_model
from hkf.modeldata import ModelDataError, load_wrap_surfaces
from hkf.muscles import (
    _body_poses, _cylinder_wrap, _path_state, element_lengths, knee_crossing_lines, moment_arms, path_moment_arms,
)
from hkf.testing import random_configurations
from hkf.urdf_gen.spec import ModelSpec

Z = np.array([[0.0, 0.0, 1.0]])
R = 0.025


def wrap(A, B, C=np.zeros((1, 3)), axis=Z, radius=R, sense=1.0):
    return _cylinder_wrap(np.atleast_2d(A), np.atleast_2d(B), C, axis, radius, sense)


def brute_force_length(A, B, radius, sense):
    """Shortest valid path over a grid of contact angles, z solved by unrolling (independent of the code)."""
    ang = np.linspace(-np.pi, np.pi, 1441)
    T = radius * np.stack([np.cos(ang), np.sin(ang)], 1)
    a2, b2 = A[:2], B[:2]
    # a tangent segment may not cut into the cylinder: (P − T)·n ≥ 0 at its contact point
    ok_a = np.einsum("ij,ij->i", a2 - T, T) >= -1e-12
    ok_b = np.einsum("ij,ij->i", b2 - T, T) >= -1e-12
    da = np.where(ok_a, np.linalg.norm(T - a2, axis=1), np.inf)
    db = np.where(ok_b, np.linalg.norm(T - b2, axis=1), np.inf)
    arc = radius * np.mod(sense * (ang[None, :] - ang[:, None]), 2 * np.pi)  # from T1 (row) to T2 (col) in sense
    plane = da[:, None] + arc + db[None, :]
    return float(np.sqrt(plane.min() ** 2 + (B[2] - A[2]) ** 2))


@pytest.mark.parametrize("A, B, sense", [
    ([-0.01, 0.20, 0.03], [0.00, -0.06, -0.01], 1.0),   # passes behind (−x) going down: wraps
    ([0.01, 0.20, 0.00], [0.015, -0.08, 0.04], 1.0),    # straight line anterior of the axis: long way round
    ([0.03, 0.15, -0.02], [-0.03, -0.10, 0.02], -1.0),  # other sense
])
def test_cylinder_wrap_is_the_shortest_path(A, B, sense):
    A, B = np.array(A), np.array(B)
    length, gA, gB, T1, T2, wrapped = wrap(A, B, sense=sense)
    assert wrapped[0]
    assert length[0] > np.linalg.norm(B - A)
    assert length[0] == pytest.approx(brute_force_length(A, B, R, sense), rel=2e-4)
    assert np.linalg.norm(T1[0, :2]) == pytest.approx(R) and np.linalg.norm(T2[0, :2]) == pytest.approx(R)
    moment = -np.cross(T1[0], gA[0]) - np.cross(T2[0], gB[0])
    assert abs(moment @ Z[0]) < 1e-12  # turning the cylinder about its own axis changes nothing


def test_no_wrap_when_the_segment_clears_the_constrained_side():
    A, B = np.array([-0.04, 0.2, 0.0]), np.array([-0.03, -0.1, 0.02])  # 3+ cm behind the axis
    length, gA, gB, T1, T2, wrapped = wrap(A, B)
    assert not wrapped[0]
    assert length[0] == pytest.approx(np.linalg.norm(B - A))
    assert np.allclose(gB[0], (B - A) / np.linalg.norm(B - A))
    assert np.allclose(T1[0], A) and np.allclose(T2[0], B)


def test_derivatives_are_exact_including_the_moving_cylinder():
    rng = np.random.default_rng(0)
    A = np.array([-0.012, 0.21, 0.02])
    B = np.array([0.004, -0.09, -0.015])
    C = np.array([0.001, 0.002, -0.003])
    axis = np.array([0.1, -0.05, 1.0]) / np.linalg.norm([0.1, -0.05, 1.0])

    def L(A_, B_, C_, axis_):
        return _cylinder_wrap(A_[None], B_[None], C_[None], axis_[None], R, 1.0)[0][0]

    length, gA, gB, T1, T2, wrapped = _cylinder_wrap(A[None], B[None], C[None], axis[None], R, 1.0)
    assert wrapped[0]
    moment = (-np.cross(T1 - C, gA) - np.cross(T2 - C, gB))[0]  # reaction moment of the cylinder about C
    h = 1e-7
    for k in range(3):
        e = np.eye(3)[k] * h
        assert (L(A + e, B, C, axis) - L(A - e, B, C, axis)) / (2 * h) == pytest.approx(gA[0, k], abs=1e-7)
        assert (L(A, B + e, C, axis) - L(A, B - e, C, axis)) / (2 * h) == pytest.approx(gB[0, k], abs=1e-7)
        # translating the cylinder: force −(gA + gB)
        assert (L(A, B, C + e, axis) - L(A, B, C - e, axis)) / (2 * h) == pytest.approx(-(gA + gB)[0, k], abs=1e-7)
    for _ in range(3):  # rotating the cylinder about C by ω: dl = M·ω
        w = rng.normal(size=3)
        w *= h / np.linalg.norm(w)
        Rp, Rm = pin.exp3(w), pin.exp3(-w)
        fd = (L(A, B, C, Rp @ axis) - L(A, B, C, Rm @ axis)) / (2 * h)
        assert fd == pytest.approx(moment @ w / h, abs=1e-7)


def test_length_and_gradient_are_continuous_across_the_transition():
    """Slide the insertion so the straight segment sweeps from clear to wrapped (and past the axis)."""
    x = np.linspace(-0.06, 0.04, 4001)
    A = np.tile([-0.02, 0.2, 0.0], (len(x), 1))
    B = np.stack([x, np.full_like(x, -0.08), np.full_like(x, 0.01)], 1)
    C, axis = np.zeros_like(A), np.tile(Z[0], (len(x), 1))
    length, gA, gB, _, _, wrapped = _cylinder_wrap(A, B, C, axis, R, 1.0)
    assert wrapped.any() and (~wrapped).any()
    step = x[1] - x[0]
    assert np.abs(np.diff(length)).max() < 1.01 * step  # |∂l/∂B| ≤ 1: no jump
    assert np.abs(np.diff(gB, axis=0)).max() < 0.01  # gradient continuous (C¹ path length)


@pytest.fixture(scope="module", params=["male", "female"])
def model(request):
    return build_model(sex=request.param)




def cylinder_wrap_mask(m, q):
    paths = m.paths
    Rb, o, _ = _body_poses(m, q, False)
    X = _path_state(m, paths, q, Rb, o).points
    masks = []
    for s, c, p, r, sense in zip(paths.cyl_seg, paths.cyl_centre_point, paths.cyl_axis_point,
                                 paths.cyl_radius_m, paths.cyl_sense):
        axis = (X[:, p] - X[:, c]) / r
        masks.append(_cylinder_wrap(X[:, paths.seg_a[s]], X[:, paths.seg_b[s]], X[:, c], axis, r, sense)[-1])
    return np.array(masks)  # (K, frames)


@pytest.mark.slow
def test_model_moment_arms_are_exact_through_wrapping_transitions(model):
    q = random_configurations(model, 40, seed=11)
    mask = cylinder_wrap_mask(model, q)
    assert mask.any(axis=1).sum() >= 3 and (~mask).any(axis=1).all()  # several elements both wrap and not
    pm = model.pin_model
    exact = path_moment_arms(model, q)
    h = 1e-6
    for j in range(pm.nv):
        dv = np.zeros(pm.nv)
        dv[j] = h
        lp = element_lengths(model, np.array([pin.integrate(pm, x, dv) for x in q]))
        lm = element_lengths(model, np.array([pin.integrate(pm, x, -dv) for x in q]))
        assert np.abs(exact[:, :, j] + (lp - lm) / (2 * h)).max() < 1e-6, j


@pytest.mark.slow
def test_model_path_length_is_continuous_in_knee_flexion(model):
    """0.05° steps from −10° to 165°: a wrapping element's length changes by < 0.1 mm per step."""
    th = np.linspace(-10.0, 165.0, 3501)
    lengths = element_lengths(model, model.q_reference({"knee_flexion": th}, degrees=True))
    wrapping = sorted({i for c in model.spec.wrap_cylinders for i in c.elements})
    assert np.abs(np.diff(lengths[:, wrapping], axis=0)).max() < 1e-4


def test_gastrocnemius_wraps_near_extension_only(model):
    names = model.muscles.names
    q = model.q_reference({"knee_flexion": np.array([0.0, 90.0])}, degrees=True)
    paths = model.paths
    mask = cylinder_wrap_mask(model, q)
    gm = [k for k, s in enumerate(paths.cyl_seg) if names[paths.seg_element[s]].startswith("Gastrocnemius")]
    assert mask[gm, 0].all() and not mask[gm, 1].any()


@pytest.mark.parametrize("knee_deg", [0.0, 10.0, 40.0])
def test_tibial_free_body_sees_the_wrapped_line_of_action(model, knee_deg):
    """Virtual work: a wrapped flexor's knee generalized forces equal those of its
    knee_crossing_lines force on the shank (independent Pinocchio RNEA with fext)."""
    q = model.q_reference({"knee_flexion": knee_deg, "knee_adduction": 2.0}, degrees=True)[None]
    arms = moment_arms(model, q)
    point, force = knee_crossing_lines(model, q)
    pm = model.pin_model
    d = pm.createData()
    zero = np.zeros(pm.nv)
    pin.forwardKinematics(pm, d, q[0])
    cols = [model.v_index[c] for c in ("knee_flexion", "knee_adduction", "knee_rotation", "knee_anterior")]
    wrapped = cylinder_wrap_mask(model, q)[:, 0]
    paths = model.paths
    elements = paths.seg_element[paths.cyl_seg[wrapped]]
    assert elements.size
    for e in elements:
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        fext[model.body_joint_ids["tibia"]] = pin.Force(force[0, e], np.cross(point[0, e], force[0, e]))
        tau = -(pin.rnea(pm, d, q[0], zero, zero, fext) - pin.rnea(pm, d, q[0], zero, zero))
        assert np.allclose(tau[cols], arms[0, e, cols], atol=1e-9), model.muscles.names[e]


def test_semitendinosus_cylinder_replaces_its_first_via_points(model, tmp_path):
    """The tibial cylinder through Appendix A via points 1–4 takes over via points 1–3: they lie
    on its surface (same course at the cadaver pose), and in flexion the tendon lifts off."""
    import shutil

    import hkf.modeldata as md
    from hkf.urdf_gen.build import build_model_spec

    src = Path(md.data_path("landmarks.csv")).parent
    for f in src.glob("*.csv"):
        shutil.copy(f, tmp_path / f.name)
    rows = (src / "wrap_surfaces.csv").read_text().splitlines(keepends=True)
    (tmp_path / "wrap_surfaces.csv").write_text("".join(r for r in rows if not r.startswith("semitendinosus")))
    raw = build_model_spec(model.subject, md.load_donor_model(tmp_path))  # Appendix A path, no tibial cylinder
    i = model.muscles.names.index("Semitendinosus 1")
    assert [b for b, _ in raw.muscles.paths[i]][1:4] == ["tibia"] * 3
    path = model.muscles.paths[i]
    assert len(path) == len(raw.muscles.paths[i]) - 3
    assert all(np.allclose(p, r) for (_, p), (_, r) in zip(path[1:], raw.muscles.paths[i][4:]))
    cyl = {c.name: c for c in model.spec.wrap_cylinders}["semitendinosus_tibial_condyle"]
    assert cyl.body == "tibia" and cyl.elements == [i]
    for _, p in raw.muscles.paths[i][1:4]:
        d = p - cyl.centre_m
        assert np.linalg.norm(d - (d @ cyl.axis) * cyl.axis) == pytest.approx(cyl.radius_m, abs=0.002)
    q = model.q_reference({"knee_flexion": np.array([0.0, 90.0])}, degrees=True)
    paths = model.paths
    k = list(paths.seg_element[paths.cyl_seg]).index(i)
    assert cylinder_wrap_mask(model, q)[k].tolist() == [True, False]  # on the condyle at 0°, off it at 90°
    arm = moment_arms(model, q)[:, i, model.v_index["knee_flexion"]]
    assert 0.024 < arm[0] < 0.03 and arm[1] > 0.045  # lifted off: 4.9 cm at 90° (2.5 with via point 1)


def test_cylinder_is_placed_from_the_scaled_landmarks(model):
    cyl = {c.name: c for c in model.spec.wrap_cylinders}["posterior_condyles"]
    lm = model.spec.landmarks
    assert cyl.body == "femur"
    assert np.allclose(cyl.centre_m, lm["knee_joint_centre"][1])
    ep = lm["lateral_epicondyle"][1] - lm["medial_epicondyle"][1]
    assert np.allclose(cyl.axis, ep / np.linalg.norm(ep))
    scale = np.sqrt(np.prod(model.spec.scale_factors["femur"][:2]))
    assert cyl.radius_m == pytest.approx(0.025 * scale, rel=0.02)
    assert {model.muscles.names[i].split(" ")[0] for i in cyl.elements} >= {"Gastrocnemius", "Semimembranosus"}


def test_sidecar_round_trip_keeps_the_cylinders(male_spec):
    back = ModelSpec.from_json(male_spec.to_json())
    assert len(back.wrap_cylinders) == len(male_spec.wrap_cylinders) > 0
    for a, b in zip(back.wrap_cylinders, male_spec.wrap_cylinders):
        assert (a.name, a.body, a.sense, a.elements) == (b.name, b.body, b.sense, b.elements)
        assert np.allclose(a.centre_m, b.centre_m) and np.allclose(a.axis, b.axis) and a.radius_m == b.radius_m


@pytest.fixture(scope="module")
def male_spec():
    return build_model(sex="male").spec


def _write(tmp_path, text):
    import hkf.modeldata as md

    for f in Path(md.data_path("landmarks.csv")).parent.glob("*.csv"):
        (tmp_path / f.name).write_text(f.read_text())
    (tmp_path / "wrap_surfaces.csv").write_text(text)
    return tmp_path


HEADER = "surface,segment,centre_landmark,axis_from,axis_to,radius_cm,sense,muscles,derivation\n"


@pytest.mark.parametrize("row, message", [
    ("c,4,no_such,medial_epicondyle,lateral_epicondyle,2.5,1,Gracilis,x\n", "centre_landmark 'no_such'"),
    ("c,2,knee_joint_centre,medial_epicondyle,lateral_epicondyle,2.5,1,Gracilis,x\n", "not on segment 2"),
    ("c,4,knee_joint_centre,medial_epicondyle,lateral_epicondyle,25,1,Gracilis,x\n", "radius_cm"),
    ("c,4,knee_joint_centre,medial_epicondyle,lateral_epicondyle,2.5,0,Gracilis,x\n", "sense"),
    ("c,4,knee_joint_centre,medial_epicondyle,medial_epicondyle,2.5,1,Gracilis,x\n", "less than 1 mm"),
    ("c,4,knee_joint_centre,medial_epicondyle,lateral_epicondyle,2.5,1,,x\n", "no muscles"),
])
def test_wrap_surface_file_errors_name_the_row(tmp_path, row, message):
    with pytest.raises(ModelDataError, match="line 2") as err:
        load_wrap_surfaces(_write(tmp_path, HEADER + row))
    assert message in str(err.value)


@pytest.mark.parametrize("replaces, muscles, message", [
    ("Semitendinosus:1-9", "Semitendinosus", "outside the 7 via points"),
    ("Nope:1-2", "Semitendinosus", "names no partition"),
    ("Semitendinosus:2", "Semitendinosus", "is not 'PARTITION:FIRST-LAST'"),
    ("Semitendinosus:1-3", "Gracilis", "does not wrap this surface"),
])
def test_replaced_via_points_are_checked(tmp_path, replaces, muscles, message):
    header = HEADER.replace(",derivation", ",replaces_vias,derivation")
    row = f"c,2,semitendinosus_wrap_centre,medial_tibial_plateau,lateral_tibial_plateau,3.4,1,{muscles},{replaces},x\n"
    with pytest.raises(ModelDataError, match="line 2") as err:
        load_wrap_surfaces(_write(tmp_path, header + row))
    assert message in str(err.value)


def test_a_muscle_wraps_at_most_one_cylinder(tmp_path):
    row = "c{},4,knee_joint_centre,medial_epicondyle,lateral_epicondyle,2.5,1,Gracilis,x\n"
    with pytest.raises(ModelDataError, match="line 3.*already wraps"):
        load_wrap_surfaces(_write(tmp_path, HEADER + row.format(1) + row.format(2)))
