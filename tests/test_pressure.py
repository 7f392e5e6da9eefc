"""hkf.pressure on synthetic sensel frames: reader, calibration, regional loads, masks, onset, placement."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hkf import pressure as P
from hkf.contact import MeasuredContact
from hkf.io import LabFileError
from hkf.kinematics import Pose

PITCH = (0.005, 0.004)  # m: rows, columns
AREA = PITCH[0] * PITCH[1]
SHAPE = (20, 10)


def blob_frames(n_frames=3):
    """Three known blobs (kPa): a 3×3 graded patch near row 0, a 2×2 patch near the last row, one speck."""
    p = np.zeros((n_frames,) + SHAPE)
    p[:, 2, 3:6], p[:, 3, 3:6], p[:, 4, 3:6] = 10.0, 20.0, 30.0  # A: rows 2–4, cols 3–5
    p[:, 15:17, 1:3] = 10.0  # B: rows 15–16, cols 1–2
    p[:, 10, 8] = 5.0  # speck
    p[0] = 0.0  # no load in the first frame
    return P.PressureFrames(p * 1e3, rate_hz=64.0, sensel_pitch_m=PITCH, units="Pa")


def centre(i, j):
    return np.array([(i + 0.5) * PITCH[0], (j + 0.5) * PITCH[1]])


# --------------------------------------------------------------- reader


def test_write_read_round_trip_with_non_sensing_sensels(tmp_path):
    frames = blob_frames()
    sensing = np.ones(SHAPE, bool)
    sensing[0, :2] = False  # tapered corner
    frames = P.PressureFrames(frames.values, 64.0, PITCH, "Pa", sensing=sensing, sensor="3005E")
    back = P.read_pressure_frames(P.write_pressure_frames(tmp_path / "f.asf", frames))
    np.testing.assert_allclose(back.values, frames.values, rtol=1e-12)
    assert back.rate_hz == 64.0 and back.units == "Pa" and back.sensor == "3005E"
    np.testing.assert_allclose(back.sensel_pitch_m, PITCH, rtol=1e-12)
    np.testing.assert_array_equal(back.sensing, sensing)
    np.testing.assert_allclose(back.time_s, np.arange(3) / 64.0)


def test_reader_csv_layout_units_and_stated_values(tmp_path):
    text = (
        "ROWS,2,\nCOLS,3,\nROW_SPACING,0.508,cm\nCOL_SPACING,0.508,cm\nSENSEL_AREA,0.258064,cm2\n"
        "SECONDS_PER_FRAME,0.015625\nUNITS,PSI\n\nFrame 5\n1,2,B,\n0,0,1,\n\nFrame 6\n0,0,B,\n4,0,0,\n"
    )
    path = tmp_path / "export.csv"
    path.write_text(text)
    f = P.read_pressure_frames(path, rate_hz=64.0)
    assert f.shape == (2, 3) and f.n_frames == 2 and f.rate_hz == 64.0
    np.testing.assert_allclose(f.sensel_pitch_m, (0.00508, 0.00508))
    np.testing.assert_allclose(f.values[1, 1, 0], 4 * 6894.757293168361)
    assert not f.sensing[0, 2] and f.sensing.sum() == 5
    np.testing.assert_allclose(f.time_s, [0.0, 1 / 64.0])
    # no header: shape from the first frame, rate/pitch/units stated
    bare = tmp_path / "bare.txt"
    bare.write_text("Frame 1\n0 1\n2 3\nFrame 2\n0 0\n0 0\n")
    g = P.read_pressure_frames(bare, rate_hz=100.0, sensel_pitch_m=PITCH, units="kPa")
    assert g.shape == (2, 2) and g.values[0, 1, 1] == 3e3


def test_reader_errors_name_the_problem(tmp_path):
    head = "ROWS 2\nCOLS 3\nROW_SPACING 5 mm\nCOL_SPACING 5 mm\nSECONDS_PER_FRAME 0.01\nUNITS KPa\n"
    cases = {
        "short_row": (head + "Frame 1\n1,2,3\n4,5\n", {}, r"line 9: frame 1 row 2 has 2 values, expected 3"),
        "few_rows": (head + "Frame 1\n1,2,3\n1,2,3\nFrame 2\n1,2,3\n", {},
                     r"frame 2 \(line 10\) has 1 rows, expected 2"),
        "bad_value": (head + "Frame 1\n1,x,3\n4,5,6\n", {}, r"frame 1 row 1 column 2: cannot read 'x'"),
        "negative": (head + "Frame 1\n1,2,3\n4,-5,6\n", {}, r"line 9: frame 1 row 2 column 2: '-5' is not a finite"),
        "rate": (head + "Frame 1\n1,2,3\n4,5,6\n", {"rate_hz": 64.0},
                 r"rate_hz=64.0 Hz was stated but the file says 100 Hz"),
        "units": (head + "Frame 1\n1,2,3\n4,5,6\n", {"units": "psi"},
                  r"units='psi' was stated but the file says UNITS KPa"),
        "no_rate": (head.replace("SECONDS_PER_FRAME 0.01\n", "") + "Frame 1\n1,2,3\n4,5,6\n", {},
                    r"no SECONDS_PER_FRAME or FRAME_RATE"),
        "pitch_unit": (head.replace("5 mm\nCOL", "5 inch\nCOL") + "Frame 1\n1,2,3\n4,5,6\n", {},
                       r"ROW_SPACING unit 'inch'"),
        "no_pitch_unit": (head.replace("5 mm\nCOL", "5\nCOL") + "Frame 1\n1,2,3\n4,5,6\n", {},
                          r"no ROW_SPACING/COL_SPACING with a length unit"),
        "area": (head + "SENSEL_AREA 0.5 cm2\nFrame 1\n1,2,3\n4,5,6\n", {}, r"SENSEL_AREA .* disagrees"),
    }
    for name, (text, kwargs, message) in cases.items():
        path = tmp_path / f"{name}.asf"
        path.write_text(text)
        with pytest.raises(LabFileError, match=message):
            P.read_pressure_frames(path, **kwargs)


def test_frames_validate_shape_and_values():
    with pytest.raises(ValueError, match=r"shape \(frames, rows, columns\)"):
        P.PressureFrames(np.zeros((4, 5)), 64.0, PITCH, "Pa")
    with pytest.raises(ValueError, match=r"negative or non-finite sensel values in frames \[1\]"):
        P.PressureFrames(np.array([np.zeros((2, 2)), -np.ones((2, 2))]), 64.0, PITCH, "Pa")
    with pytest.raises(ValueError, match=r"sensing mask has shape \(3, 2\)"):
        P.PressureFrames(np.zeros((1, 2, 2)), 64.0, PITCH, "Pa", sensing=np.ones((3, 2), bool))


# ----------------------------------------------------------- calibration


def test_power_calibration_round_trip_and_value():
    cal = P.PowerCalibration(exponent=1.27, scale_kpa=0.502, sensor="3005E")
    raw = np.arange(256.0)
    pa = cal.pressure_pa(raw)
    np.testing.assert_allclose(pa[100], 1e3 * 0.502 * 100**1.27, rtol=1e-14)
    np.testing.assert_allclose(cal.raw(pa), raw, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(np.rint(cal.raw(pa)), raw)
    kpa = np.array([0.0, 1.0, 50.0, 154.0])
    np.testing.assert_allclose(cal.pressure_pa(cal.raw(kpa * 1e3)) / 1e3, kpa, rtol=1e-12)
    with pytest.raises(ValueError, match="exponent must be > 0"):
        P.PowerCalibration(0.0, 0.6)


def test_counts_to_pressure_of_a_raw_file(tmp_path, caplog):
    raw = np.zeros((2, 2, 3))
    raw[1] = [[0, 10, 255], [1, 2, 3]]
    frames = P.PressureFrames(raw, 64.0, PITCH, "raw", sensor="S1")
    back = P.read_pressure_frames(P.write_pressure_frames(tmp_path / "raw.asf", frames))
    assert back.units == "raw" and back.sensor == "S1"
    cal = P.PowerCalibration(0.87, 0.84, sensor="S1")
    out = P.counts_to_pressure(back, cal)
    assert out.units == "Pa" and "saturation" in caplog.text
    np.testing.assert_allclose(out.values, cal.pressure_pa(raw))
    with pytest.raises(ValueError, match="already in Pa"):
        P.counts_to_pressure(out, cal)
    with pytest.raises(ValueError, match="calibration is for sensor 'S2'"):
        P.counts_to_pressure(back, P.PowerCalibration(0.87, 0.84, sensor="S2"))
    with pytest.raises(ValueError, match="raw counts; counts_to_pressure"):
        P.region_loads(back)


# ------------------------------------------------------ loads and masks


def test_blob_force_area_cof_before_and_after_masking():
    frames = blob_frames()
    a_force = 3 * (10 + 20 + 30) * 1e3 * AREA
    a_cof = np.array([(2.5 * 10 + 3.5 * 20 + 4.5 * 30) / 60 * PITCH[0], 4.5 * PITCH[1]])
    b_force, b_cof = 4 * 10e3 * AREA, np.array([16.0 * PITCH[0], 2.0 * PITCH[1]])
    s_force, s_cof = 5e3 * AREA, centre(10, 8)

    whole = P.region_loads(frames)
    total = a_force + b_force + s_force
    np.testing.assert_allclose(whole.force_n, [0.0, total, total], rtol=1e-13)
    np.testing.assert_allclose(whole.area_m2, [0.0, 14 * AREA, 14 * AREA], rtol=1e-13)
    weighted = (a_force * a_cof + b_force * b_cof + s_force * s_cof) / total
    np.testing.assert_allclose(whole.cof_m[1], weighted, rtol=1e-13)
    assert np.isnan(whole.cof_m[0]).all()

    masks = P.automatic_masks(frames, 2)  # min_sensels=4 drops the speck
    assert masks["thigh_calf"].sum() == 9 and masks["heel_gluteal"].sum() == 4
    assert masks["thigh_calf"][3, 4] and masks["heel_gluteal"][15, 1] and not masks["thigh_calf"][10, 8]
    tc = P.region_loads(frames, masks["thigh_calf"], "thigh_calf")
    hg = P.region_loads(frames, masks["heel_gluteal"], "heel_gluteal")
    np.testing.assert_allclose(tc.force_n[1:], a_force, rtol=1e-13)
    np.testing.assert_allclose(tc.area_m2[1:], 9 * AREA, rtol=1e-13)
    np.testing.assert_allclose(tc.cof_m[1:], [a_cof, a_cof], rtol=1e-13)
    np.testing.assert_allclose(hg.force_n[1:], b_force, rtol=1e-13)
    np.testing.assert_allclose(hg.cof_m[2], b_cof, rtol=1e-13)

    # the other sensor end at the knee swaps the regions; a single patch is thigh–calf
    swapped = P.automatic_masks(frames, 2, knee_end="last_row")
    np.testing.assert_array_equal(swapped["thigh_calf"], masks["heel_gluteal"])
    only = P.automatic_masks(frames, 2, min_sensels=5)
    np.testing.assert_array_equal(only["thigh_calf"], masks["thigh_calf"])
    assert not only["heel_gluteal"].any()
    with pytest.raises(ValueError, match="frame 0 has no loaded region"):
        P.automatic_masks(frames, 0)


def test_masks_of_another_size_are_refused():
    frames = blob_frames()
    with pytest.raises(ValueError, match=r"mask 'thigh_calf' has shape \(20, 9\); the frames .* are 20 × 10 sensels"):
        P.region_loads(frames, np.ones((20, 9), bool), "thigh_calf")
    with pytest.raises(ValueError, match=r"mask 'heel_gluteal' has shape \(10, 20\)"):
        P.analyse_pressure_trial(frames, np.radians([100, 120, 130]), {"heel_gluteal": np.zeros((10, 20), bool)})
    full = np.ones(SHAPE, bool)
    with pytest.raises(ValueError, match="share 200 sensels"):
        P.analyse_pressure_trial(frames, np.radians([100, 120, 130]), {"thigh_calf": full, "heel_gluteal": full})


# ------------------------------------------------------------------ onset


def test_onset_within_one_frame_and_no_onset():
    n, j0 = 300, 240
    angle = np.radians(np.linspace(0.0, 150.0, n))
    baseline = 2.0 + 0.5 * (-1.0) ** np.arange(n)  # bounded: mean + 2 SD lies above every sample
    force = baseline + np.where(np.arange(n) >= j0, 5.0 * (np.arange(n) - j0 + 1), 0.0)
    onset = P.contact_onset(force, angle)
    k = int(np.flatnonzero(angle >= np.radians(110.0))[0])
    assert onset.reference_frame == k and onset.window == (k - 5, k + 5)
    np.testing.assert_allclose(onset.baseline_mean_n, 2.0)
    np.testing.assert_allclose(onset.threshold_n, 2.0 + 2 * np.std(baseline[k - 5:k + 5], ddof=1))
    assert onset.detected and abs(onset.frame - j0) <= 1
    np.testing.assert_allclose(onset.knee_flexion_rad, angle[onset.frame])

    none = P.contact_onset(baseline, angle)
    assert not none.detected and none.frame is None and none.knee_flexion_rad is None
    with pytest.raises(ValueError, match="never reaches 110.0°"):
        P.contact_onset(force, np.radians(np.linspace(0, 100, n)))


def test_analyse_trial_onset_max_angle_and_masked_total():
    angle = np.radians(np.r_[np.linspace(60.0, 150.0, 90), np.full(30, 150.0)])
    ramp = np.clip((np.degrees(angle) - 125.0) / 25.0, 0.0, 1.0)  # contact from 125°
    base = blob_frames(2).values[1]
    frames = P.PressureFrames(ramp[:, None, None] * base, 64.0, PITCH, "Pa")
    trial = P.analyse_pressure_trial(frames, angle)
    assert trial.max_frame == 89 and np.isclose(trial.max_angle_rad, np.radians(150.0))
    first = int(np.flatnonzero(ramp > 0)[0])
    assert abs(trial.onset.frame - first) <= 1
    tc, hg = trial.regions["thigh_calf"], trial.regions["heel_gluteal"]
    np.testing.assert_allclose(trial.total_force_n, tc.force_n + hg.force_n)
    np.testing.assert_allclose(trial.sensor.force_n - trial.total_force_n, ramp * 5e3 * AREA, atol=1e-12)


# -------------------------------------------------------------- placement


def thigh_pose(n=1, seed=0):
    rot = Rotation.random(n, random_state=seed).as_matrix()
    return Pose(rot, np.random.default_rng(seed).normal(size=(n, 3)))


def test_posterior_thigh_placement_reproduces_a_plane_sensor():
    depth = P.posterior_depth_m(0.54, 0.41)
    np.testing.assert_allclose(depth, (0.54 + 0.41) / (4 * np.pi))
    tilt = np.radians(10.0)
    e_row = np.array([0.0, -np.cos(tilt), np.sin(tilt)])  # long axis distal, tilted 10° in the frontal plane
    e_col = np.cross([1.0, 0.0, 0.0], e_row)
    origin = np.array([-depth, -0.30, 0.01])
    s = np.array([[0.0, 0.0], [0.30, 0.0], [0.30, 0.12], [0.02, 0.10]])
    in_thigh = origin + s @ np.column_stack([e_row, e_col]).T
    stand = thigh_pose()
    lab = in_thigh @ stand.rotation[0].T + stand.origin[0]
    # digitised points 8 mm off the plane: the thesis assumption moves them onto it
    lab_off = lab + 0.008 * stand.rotation[0][:, 0]
    placement = P.posterior_thigh_placement(s, lab_off, stand, depth)
    assert placement.frame == "thigh"
    np.testing.assert_allclose(placement.points(s), in_thigh, atol=1e-12)
    np.testing.assert_allclose(placement.normal, [-1.0, 0.0, 0.0])
    assert placement.rms_residual_m < 1e-12
    # mirrored digitisation (column axis flipped) keeps the column axis on its side
    flipped = P.posterior_thigh_placement(s * [1, -1], lab, stand, depth)
    np.testing.assert_allclose(flipped.axes[:, 1], -e_col, atol=1e-12)
    with pytest.raises(ValueError, match="collinear"):
        P.posterior_thigh_placement(s * [1, 0], lab, stand, depth)


def test_measured_contact_from_a_thigh_sensor():
    frames = blob_frames()
    masks = P.automatic_masks(frames, 2)
    tc = P.region_loads(frames, masks["thigh_calf"], "thigh_calf")
    placement = P.SensorPlacement(np.array([-0.07, -0.35, 0.0]), np.array([[0, 0], [1, 0], [0, 1.0]]),
                                  np.array([-1.0, 0, 0]), "thigh", 0.0, "test")
    mc = P.measured_contact(tc, placement)
    assert isinstance(mc, MeasuredContact) and mc.frame == "thigh" and mc.region == "thigh_calf"
    np.testing.assert_allclose(mc.centre_m[2], [-0.07, -0.35 + tc.cof_m[2, 0], tc.cof_m[2, 1]])
    mask_centroid = P.sensel_centres(SHAPE, PITCH)[masks["thigh_calf"]].mean(axis=0)
    np.testing.assert_allclose(mc.centre_m[0], placement.points(mask_centroid))  # zero-force frame
    np.testing.assert_allclose(mc.normal, np.tile([-1.0, 0, 0], (3, 1)))
    np.testing.assert_allclose(mc.time_s, frames.time_s)
    pose = thigh_pose(3, seed=1)
    lab = P.measured_contact(tc, placement, frame="lab", thigh=pose)
    np.testing.assert_allclose(lab.centre_m, pose.to_lab(mc.centre_m))
    angle = P.measured_contact(tc, placement, knee_flexion_rad=np.radians([100, 120, 140]))
    assert angle.angle_indexed
    with pytest.raises(ValueError, match="thigh pose is needed"):
        P.measured_contact(tc, placement, frame="lab")
    empty = P.region_loads(frames, np.zeros(SHAPE, bool), "heel_gluteal")
    with pytest.raises(ValueError, match="heel_gluteal mask is empty"):
        P.measured_contact(empty, placement)


def test_sheet_placement_to_lab_and_thigh():
    # sensor in the sheet cluster frame: rows along cluster -y, columns along +z, plane x = 0.004
    e_row, e_col = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    origin = np.array([0.004, 0.10, -0.08])
    s_ref = np.array([[0.03, 0.02], [0.03, 0.12], [0.15, 0.02], [0.15, 0.12]])  # points 1–4
    sheet_pts = origin + s_ref @ np.column_stack([e_row, e_col]).T
    placement = P.sheet_placement(s_ref, sheet_pts)
    assert placement.frame == "sheet" and placement.rms_residual_m < 1e-12
    np.testing.assert_allclose(placement.points(s_ref), sheet_pts, atol=1e-12)

    frames = blob_frames()
    masks = P.automatic_masks(frames, 2)
    tc = P.region_loads(frames, masks["thigh_calf"], "thigh_calf")
    sheet, thigh = thigh_pose(3, seed=2), thigh_pose(3, seed=3)
    lab = P.measured_contact(tc, placement, frame="lab", thigh=thigh, sheet=sheet)
    np.testing.assert_allclose(lab.centre_m[1:], sheet.to_lab(placement.points(tc.cof_m))[1:], atol=1e-12)
    # the normal is the sheet normal, signed to point posterior of the thigh
    sheet_normal = np.einsum("fij,j->fi", sheet.rotation, [1.0, 0, 0])
    np.testing.assert_allclose(np.abs(np.einsum("fi,fi->f", lab.normal, sheet_normal)), 1.0)
    assert np.all(np.einsum("fi,fi->f", lab.normal, thigh.rotation[:, :, 0]) < 0)
    th = P.measured_contact(tc, placement, thigh=thigh, sheet=sheet)
    np.testing.assert_allclose(th.centre_m, thigh.to_body(lab.centre_m), atol=1e-12)
    assert np.all(th.normal[:, 0] < 0)
    with pytest.raises(ValueError, match="sheet pose has 2 frames, the loads 3"):
        P.measured_contact(tc, placement, thigh=thigh, sheet=Pose(sheet.rotation[:2], sheet.origin[:2]))


def test_measured_contacts_skip_absent_regions():
    frames = blob_frames()
    trial = P.analyse_pressure_trial(frames, np.radians([100, 120, 130]), min_sensels=5)
    placement = P.SensorPlacement(np.zeros(3), np.array([[0, 0], [-1.0, 0], [0, 1.0]]), np.array([-1.0, 0, 0]),
                                  "thigh", 0.0, "test")
    out = P.measured_contacts(trial, placement)
    assert list(out) == ["thigh_calf"]


@pytest.mark.slow
def test_example_runs(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "pressure_example.py"
    spec = importlib.util.spec_from_file_location("pressure_example", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--out", str(tmp_path)]) == 0
    assert {"synthetic_3005E.asf", "pressure_per_frame.csv", "pressure_example.png"} <= {p.name for p in tmp_path.iterdir()}
    assert "thigh_calf" in capsys.readouterr().out
