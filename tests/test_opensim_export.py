"""The exported ``.osim`` in OpenSim itself: it loads, its kinematics are Pinocchio's and its muscle
lengths are hkf's (hkf.opensim_export). Skipped where the ``opensim`` package is not installed
(``pip install opensim``, or hkf's ``opensim`` extra); the XML checks that need no OpenSim are in
``tests/test_opensim_export_xml.py``.

Measured on OpenSim 4.6 (generic male, reference pose with knee flexion 0–170°, hip −20–140°,
ankle ±30–40°, and 158 random poses): straight and via-point paths agree to 7e-16 m; the
patella-routed extensors to 1.3e-10 m (MovingPathPoints sampled every degree) while hkf wraps the
femoral sphere on the short great-circle arc, which OpenSim's WrapSphere also takes; the
cylinder-wrapped ones to 0.25 mm (OpenSim 4.6 finds the helical tangent points iteratively, to
0.1°). From about 150° of knee flexion hkf takes the *long* arc round the sphere for some
extensors (docs/design.md, "Known geometry limits") and OpenSim, which has no such option, the
short one: there the exported lengths are shorter by exactly the arc difference (0.27 mm for one
element at 150°, up to 34 mm at 160–170°), and this file asserts which elements those are.

The last test checks ``OPENSIM_COORDINATE_NAMES`` (OpenSim's names and signs for the coordinates
OpenSim's Gait2354 family shares) on the Gait2354 model of ``../shared/data``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

opensim = pytest.importorskip("opensim", reason="the opensim package is not installed (pip install opensim)")

from hkf.model import COORDINATES, build_model, HkfModel  # noqa: E402
from hkf.muscles import _body_poses, _path_state, element_lengths  # noqa: E402  (path points: no public API)
from hkf.opensim_export import OPENSIM_PELVIS_COORDINATES, opensim_coordinates, osim_muscle_name, write_osim  # noqa: E402
from hkf.urdf_gen.build import with_tibial_torsion  # noqa: E402

GAIT2354 = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim_gait2354_subject01"
STRAIGHT_TOL_M = 1e-9  # same points, same frames: rounding only
PATELLA_TOL_M = 1e-6  # patella pose as SimmSplines through 1° samples of hkf's spline (measured ≤ 1.3e-10 m)
CYLINDER_TOL_M = 1e-3  # OpenSim's iterated helical tangency (measured ≤ 0.25 mm); the 1 mm
LONG_ARC_COUNTS = {}


@pytest.fixture(scope="module")
def generic():
    return build_model()


def _load(model: HkfModel, tmp_path_factory):
    path = write_osim(model, tmp_path_factory.mktemp("osim") / "model.osim")
    om = opensim.Model(str(path))
    state = om.initSystem()
    return om, state


@pytest.fixture(scope="module")
def exported(generic, tmp_path_factory):
    return _load(generic, tmp_path_factory)


def _set(model, om, state, q):
    cs = om.getCoordinateSet()
    for name, value in opensim_coordinates(model, q).items():
        cs.get(name).setValue(state, value, False)
    om.realizePosition(state)


def _random_q(model, rng):
    c = {n: rng.uniform(-0.5, 0.5) for n in COORDINATES if n.endswith(("_adduction", "_rotation"))}
    c.update(hip_flexion=rng.uniform(-0.4, 2.4), knee_flexion=rng.uniform(-0.1, 2.9),
             ankle_flexion=rng.uniform(-0.8, 0.6), **{n: rng.uniform(-0.03, 0.03) for n in ("ankle_tx", "ankle_ty", "ankle_tz")})
    return model.q_from_coordinates(c, pelvis_position_m=rng.normal(size=3), pelvis_quaternion_xyzw=rng.normal(size=4))


def test_model_loads_with_hkf_bodies_coordinates_and_muscles(generic, exported):
    om, _ = exported
    bodies = [om.getBodySet().get(i).getName() for i in range(om.getBodySet().getSize())]
    # knee_rotated: the massless frame between the knee rotations and the tibia's anterior translation
    assert bodies == ["pelvis", "femur", "knee_rotated", "tibia", "foot"]
    assert om.getBodySet().get("knee_rotated").getMass() == 0.0
    coords = [om.getCoordinateSet().get(i).getName() for i in range(om.getCoordinateSet().getSize())]
    assert sorted(coords) == sorted(OPENSIM_PELVIS_COORDINATES + COORDINATES)
    assert om.getMuscles().getSize() == generic.muscles.n_elements == 161
    assert om.getConstraintSet().getSize() == 1
    g = om.getGravity()
    assert [g.get(i) for i in range(3)] == [0.0, -9.81, 0.0]
    total = sum(om.getBodySet().get(i).getMass() for i in range(om.getBodySet().getSize()))
    assert total == pytest.approx(sum(i.mass_kg for i in generic.spec.inertias.values()), rel=1e-12)
    m0 = om.getMuscles().get(osim_muscle_name(generic.muscles.names[0]))
    assert m0.getMaxIsometricForce() == pytest.approx(generic.muscles.max_force_n()[0], rel=1e-12)
    assert m0.getOptimalFiberLength() == pytest.approx(generic.muscles.fibre_length_m[0], rel=1e-12)


def _poses_match(model, om, state, rng, n=6):
    data = model.pin_model.createData()
    worst = 0.0, 0.0
    for _ in range(n):
        q = _random_q(model, rng)
        _set(model, om, state, q)
        pin.framesForwardKinematics(model.pin_model, data, q)
        for body, fid in model.body_frame_ids.items():
            T = om.getBodySet().get(body).getTransformInGround(state)
            R = np.array([[T.R().get(i, j) for j in range(3)] for i in range(3)])
            p = np.array([T.p().get(i) for i in range(3)])
            worst = (max(worst[0], np.abs(p - data.oMf[fid].translation).max()),
                     max(worst[1], np.abs(R - data.oMf[fid].rotation).max()))
    return worst


def test_body_poses_equal_pinocchio(generic, exported):
    om, state = exported
    dp, dR = _poses_match(generic, om, state, np.random.default_rng(14))
    assert dp < 1e-9 and dR < 1e-9


def test_body_poses_equal_pinocchio_with_tibial_torsion(generic, tmp_path_factory):
    """A twisted model: the ankle's parent offset frame turned, its translation axes turned back."""
    A = pin.rpy.rpyToMatrix(0.05, 0.2, -0.1)
    twisted = HkfModel.from_spec(with_tibial_torsion(generic.spec, A))
    om, state = _load(twisted, tmp_path_factory)
    dp, dR = _poses_match(twisted, om, state, np.random.default_rng(15))
    assert dp < 1e-9 and dR < 1e-9


def test_knee_translation_is_coupled_to_flexion(generic, exported):
    om, state = exported
    q = generic.q_from_coordinates({"knee_flexion": 1.2})
    _set(generic, om, state, q)
    assert np.abs(state.getQErr().to_numpy()).max() < 1e-14
    om.getCoordinateSet().get("knee_anterior").setValue(state, 0.0, False)
    om.realizePosition(state)
    assert np.abs(state.getQErr().to_numpy()).max() == pytest.approx(0.03 / np.pi * 1.2, rel=1e-12)


def _long_arc(model, q):
    """hkf's long way round the femoral sphere: (elements,) bool where the short arc would turn against
    −z femur, and (elements,) m by which the long arc is longer than the short one, R·(2π − 2θ), θ the
    angle between the segment's ends seen from the centre (the tangent angles are the same for both arcs)."""
    paths = model.paths
    q = np.atleast_2d(q)
    R, o, _ = _body_poses(model, q, jacobians=False)
    X = _path_state(model, paths, q, R, o).points[0]
    out = np.zeros(model.muscles.n_elements, bool)
    extra = np.zeros(model.muscles.n_elements)
    for s, c in zip(paths.wrap_seg, paths.wrap_centre_point):
        A, B, C = X[paths.seg_a[s]], X[paths.seg_b[s]], X[c]
        ab = B - A
        t = np.clip(np.dot(C - A, ab) / np.dot(ab, ab), 0, 1)
        wraps = np.linalg.norm(A + t * ab - C) < paths.wrap_radius_m
        e = paths.seg_element[s]
        out[e] = wraps and np.dot(np.cross(A - C, B - C), -R[0, 1][:, 2]) < 0
        a, b = (A - C) / np.linalg.norm(A - C), (B - C) / np.linalg.norm(B - C)
        extra[e] = out[e] * paths.wrap_radius_m * (2 * np.pi - 2 * np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))
    return out, extra


POSES = [  # (knee flexion, hip flexion, ankle flexion) degrees, from the reference pose
    (10, 5, 0), (45, 30, -20), (90, 60, 10), (120, 100, -10), (135, 20, 30), (150, 120, 20), (150, 60, 0), (160, 90, 0),
    (165, 130, 10),
]


@pytest.mark.parametrize("knee, hip, ankle", POSES)
def test_muscle_lengths_equal_hkf(generic, exported, knee, hip, ankle):
    om, state = exported
    q = generic.q_reference({"knee_flexion": knee, "hip_flexion": hip, "ankle_flexion": ankle}, degrees=True)
    _set(generic, om, state, q)
    muscles = om.getMuscles()
    got = np.array([muscles.get(osim_muscle_name(n)).getLength(state) for n in generic.muscles.names])
    d = got - element_lengths(generic, q)[0]
    sphere = generic.muscles.wraps_femoral_sphere
    cyl = np.zeros_like(sphere)
    for c in generic.spec.wrap_cylinders:
        cyl[c.elements] = True
    long_arc, extra = _long_arc(generic, q)
    straight = ~sphere & ~cyl
    assert straight.sum() == 161 - 26 - 20
    assert np.abs(d[straight]).max() < STRAIGHT_TOL_M
    assert np.abs(d[cyl]).max() < CYLINDER_TOL_M
    short = sphere & ~long_arc
    if short.any():
        assert np.abs(d[short]).max() < PATELLA_TOL_M
    # hkf's long arc, OpenSim's short one: shorter in OpenSim by exactly the arc difference; only from 150°
    assert np.abs(d[long_arc] + extra[long_arc]).max(initial=0) < PATELLA_TOL_M
    assert (long_arc.sum() > 0) == (knee >= 150)
    LONG_ARC_COUNTS[(knee, hip, ankle)] = int(long_arc.sum()), float(-d[long_arc].min(initial=0))


def test_long_arc_elements_are_counted(generic, exported):
    """The elements that differ: at 150° of knee flexion, those hkf takes the long way round."""
    for pose in POSES:
        if pose not in LONG_ARC_COUNTS:
            test_muscle_lengths_equal_hkf(generic, exported, *pose)
    counts = {k: v[0] for k, v in LONG_ARC_COUNTS.items() if v[0]}
    worst = {k: v[1] for k, v in LONG_ARC_COUNTS.items() if v[0]}
    # of the 26 extensors: 1 at 150° (0.27 mm shorter in OpenSim), 24 at 160° and all at 165° (up to cm)
    assert counts == {(150, 120, 20): 1, (150, 60, 0): 1, (160, 90, 0): 24, (165, 130, 10): 26}
    assert worst[(150, 60, 0)] < 1e-3 < worst[(160, 90, 0)]


def test_opensim_coordinate_names_turn_gait2354_the_same_way():
    """Each mapped coordinate, +0.3 rad in hkf and sign × 0.3 in Gait2354, turns the distal body the same way."""
    from hkf.opensim_export import OPENSIM_COORDINATE_NAMES
    from hkf.coordinates import JOINTS

    path = GAIT2354 / "subject01_simbody.osim"
    if not path.is_file():
        pytest.skip(f"{path} not found (../shared/data)")
    om = opensim.Model(str(path))
    state = om.initSystem()
    bodies = {"hip": ("pelvis", "femur_r"), "knee": ("femur_r", "tibia_r"), "ankle": ("tibia_r", "talus_r")}
    axis = {j.name: np.array(j.axis, float) for j in JOINTS}

    def rotation(body):
        R = om.getBodySet().get(body).getTransformInGround(state).R()
        return np.array([[R.get(i, j) for j in range(3)] for i in range(3)])

    for name, (osim_name, sign) in OPENSIM_COORDINATE_NAMES.items():
        for value in (0.0, sign * 0.3):
            om.getCoordinateSet().get(osim_name).setValue(state, value, False)
            om.realizePosition(state)
            parent, child = bodies[name.split("_")[0]]
            R = rotation(parent).T @ rotation(child)
            if value == 0.0:
                R0 = R
        rotvec = pin.log3(R0.T @ R)
        assert np.linalg.norm(rotvec) == pytest.approx(0.3, rel=1e-9)
        cos = rotvec @ axis[name] / 0.3
        assert cos > (0.97 if name == "ankle_flexion" else 1 - 1e-9), (name, osim_name, rotvec)
        om.getCoordinateSet().get(osim_name).setValue(state, 0.0, False)
