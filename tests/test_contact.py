"""Intersegmental contact (docs/contract.md §7): Table 3-2 norms, Table 3-4 regressions, measured contact.

Reference numbers are typed here from the thesis, independently of
``models/contact_norms.csv`` and ``models/contact_regressions.csv``.
"""

import math

import numpy as np
import pytest

from hkf.contact import (
    SHEET_FORCE_FACTOR,
    ContactAnthropometrics,
    MeasuredContact,
    angle_bins,
    contact_regression,
    load_contact_norms,
    normative_contact,
    resample_contact,
)
from hkf.dynamics import joint_placements
from hkf.model import build_model

# Table 3-2: onset, max angle (deg), total, TC force (N), TC CoF (mm), TC area (cm²), HG force (N), HG CoF (mm),
# HG area (cm²); None where the table has "-".
TABLE_3_2 = {
    ("HS", "female"): (126.0, 153.0, 68.47, 68.47, 60, 92.14, None, None, None),
    ("HS", "male"): (123.9, 146.2, 78.91, 78.91, 54, 88.79, None, None, None),
    ("HS", "total"): (125.0, 149.6, 73.59, 73.59, 57, 90.49, None, None, None),
    ("FS", "female"): (130.6, 152.8, 42.54, 42.54, 58, 75.75, None, None, None),
    ("FS", "male"): (125.5, 145.9, 60.37, 60.37, 48, 78.51, None, None, None),
    ("FS", "total"): (128.1, 149.5, 51.07, 51.07, 53, 77.07, None, None, None),
    ("DK", "female"): (124.1, 155.2, 114.88, 113.36, 71, 121.57, 6.51, 343, 3.93),
    ("DK", "male"): (119.9, 148.2, 122.65, 122.34, 63, 120.98, None, None, None),
    ("DK", "total"): (122.1, 151.8, 118.63, 117.69, 67, 121.29, 6.51, 343, 3.93),
    ("PK", "female"): (121.1, 156.0, 105.16, 99.44, 62, 110.92, 14.28, 306, 8.44),
    ("PK", "male"): (118.2, 149.2, 123.88, 118.98, 61, 120.43, 12.48, 326, 8.91),
    ("PK", "total"): (119.7, 152.7, 114.20, 108.88, 62, 115.51, 13.42, 315, 8.67),
    ("DUK", "female"): (125.9, 155.3, 201.49, 196.28, 82, 155.61, 11.17, 333, 5.81),
    ("DUK", "male"): (122.7, 147.2, 178.00, 176.56, 67, 137.33, 10.11, 340, 7.01),
    ("DUK", "total"): (124.3, 151.4, 190.15, 186.76, 75, 146.78, 10.93, 335, 6.08),
    ("PUK", "female"): (121.0, 152.9, 167.54, 155.34, 60, 121.24, 24.39, 306, 9.67),
    ("PUK", "male"): (118.8, 146.7, 171.44, 162.30, 60, 127.92, 23.27, 330, 10.56),
    ("PUK", "total"): (119.9, 149.9, 169.42, 158.70, 60, 124.46, 23.92, 316, 10.05),
}

# A worked example for Table 3-4 (predictors in the table's units).
EXAMPLE = ContactAnthropometrics(height_m=1.75, mass_kg=70.0, mid_thigh_circumference_m=0.52,
                                 distal_thigh_circumference_m=0.40, distal_shank_circumference_m=0.21,
                                 shank_length_m=0.40, thigh_skinfold_mm=20.0)


@pytest.fixture(scope="module")
def model():
    return build_model(sex="female")


def flexion_trial(model, knee_deg):
    """q of a flexion-only motion of the anatomical leg (q_reference)."""
    knee_deg = np.asarray(knee_deg, float)
    return model.q_reference({"knee_flexion": knee_deg, "hip_flexion": 0.8 * knee_deg,
                              "ankle_flexion": 0.2 * knee_deg}, degrees=True)


# --- Table 3-2 -------------------------------------------------------------------------------
@pytest.mark.parametrize("key", sorted(TABLE_3_2))
def test_normative_values_reproduce_table_3_2_at_max_angle(model, key):
    posture, group = key
    onset, max_angle, total, tc, tc_cof, tc_area, hg, hg_cof, hg_area = TABLE_3_2[key]
    c = normative_contact(model, posture, group=group)
    at_max = math.radians(max_angle)
    assert math.degrees(c.onset_rad) == pytest.approx(onset, rel=1e-12)
    assert math.degrees(c.max_angle_rad) == pytest.approx(max_angle, rel=1e-12)
    assert c.force("thigh_calf", at_max) == pytest.approx(tc, rel=1e-12)
    assert 1e3 * c.tc_cof_m == pytest.approx(tc_cof, rel=1e-12)
    assert 1e4 * c.tc_area_m2 == pytest.approx(tc_area, rel=1e-12)
    assert c.total_force_n == pytest.approx(total, rel=1e-12)
    if hg is None:
        assert c.regions == ("thigh_calf",)
        assert c.force("heel_gluteal", at_max) == 0.0
    else:
        assert c.regions == ("thigh_calf", "heel_gluteal")
        assert c.force("heel_gluteal", at_max) == pytest.approx(hg, rel=1e-12)
        assert 1e3 * c.hg_cof_m == pytest.approx(hg_cof, rel=1e-12)
        assert 1e4 * c.hg_area_m2 == pytest.approx(hg_area, rel=1e-12)
    # 0 up to the onset, linear ramp, held beyond the max angle
    below = np.radians([0.0, 90.0, onset - 0.01, onset])
    assert np.all(c.force("thigh_calf", below) == 0.0) and np.all(c.force("heel_gluteal", below) == 0.0)
    assert c.force("thigh_calf", math.radians(0.5 * (onset + max_angle))) == pytest.approx(0.5 * tc, rel=1e-12)
    assert c.force("thigh_calf", math.radians(max_angle + 10)) == pytest.approx(tc, rel=1e-12)


def test_norm_file_keeps_sd_and_footnotes():
    norms = load_contact_norms()
    assert norms[("DUK", "male")].sd["tc_force_n"] == 109.07
    assert norms[("PUK", "total")].sd["hg_cof_mm"] == 23
    assert norms[("HS", "female")].sd["onset_deg"] == 7.9
    assert (norms[("FS", "female")].tc_n, norms[("FS", "male")].tc_n) == (12, 11)  # footnote 1
    assert [norms[(p, "female")].hg_n for p in ("DK", "PK", "DUK", "PUK")] == [7, 12, 15, 14]  # footnotes 2-5
    assert all("Table 3-2" in row.source for row in norms.values())


def test_dataset_and_heel_gluteal_options(model):
    table = normative_contact(model, "PK", group="male")
    sheet = normative_contact(model, "PK", group="male", dataset="sheet")
    assert sheet.tc_force_n == pytest.approx(SHEET_FORCE_FACTOR * 118.98)
    assert sheet.hg_force_n == pytest.approx(SHEET_FORCE_FACTOR * 12.48)
    assert sheet.max_angle_rad == table.max_angle_rad and "sheet" in sheet.provenance["tc_force"]
    assert "thigh-mounted sensor" in table.provenance["tc_force"]
    # "expected": HG mean × share of participants with HG contact; then TC + HG gives the Table 3-2 total.
    for posture, group, total in (("DK", "female", 114.88), ("PK", "female", 105.16), ("PK", "male", 123.88)):
        c = normative_contact(model, posture, group=group, heel_gluteal="expected")
        assert c.tc_force_n + c.hg_force_n == pytest.approx(total, abs=0.02)
    assert normative_contact(model, "PK", heel_gluteal="none").regions == ("thigh_calf",)
    quadratic = normative_contact(model, "PK", ramp_exponent=2.0)
    assert quadratic.ramp(0.5 * (quadratic.onset_rad + quadratic.max_angle_rad)) == pytest.approx(0.25)


def test_group_defaults_to_the_subject_sex():
    male = build_model(sex="male")
    assert normative_contact(male, "HS").tc_force_n == 78.91
    assert normative_contact(male, "HS", group="total").tc_force_n == 73.59


@pytest.mark.parametrize("call", [
    lambda m: normative_contact(m, "XK"),
    lambda m: contact_regression("max_angle", "squat", EXAMPLE),
])
def test_unknown_posture_lists_valid_ones(model, call):
    with pytest.raises(ValueError, match="HS, FS, DK, PK, DUK, PUK"):
        call(model)


# --- Table 3-4 -------------------------------------------------------------------------------
def test_table_3_4_worked_example():
    # Max angle (deg), by hand from Table 3-4 with mass 70 kg, BMI 70/1.75², mid/distal thigh circumference
    # 0.52/0.40 m, thigh skinfold 20 mm, shank length 0.40 m, distal shank circumference 0.21 m:
    squat = 128.03 - 0.69 * 70 + 0.13 * 20 + 106.59 * 0.40 + 116.28 * 0.21  # = 149.3848
    kneel = 128.99 - 0.67 * 70 + 11.15 * 0.52 + 0.13 * 20 + 122.63 * 0.40 + 61.65 * 0.21  # = 152.4865
    unilateral = 123.01 - 0.69 * 70 + 19.00 * 0.52 + 0.09 * 20 + 162.12 * 0.40  # = 151.238
    assert (squat, kneel, unilateral) == pytest.approx((149.3848, 152.4865, 151.238), abs=1e-9)
    for posture, expected in (("HS", squat), ("FS", squat), ("DK", kneel), ("PK", kneel),
                              ("DUK", unilateral), ("PUK", unilateral)):
        assert math.degrees(contact_regression("max_angle", posture, EXAMPLE)) == pytest.approx(expected, abs=1e-9)
    # TC CoF (mm) with the estimated max angle as predictor:
    cof = {"HS": 56.948804, "DK": 66.093525, "DUK": 71.10263428571429}
    for posture, expected in cof.items():
        assert 1e3 * contact_regression("tc_cof", posture, EXAMPLE) == pytest.approx(expected, abs=1e-6)
    # ... or with a measured max angle of 150°: −205.33 + 239.61·0.21 + 1.45·150
    measured = contact_regression("tc_cof", "PK", EXAMPLE, max_angle_rad=math.radians(150.0))
    assert 1e3 * measured == pytest.approx(62.4881, abs=1e-9)


def test_normative_contact_from_regressions(model):
    c = normative_contact(model, "DUK", anthropometrics=EXAMPLE, regression=True)
    assert math.degrees(c.max_angle_rad) == pytest.approx(151.238, abs=1e-9)
    assert 1e3 * c.tc_cof_m == pytest.approx(71.10263428571429, abs=1e-6)
    assert c.tc_force_n == 196.28 and math.degrees(c.onset_rad) == 125.9  # still Table 3-2
    assert "Table 3-4" in c.provenance["max_angle"] and "Table 3-4" in c.provenance["tc_cof"]


def test_default_anthropometrics_scale_table_3_1():
    from hkf.urdf_gen.subject import Subject

    mean = ContactAnthropometrics.for_subject(Subject(sex="female", height_m=1.63, mass_kg=61.67))
    assert (mean.mid_thigh_circumference_m, mean.distal_thigh_circumference_m, mean.shank_length_m,
            mean.distal_shank_circumference_m, mean.thigh_skinfold_mm) == pytest.approx((0.51, 0.39, 0.37, 0.20, 32))
    tall = ContactAnthropometrics.for_subject(Subject(sex="female", height_m=1.956, mass_kg=61.67 * 1.2),
                                              thigh_skinfold_mm=25.0)
    assert tall.shank_length_m == pytest.approx(0.37 * 1.2)
    assert tall.mid_thigh_circumference_m == pytest.approx(0.51)  # same mass per height
    assert tall.thigh_skinfold_mm == 25.0 and "thigh_skinfold_mm" not in tall.defaulted
    male = Subject(sex="male", height_m=1.8, mass_kg=80, anthropometrics={"shank_length_m": 0.43})
    given = ContactAnthropometrics.for_subject(male)
    assert given.shank_length_m == 0.43 and "shank_length_m" not in given.defaulted
    with pytest.raises(ValueError, match="mid_thigh_circumference_m"):
        ContactAnthropometrics.for_subject(male, mid_thigh_circumference_m=52.0)  # cm, not m
    with pytest.raises(TypeError, match="unknown contact anthropometrics"):
        ContactAnthropometrics.for_subject(male, calf_girth_m=0.3)


# --- centre of force ---------------------------------------------------------------------------
@pytest.mark.parametrize("posture", ["HS", "FS", "DK", "PK", "DUK", "PUK"])
def test_cof_on_posterior_thigh_surface(model, posture):
    c = normative_contact(model, posture, anthropometrics=EXAMPLE)
    depth = (0.52 + 0.40) / (4 * math.pi)  # Figure 3.6: midpoint of the mid- and distal-thigh posterior points
    assert c.depth_m == pytest.approx(depth)
    kjc = np.asarray(model.spec.landmarks["knee_joint_centre"][1])
    axis = -kjc / np.linalg.norm(kjc)  # KJC → HJC (femur origin)
    for region, distance in (("thigh_calf", c.tc_cof_m), ("heel_gluteal", c.hg_cof_m)):
        if region not in c.regions:
            continue
        r = c.centre(model, region) - kjc
        assert c.centre(model, region)[0] < 0  # posterior
        assert r @ axis == pytest.approx(distance, abs=1e-12)
        assert np.linalg.norm(r - (r @ axis) * axis) == pytest.approx(depth, abs=1e-12)
    normal = c.normal(model)
    assert normal @ axis == pytest.approx(0.0, abs=1e-12) and normal[0] < -0.99
    # In the lab: the force on the tibia points out of the back of the thigh, and the moment
    # of the shank-side force about the KJC is F·d along the femur z axis (an extension moment).
    q = flexion_trial(model, [c.max_angle_rad * 180 / math.pi])
    (pair,) = [p for p in c.pairs(model, q) if p.body_b == "tibia"]
    rotation, translation = joint_placements(model.pin_model, q, [model.body_joint_ids["femur"]])
    femur_r, kjc_lab = rotation[0, 0], translation[0, 0] + rotation[0, 0] @ kjc
    assert femur_r[:, 0] @ pair.force_on_b_n[0] == pytest.approx(-c.tc_force_n)
    moment = np.cross(pair.point_m[0] - kjc_lab, pair.force_on_b_n[0])
    assert femur_r.T @ moment == pytest.approx([0.0, 0.0, c.tc_force_n * c.tc_cof_m], abs=1e-9)


# --- measured contact ----------------------------------------------------------------------------
def measured(angles_deg, force, **kw):
    n = len(force)
    centre = kw.pop("centre", np.tile([-0.07, -0.30, 0.0], (n, 1)))
    normal = kw.pop("normal", np.tile([-1.0, 0.0, 0.0], (n, 1)))
    return MeasuredContact("thigh_calf", force, centre, normal, knee_flexion_rad=np.radians(angles_deg),
                           source=kw.pop("source", "test sensor"), **kw)


def test_angle_bins_average_per_quarter_degree_and_drop_ascent():
    descent = [100.0, 100.1, 100.2, 100.3, 100.4, 100.6, 100.62, 100.7]
    ascent = [100.6, 100.3, 100.0]
    force = [10, 20, 30, 50, 60, 70, 80, 90] + [999, 999, 999]
    centre = np.zeros((11, 3))
    centre[:, 1] = [-0.30, -0.32, -0.30, -0.30, -0.29, -0.30, -0.31, -0.30, 0.0, 0.0, 0.0]
    normal = np.tile([-1.0, 0.0, 0.0], (11, 1))
    normal[1] = [-0.6, 0.8, 0.0]
    binned = angle_bins(measured(descent + ascent, force, centre=centre, normal=normal))
    # round(θ / 0.25) · 0.25: 100.0 {100.0, 100.1}, 100.25 {100.2, 100.3}, 100.5 {100.4, 100.6, 100.62}, 100.75 {100.7}
    assert np.degrees(binned.knee_flexion_rad) == pytest.approx([100.0, 100.25, 100.5, 100.75])
    assert binned.force_n == pytest.approx([15.0, 40.0, 70.0, 90.0])
    assert binned.centre_m[:, 1] == pytest.approx([-0.31, -0.30, -0.30, -0.30])
    assert binned.normal[0] == pytest.approx(np.array([-0.8, 0.4, 0.0]) / math.hypot(0.8, 0.4))
    assert binned.frame == "thigh" and "0.25° bins" in binned.source


def test_angle_indexed_contact_on_a_trial_reuses_descent_in_ascent(model):
    up = np.linspace(100.0, 150.0, 401)
    force = 2.0 * (up - 100.0)  # 0 at 100°, 100 N at 150°
    drifted = force[::-1] * 0.5 + 40.0  # the sensor's ascent reading, ignored
    contact = measured(np.concatenate([up, up[::-1]]), np.concatenate([force, drifted]))
    knee = np.concatenate([np.linspace(0.0, 148.0, 60), np.full(20, 148.0), np.linspace(148.0, 0.0, 60)])
    on_trial = resample_contact(contact, model, flexion_trial(model, knee))
    expected = np.where(knee < 100.0, 0.0, 2.0 * (knee - 100.0))
    assert on_trial.force_n == pytest.approx(expected, abs=2.0 * 0.25)  # bin width × slope
    assert on_trial.force_n[:60] == pytest.approx(on_trial.force_n[80:][::-1])  # ascent = descent at equal angles


def test_contact_not_reaching_the_trial_range_is_an_error(model):
    q = flexion_trial(model, np.linspace(0.0, 150.0, 30))
    short = measured(np.linspace(100.0, 130.0, 50), np.linspace(0.0, 60.0, 50), source="sheet P07 DK")
    with pytest.raises(ValueError, match=r"sheet P07 DK.*100\.00° to 130\.00°.*reaches 150\.00°.*never reach"):
        resample_contact(short, model, q)
    late = measured(np.linspace(140.0, 155.0, 50), np.full(50, 50.0))
    with pytest.raises(ValueError, match=r"start at 140\.00° with 50\.0 N"):
        resample_contact(late, model, q)
    # within the allowed extrapolation the last bin is held
    near = measured(np.linspace(100.0, 149.5, 50), np.linspace(0.0, 60.0, 50))
    assert resample_contact(near, model, q).force_n[-1] == pytest.approx(60.0)


def test_frame_indexed_lab_contact_moves_into_the_thigh_and_reuses_descent(model):
    knee = np.concatenate([np.linspace(90.0, 150.0, 61), np.full(10, 150.0), np.linspace(150.0, 90.0, 61)])
    q = flexion_trial(model, knee)
    time = np.arange(len(q)) / 64.0
    rotation, translation = joint_placements(model.pin_model, q, [model.body_joint_ids["femur"]])
    rotation, translation = rotation[:, 0], translation[:, 0]
    centre_thigh = np.array([-0.07, -0.29, 0.01])
    normal_thigh = np.array([-0.96, 0.0, 0.28])
    force = np.clip(2.0 * (knee - 120.0), 0.0, None)
    force[71:] += 25.0  # drift in ascent
    lab = MeasuredContact("heel_gluteal", force, translation + rotation @ centre_thigh, rotation @ normal_thigh,
                          frame="lab", time_s=time, source="lab sensor")
    ascent = np.arange(len(q)) >= 71
    plain = resample_contact(lab, model, q, time_s=time)
    assert plain.centre_m == pytest.approx(np.tile(centre_thigh, (len(q), 1)), abs=1e-12)
    assert plain.normal == pytest.approx(np.tile(normal_thigh, (len(q), 1)), abs=1e-12)
    assert plain.force_n == pytest.approx(force)
    pair = plain.pair(model, q)
    assert pair.body_b == "foot" and pair.point_m == pytest.approx(lab.centre_m, abs=1e-12)
    assert pair.force_on_b_n == pytest.approx(force[:, None] * lab.normal, abs=1e-9)
    reused = resample_contact(lab, model, q, time_s=time, ascent=ascent)
    assert reused.force_n[:71] == pytest.approx(force[:71])
    assert reused.force_n[71:] == pytest.approx(np.clip(2.0 * (knee[71:] - 120.0), 0.0, None), abs=1e-9)
    with pytest.raises(ValueError, match="time_s"):
        resample_contact(lab, model, q)
    with pytest.raises(ValueError, match="spans"):
        resample_contact(lab, model, q, time_s=time + 1.0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(region="calf"), "valid: thigh_calf, heel_gluteal"),
    (dict(frame="shank"), "valid: lab, thigh"),
    (dict(force_n=[-1.0, 2.0]), "negative"),
    (dict(normal=[[-2.0, 0, 0], [-1.0, 0, 0]]), "unit"),
    (dict(time_s=[0.0, 0.1]), "exactly one"),
    (dict(knee_flexion_rad=None), "exactly one"),
    (dict(frame="lab"), "thigh frame"),
])
def test_measured_contact_validation(kwargs, message):
    args = dict(region="thigh_calf", force_n=[1.0, 2.0], centre_m=np.zeros((2, 3)),
                normal=[[-1.0, 0, 0], [-1.0, 0, 0]], frame="thigh", knee_flexion_rad=[2.0, 2.1])
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        MeasuredContact(**args)
