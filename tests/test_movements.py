"""Phases and SYNTHETIC movements (docs/contract.md §11), and the effect of normative contact (docs/contract.md §6, §12)."""

import logging
import math

import numpy as np
import pinocchio as pin
import pytest

from hkf.dynamics import ForcePlate, inverse_dynamics
from hkf.model import build_model
from hkf.movements import MOVEMENTS, POSTURE_SPECS, detect_phases, synthetic_movement

POSTURES = ("HS", "FS", "DK", "PK", "DUK", "PUK")
# Table 6-1: mean change in the peak external knee flexion moment with contact, %BW·HT.
TABLE_6_1 = {"HS": -2.77, "FS": -2.11, "DK": -2.69, "PK": -3.40, "DUK": -5.12, "PUK": -5.29}
log = logging.getLogger(__name__)


@pytest.fixture(scope="module")
def model():
    return build_model(sex="female")


@pytest.fixture(scope="module")
def movements(model):
    return {p: synthetic_movement(model, p) for p in MOVEMENTS}


def external_knee_flexion(model, mv, wrenches):
    """External knee flexion moment (%BW·HT) and the full result."""
    result = inverse_dynamics(model, mv.q, mv.v, mv.a, wrenches, external=True).percent()
    return result.knee.generalized_pct[:, 0], result


def interior(phases, name="static", margin=2):
    """Frames of a phase without ``margin`` frames at each end (finite differences reach across edges)."""
    sl = phases.slice(name)
    return slice(sl.start + margin, sl.stop - margin)


def lab_points(model, q, names):
    pm = model.pin_model
    data = pm.createData()
    out = {n: np.empty((len(q), 3)) for n in names}
    for k, qk in enumerate(q):
        pin.forwardKinematics(pm, data, qk)
        for n in names:
            body, point = model.spec.landmarks[n]
            out[n][k] = data.oMi[model.body_joint_ids[body]].act(np.asarray(point))
    return out


# --- phases --------------------------------------------------------------------------------
@pytest.mark.parametrize("posture", POSTURES)
def test_phase_detection_finds_the_synthetic_phases(model, movements, posture):
    mv = movements[posture]
    knee = mv.q[:, model.q_index["knee_flexion"]]
    found = detect_phases(knee, mv.rate_hz)
    # a minimum-jerk move of Δθ over T s starts at θ'(t) ≈ 30 Δθ t²/T³, slower than the 2°/s rest threshold for
    # t < T √(2 T / (30 Δθ)): ~0.1 s for the 56° of a tall kneel → sitting back, less for the squats
    duration = (mv.phases.static_start - mv.phases.descent_start) / mv.rate_hz
    swing = np.degrees(np.ptp(knee))
    tolerance = math.ceil(duration * math.sqrt(2.0 * duration / (30.0 * swing)) * mv.rate_hz) + 1
    for edge in ("descent_start", "static_start", "ascent_start", "ascent_end"):
        assert abs(getattr(found, edge) - getattr(mv.phases, edge)) <= tolerance, edge
    assert set(found.labels[found.slice("static")]) == {"static"}
    assert found.mask("descent").sum() == found.static_start - found.descent_start


def test_phase_thresholds_are_overridable_and_checked(movements, model):
    mv = movements["FS"]
    knee = mv.q[:, model.q_index["knee_flexion"]]
    default = detect_phases(knee, mv.rate_hz)
    loose = detect_phases(knee, mv.rate_hz, rest_deg_s=8.0)
    assert loose.descent_start > default.descent_start and loose.static_start < default.static_start
    with pytest.raises(ValueError, match="no static plateau"):
        detect_phases(np.radians(np.linspace(0, 150, 100)), 100.0)
    with pytest.raises(ValueError, match="rest_deg_s"):
        detect_phases(knee, mv.rate_hz, rest_deg_s=20.0)
    # a peak passed through, like walking's swing (60° at 1 Hz), is no static phase
    t = np.arange(0, 2, 1 / 60)
    with pytest.raises(ValueError, match="held 0.0"):
        detect_phases(np.radians(30 - 30 * np.cos(2 * np.pi * t)), 60.0)
    static_s = (default.ascent_start - default.static_start) / mv.rate_hz
    with pytest.raises(ValueError, match="less than"):
        detect_phases(knee, mv.rate_hz, min_static_s=static_s + 0.1)
    with pytest.raises(ValueError, match="unknown phase"):
        default.mask("hold")


# --- synthetic movements ------------------------------------------------------------------
@pytest.mark.parametrize("posture", MOVEMENTS)
def test_synthetic_movement_is_labelled_and_consistent(model, movements, posture):
    mv = movements[posture]
    assert mv.synthetic is True and mv.name == f"synthetic_{posture}_female" and "SYNTHETIC" in mv.notes[0]
    n = len(mv.time_s)
    assert mv.q.shape == (n, 20) and mv.v.shape == mv.a.shape == (n, 19)
    assert model.limit_violations(mv.q) == {}
    assert all(isinstance(w, ForcePlate) and w.body in ("foot", "tibia") for w in mv.wrenches_without_contact)
    assert np.allclose(np.diff(mv.q[:, model.q_index["knee_flexion"]]) * mv.rate_hz,
                       0.5 * (mv.v[1:, model.v_index["knee_flexion"]] + mv.v[:-1, model.v_index["knee_flexion"]]),
                       atol=0.05)
    if posture == "WK":
        assert mv.phases is None and mv.contact_pairs == []
        return
    static = mv.phases.slice("static")
    knee = np.degrees(mv.q[static, model.q_index["knee_flexion"]])
    assert knee == pytest.approx(math.degrees(mv.contact.max_angle_rad), abs=1e-9)  # Table 3-2 max angle
    still = interior(mv.phases)
    assert np.abs(mv.v[still]).max() < 1e-9 and np.abs(mv.a[still]).max() < 1e-9


def test_any_subject_and_overrides():
    """Overrides reach the model: the static knee angle between the femur and tibia long axes (Pinocchio
    placements) is the requested 140°, and inverse dynamics finds the rest of the body carrying what the
    right leg does not: the pelvis residual supplies the modelled segments' weight minus 0.8 BW."""
    tall = build_model(sex="male", height_m=1.92, mass_kg=95.0)
    mv = synthetic_movement(tall, "PUK", max_knee_flexion_deg=140.0, right_leg_share=0.8, rate_hz=64.0)
    assert mv.name == "synthetic_PUK_male" and mv.contact.group == "male"
    static = interior(mv.phases)
    pm = tall.pin_model
    data = pm.createData()
    loads = inverse_dynamics(tall, mv.q, mv.v, mv.a, mv.wrenches_without_contact)
    residual_lab = []
    for qk, force in zip(mv.q[static], loads.pelvis.force[static]):
        pin.forwardKinematics(pm, data, qk)
        femur_y, tibia_y = (data.oMi[tall.body_joint_ids[b]].rotation[:, 1] for b in ("femur", "tibia"))
        assert math.degrees(math.acos(femur_y @ tibia_y)) == pytest.approx(140.0, abs=1e-6)
        residual_lab.append(data.oMi[tall.body_joint_ids["pelvis"]].rotation @ force)
    residual_lab = np.array(residual_lab)
    segments_weight = sum(inertia.mass for inertia in pm.inertias) * 9.81
    assert residual_lab[:, 1] == pytest.approx(segments_weight - 0.8 * tall.body_weight_n, rel=1e-9)
    with pytest.raises(ValueError, match="HS, FS, DK, PK, DUK, PUK, WK"):
        synthetic_movement(tall, "squat")


@pytest.mark.parametrize("posture", POSTURES)
def test_supports_stay_on_the_floor_and_carry_the_stated_share(model, movements, posture):
    mv = movements[posture]
    spec = POSTURE_SPECS[posture]
    names = ["heel", "toe", "first_metatarsal_head", "fifth_metatarsal_head", "tibial_tuberosity", "knee_joint_centre"]
    p = lab_points(model, mv.q, names)
    heads = 0.5 * (p["first_metatarsal_head"] + p["fifth_metatarsal_head"])
    # reactions act on the foot's long axis (heel → toe): the heads' midpoint moved onto it, along the lab z axis
    # (the foot's vertical plane through heel and toe is the lab x-y plane here)
    assert np.ptp(p["heel"][:, 2]) < 1e-9 and np.abs(p["toe"][:, 2] - p["heel"][:, 2]).max() < 1e-9
    mth = heads.copy()
    mth[:, 2] = p["heel"][:, 2]
    static = interior(mv.phases)
    plates = {w.body: w for w in mv.wrenches_without_contact}
    vertical = sum(w.force_n[:, 1] for w in plates.values())
    assert vertical[static] == pytest.approx(spec.right_leg_share * model.body_weight_n)
    if spec.support in ("flat_foot", "forefoot"):
        assert set(plates) == {"foot"}
        assert np.ptp(mth, axis=0) == pytest.approx(0.0, abs=1e-9)  # forefoot never moves
        if spec.support == "flat_foot":
            assert np.ptp(p["heel"], axis=0) == pytest.approx(0.0, abs=1e-9) and np.abs(p["heel"][:, 1]).max() < 1e-9
            cop = plates["foot"].cop_m[static]
            assert cop[:, [0, 2]] == pytest.approx(0.5 * (p["heel"] + mth)[static][:, [0, 2]])  # midfoot
        else:
            assert p["heel"][static, 1].min() > 0.05  # heels up
            assert plates["foot"].cop_m[static][:, [0, 2]] == pytest.approx(mth[static][:, [0, 2]])
    else:
        assert set(plates) == {"foot", "tibia"}
        assert np.ptp(p["tibial_tuberosity"], axis=0) == pytest.approx(0.0, abs=1e-9)  # shank fixed on the floor
        knee_cop = plates["tibia"].cop_m
        assert np.abs(knee_cop[:, 1]).max() == 0.0 and np.abs(plates["foot"].cop_m[:, 1]).max() == 0.0
        assert p["tibial_tuberosity"][:, 1].max() < 0.01 + 1e-9  # tuberosity + 1 cm of tissue on the floor
        assert np.all(p["knee_joint_centre"][:, 1] > 0.03)
        share = plates["tibia"].force_n[static, 1] / vertical[static]
        assert np.all((share >= 0.1) & (share <= 0.9))


@pytest.mark.parametrize("posture", POSTURES)
def test_static_posture_gives_plausible_joint_moments(model, movements, posture):
    mv = movements[posture]
    knee, result = external_knee_flexion(model, mv, mv.wrenches_without_contact)
    static = mv.phases.slice("static")
    # External knee flexion moments of deep squats/kneels: a few %BW·HT (0-6 % in Chong 2017, 3-5 % in Pollard
    # 2011); without contact the synthetic postures give 4-7 %.
    assert np.all((knee[static] > 2.0) & (knee[static] < 10.0))
    hip = result.hip.generalized_pct[static, 0]
    assert np.abs(hip).max() < 10.0


KNEELS = ("DK", "PK", "DUK", "PUK")
# Pollard et al. (2011), quoted in thesis §6.4: peak external knee moments of symmetric squatting and kneeling,
# %BW·HT: ab/adduction 0.5-1.3, internal/external rotation 0.25-0.4.
POLLARD_ADDUCTION_BWHT = (0.5, 1.3)
POLLARD_ROTATION_BWHT = (0.25, 0.4)


@pytest.mark.parametrize("posture", KNEELS)
def test_kneeling_shank_lies_on_its_anterior_face(model, movements, posture):
    """The floor pushes the shin along tibia x: < 10 % of the reaction along tibia z (the knee flexion axis)."""
    mv = movements[posture]
    static = interior(mv.phases)
    (knee_plate,) = [w for w in mv.wrenches_without_contact if w.body == "tibia"]
    pm, data = model.pin_model, model.pin_model.createData()
    for k in range(static.start, static.stop, 20):
        pin.forwardKinematics(pm, data, mv.q[k])
        tibia = data.oMi[model.body_joint_ids["tibia"]].rotation
        femur = data.oMi[model.body_joint_ids["femur"]].rotation
        force = tibia.T @ knee_plate.force_n[k]
        assert abs(force[2]) < 0.1 * np.linalg.norm(force)
        assert force[0] < -0.9 * np.linalg.norm(force)  # pushes the anterior face (−x) back up
        assert abs(femur[1, 2]) < 0.05  # the knee flexion axis (femur z) is horizontal


@pytest.mark.parametrize("posture", POSTURES)
def test_off_sagittal_knee_moments_stay_within_published_ranges(model, movements, posture):
    """Peak external knee adduction and rotation moments against Pollard et al. (2011) (thesis §6.4).

    The synthetic leg moves in its own flexion plane with the foot reactions on the foot's long axis, so the
    off-sagittal moments come only from the tuberosity's and the segments' small medio-lateral offsets: the
    squats give ~0, the kneels' rotation moments fall in the published range (the unilateral kneels, 70 % of
    body weight on the right knee instead of 50 %, are bounded by the range scaled by 0.7/0.5), and no
    adduction moment reaches its lower end — a shank lying on its anterior face takes floor reactions
    (nearly) parallel to the knee adduction axis (tibia x), so the range is an upper bound only.
    """
    mv = movements[posture]
    _, result = external_knee_flexion(model, mv, mv.wrenches_without_contact)
    coords = result.knee.coordinates
    adduction = np.abs(result.knee.generalized_pct[:, coords.index("knee_adduction")]).max()
    rotation = np.abs(result.knee.generalized_pct[:, coords.index("knee_rotation")]).max()
    log.info("%s: peak external knee adduction %.2f, rotation %.2f %%BW·HT", posture, adduction, rotation)
    scale = POSTURE_SPECS[posture].right_leg_share / 0.5
    assert adduction <= POLLARD_ADDUCTION_BWHT[1] * scale
    assert rotation <= POLLARD_ROTATION_BWHT[1] * scale
    if posture in ("DK", "PK"):
        assert POLLARD_ROTATION_BWHT[0] <= rotation <= POLLARD_ROTATION_BWHT[1]
    if posture in ("HS", "FS"):
        assert adduction < 0.05 and rotation < 0.05  # the ground reaction lies in the leg's flexion plane


# --- contact effect -----------------------------------------------------------------------
@pytest.mark.parametrize("posture", POSTURES)
def test_normative_contact_lowers_the_peak_knee_moment_and_not_the_hip(model, movements, posture):
    mv = movements[posture]
    without, r0 = external_knee_flexion(model, mv, mv.wrenches_without_contact)
    with_, r1 = external_knee_flexion(model, mv, mv.wrenches_with_contact)
    # docs/contract.md §6 (a): the hip moment is unchanged.
    assert np.abs(r1.hip.moment_pct_bwht - r0.hip.moment_pct_bwht).max() < 1e-9
    assert np.abs(r1.hip.generalized_pct - r0.hip.generalized_pct).max() < 1e-9
    # The change is the moment of the shank-side forces about the knee flexion axis: Σ F·d.
    c = mv.contact
    knee_angle = mv.q[:, model.q_index["knee_flexion"]]
    bwht = model.body_weight_n * model.subject.height_m / 100.0
    expected = sum(c.force(region, knee_angle) * d for region, d in
                   (("thigh_calf", c.tc_cof_m), ("heel_gluteal", c.hg_cof_m))) / bwht
    assert without - with_ == pytest.approx(expected, rel=1e-6, abs=1e-12)
    # ... so the peak external knee flexion moment drops, by less than Table 6-1 reports (see the report).
    drop = without.max() - with_.max()
    log.info("%s: peak external knee flexion %.2f → %.2f %%BW·HT (%.2f; Table 6-1 %.2f)",
             posture, without.max(), with_.max(), -drop, TABLE_6_1[posture])
    assert 0.05 * -TABLE_6_1[posture] < drop <= -TABLE_6_1[posture]


def test_contact_effect_from_the_model_ranks_the_postures_like_table_6_1(model, movements):
    """Inverse dynamics with and without the normative contact: the static-phase drop of the external
    knee flexion moment ranks the postures as Table 6-1's changes do (FS smallest, then HS, the kneels,
    the unilateral kneels largest), and every drop has Table 6-1's sign."""
    drop = {}
    for posture in POSTURES:
        mv = movements[posture]
        without, _ = external_knee_flexion(model, mv, mv.wrenches_without_contact)
        with_, _ = external_knee_flexion(model, mv, mv.wrenches_with_contact)
        drop[posture] = float(np.mean((without - with_)[interior(mv.phases)]))  # %BW·HT
    assert all(d > 0 for d in drop.values())  # contact lowers the external knee flexion moment
    kneel = (drop["DK"], drop["PK"])
    assert drop["FS"] < drop["HS"] < min(kneel)  # FS smallest (Table 6-1: -2.11 vs -2.77 vs -2.69/-3.40)
    assert max(kneel) < min(drop["DUK"], drop["PUK"])  # unilateral kneels largest (-5.12, -5.29)


def test_walking(model, movements):
    mv = movements["WK"]
    (plate,) = mv.wrenches_without_contact
    bw = model.body_weight_n
    assert plate.force_n[:, 1].max() == pytest.approx(1.1 * bw, rel=0.02)
    stance = plate.force_n[:, 1] > 0
    p = lab_points(model, mv.q, ["heel", "first_metatarsal_head", "fifth_metatarsal_head"])
    midfoot = 0.5 * p["heel"] + 0.25 * (p["first_metatarsal_head"] + p["fifth_metatarsal_head"])
    first_stance = stance & (np.arange(len(stance)) < len(stance) // 2)
    assert np.ptp(midfoot[first_stance, 0]) < 0.005  # the stance foot does not slide
    assert np.all(plate.cop_m[stance][:, 1] == 0.0)
    knee, result = external_knee_flexion(model, mv, mv.wrenches_without_contact)
    assert np.abs(knee).max() < 6.0 and np.abs(result.hip.generalized_pct[:, 0]).max() < 10.0
