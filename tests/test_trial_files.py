"""Trial files (issue #12): every table checked, plates of real exports, crop, contact CSVs,
implausible landmarks, unsafe names, too-short trials, one-line CLI errors, the example TOMLs."""

import logging
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from hkf.cli import main
from hkf.contact import read_measured_contact
from hkf.dynamics import inverse_dynamics
from hkf.errors import HkfError
from hkf.io import TimeSeries, read_sto, read_trc, write_sto, write_trc
from hkf.modeldata import load_landmarks
from hkf.trial import TrialError, load_trial, load_trial_markerset, read_force_plates, read_trial_file

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
GAIT = SHARED / "opensim_gait2354_subject01"
GC6 = SHARED / "gc6_dm_gait"
EXAMPLES = ROOT / "examples" / "trials"
needs_gait = pytest.mark.skipif(not GAIT.is_dir(), reason=f"{GAIT} not present")
needs_gc6 = pytest.mark.skipif(not GC6.is_dir(), reason=f"{GC6} not present")

BASE = {
    "name": '"t"',
    "subject": 'sex = "male"\nheight_m = 1.80\nmass_kg = 72.6',
    "markers": 'static = "s.trc"\ndynamic = "d.trc"',
    "force_plates": 'file = "grf.mot"\nforce = ["a", "b", "c"]\ncop = ["d", "e", "f"]\nmoment = ["g", "h", "i"]',
    "contact": 'source = "measured"\n[[contact.measured]]\nfile = "tc.csv"\nregion = "thigh_calf"',
    "options": "cutoff_hz = 6.0",
}


def _doc(tmp_path, **changes) -> Path:
    parts = {**BASE, **changes}
    text = f"name = {parts['name']}\n" if parts["name"] is not None else ""
    for table in ("subject", "markers", "force_plates", "contact", "options"):
        if parts[table] is not None:
            header = "[[force_plates]]" if table == "force_plates" else f"[{table}]"
            text += f"{header}\n{parts[table]}\n"
    path = tmp_path / "trial.toml"
    path.write_text(text)
    return path


# --- 1. keys and TOML types of every table -------------------------------------------------------
@pytest.mark.parametrize("change, message", [
    ({"force_plates": BASE["force_plates"] + "\ntreshold_n = 20.0"},
     "[[force_plates]] #1: unknown key 'treshold_n'; did you mean 'threshold_n'?"),
    ({"subject": 'sex = "male"\nheight_m = 1.8\nmass = 72.6'}, "[subject]: unknown key 'mass'; did you mean 'mass_kg'?"),
    ({"markers": 'static = "s.trc"\ndynamc = "d.trc"'}, "[markers]: unknown key 'dynamc'; did you mean 'dynamic'?"),
    ({"contact": 'sorce = "none"'}, "[contact]: unknown key 'sorce'; did you mean 'source'?"),
    ({"contact": 'source = "measured"\n[[contact.measured]]\nfile = "tc.csv"\nregon = "thigh_calf"'},
     "[[contact.measured]] #1: unknown key 'regon'; did you mean 'region'?"),
    ({"options": "cutoff = 6.0"}, "[options]: unknown key 'cutoff'; did you mean 'cutoff_hz'?"),
    ({"options": 'crop = "longest_complete"\nspecific_tension = 30'},
     "did you mean 'specific_tension_n_per_cm2'?"),
    ({"subject": 'sex = "male"\nheight_m = 1.8\nmass_kg = 72.6\n[subject.anthropometrics]\nthigh_lenght_m = 0.4'},
     None),  # anthropometric names are the subject's to check (any key, numbers only)
    ({"force_plates": None, "options": 'cutoff_hz = 6.0\n[force_plates]\nfile = "grf.mot"'},
     "trial.toml force_plates: expected an array of tables (one [[...]] section per entry), got a table"),
    ({"subject": 'sex = "male"\nheight_m = 1.8\nmass_kg = 72.6\nlandmarks = 5'},
     "[subject] landmarks: expected a table, got an integer 5"),
    ({"subject": 'sex = "male"\nheight_m = 1.8\nmass_kg = "72.6"'},
     "[subject] mass_kg: expected a number, got a string '72.6'"),
    ({"subject": 'sex = "male"\nheight_m = 1.8\nmass_kg = true'}, "[subject] mass_kg: expected a number, got a boolean True"),
    ({"markers": 'static = "s.trc"\ndynamic = "d.trc"\nmarkerset = true'},
     "[markers] markerset: expected a string, got a boolean True"),
    ({"force_plates": BASE["force_plates"] + '\nreaction = "yes"'},
     "[[force_plates]] #1 reaction: expected true or false, got a string 'yes'"),
    ({"force_plates": BASE["force_plates"] + "\nthreshold_n = \"20\""},
     "[[force_plates]] #1 threshold_n: expected a number, got a string '20'"),
    ({"force_plates": 'file = "grf.mot"\nforce = ["a", "b"]'}, "force: expected an array of 3 strings"),
    ({"subject": 'sex = "male"\nheight_m = 1.8\nmass_kg = 72.6\n[subject.landmarks]\nheel = [0.1, 0.2]'},
     "[subject.landmarks] heel: expected an array of 3 numbers"),
    ({"options": 'crop = "longest"'}, "[options] crop = 'longest'; valid: 'none', 'longest_complete'"),
    ({"options": 'passive_moments = "hill"'}, "[options] passive_moments = 'hill'; valid: 'none', 'riener_edrich_1999'"),
    ({"options": 'passive_moments = "riener_edrich_1999"'}, None),
    ({"markers": 'static = "s.trc"\ndynamic = "d.trc"\nknee_alignment = "torsion"'},
     "[markers] knee_alignment = 'torsion'; valid: 'static', 'static_torsion', 'none'"),
    ({"name": "5"}, "trial.toml name: expected a string, got an integer 5"),
])
def test_trial_tables_keys_and_types(tmp_path, change, message):
    path = _doc(tmp_path, **change)
    if message is None:
        read_trial_file(path)
        return
    with pytest.raises(TrialError) as err:
        read_trial_file(path)
    text = str(err.value)
    assert message in text and str(path) in text and "\n" not in text, text


@pytest.mark.parametrize("name", ['"../x"', '"/abs/x"', '"a/b"', '"a\\\\b"', '".hidden"', '""', '"  "'])
def test_trial_name_cannot_escape_the_output_folder(tmp_path, capsys, name):
    path = _doc(tmp_path, name=name)
    with pytest.raises(TrialError, match="must be a plain file-name stem"):
        read_trial_file(path)
    assert main(["id", str(path), "-o", str(tmp_path / "out")]) == 2
    assert "name = " in capsys.readouterr().err and not (tmp_path / "out").exists()


# --- 2. markerset relative to the trial file -----------------------------------------------------
def test_markerset_file_is_relative_to_the_trial_file(tmp_path):
    (tmp_path / "sets").mkdir()
    mine = tmp_path / "sets" / "mine.toml"
    shutil.copy(ROOT / "models" / "markersets" / "generic_cluster.toml", mine)
    assert load_trial_markerset({"markerset": "sets/mine.toml"}, tmp_path, "T").source == str(mine)
    assert load_trial_markerset({"markerset": "gait2354"}, tmp_path, "T").source.endswith("markersets/gait2354.toml")
    with pytest.raises(TrialError, match=r"T \[markers\] markerset: file not found: .*absent.toml"):
        load_trial_markerset({"markerset": "absent.toml"}, tmp_path, "T")
    with pytest.raises(TrialError, match="no shipped marker set 'nosuch'"):
        load_trial_markerset({"markerset": "nosuch"}, tmp_path, "T")


# --- 3. force plates ---------------------------------------------------------------------------
MARKER_TIME = np.arange(101) / 100.0  # 0–1 s at 100 Hz
COLUMNS = ["fx", "fy", "fz", "px", "py", "pz", "mx", "my", "mz"]
TABLE = {"file": "grf.sto", "force": COLUMNS[:3], "cop": COLUMNS[3:6], "moment": COLUMNS[6:]}


def _grf(path, t0=0.0, t1=1.0, rate=1000.0, sign=1.0, edit=None, weight=None):
    """A 1000 Hz plate file: one stance 0.2–0.8 s (half-sine, 700 N peak), reaction on the subject."""
    t = np.arange(round((t1 - t0) * rate) + 1) / rate + t0
    stance = np.clip(np.sin(np.pi * (t - 0.2) / 0.6), 0, None) * ((t > 0.2) & (t < 0.8))
    data = np.zeros((len(t), 9))
    data[:, 0], data[:, 1] = 60 * stance * np.cos(np.pi * (t - 0.2) / 0.6), 700 * stance
    data[:, 3:6] = [0.1, 0.0, 0.2]
    data[:, 7] = 3 * stance
    data[:, [0, 1, 2, 6, 7, 8]] *= sign * (1.0 if weight is None else weight(t)[:, None])
    if edit:
        edit(t, data)
    write_sto(path, TimeSeries(t, tuple(COLUMNS), data, rate, ("",) * 9, in_degrees=False))
    return path


def test_plate_a_sample_late_gets_zero_load_with_a_warning(tmp_path, caplog):
    ref = read_force_plates(TABLE, _grf(tmp_path / "grf.sto").parent, "T", MARKER_TIME, "y", 6.0)[0]
    late = dict(TABLE, file="late.sto")
    _grf(tmp_path / "late.sto", t0=0.001)
    with caplog.at_level(logging.WARNING, logger="hkf.trial"):
        plate = read_force_plates(late, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]
    assert "late.sto covers 0.0010–1.0000 s, the marker trial 0.0000–1.0000 s: zero load in the 1 marker frame(s) " \
           "outside the plate record" in caplog.text
    assert np.all(plate.force_n[0] == 0)
    np.testing.assert_allclose(plate.force_n[1:], ref.force_n[1:], atol=1e-6)
    assert plate.force_n[:, 1].max() == pytest.approx(700, rel=0.01)


def test_plate_gap_longer_than_a_marker_frame_is_refused(tmp_path):
    _grf(tmp_path / "grf.sto", t0=0.03)
    with pytest.raises(TrialError, match=r"T: grf.sto covers 0.0300–1.0000 s, the marker trial 0.0000–1.0000 s: "
                                         r"the plate record must cover the marker trial to within one marker frame"):
        read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]


def test_plate_reaction_sign_zero_and_nan_columns(tmp_path):
    _grf(tmp_path / "grf.sto", sign=-1.0)  # the load on the plate, labelled as the reaction
    with pytest.raises(TrialError, match=r"vertical \(lab Y\) force of grf.sto 'fy' on the subject points down .* "
                                         r"set reaction = false \(now true\)"):
        read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]
    assert read_force_plates(dict(TABLE, reaction=False), tmp_path, "T", MARKER_TIME, "y", 6.0)[0].force_n[:, 1].max() > 600
    _grf(tmp_path / "grf.sto", weight=lambda t: 0 * t)
    with pytest.raises(TrialError, match=r"grf.sto columns \['fx', 'fy', 'fz'\] are zero throughout the trial"):
        read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]
    _grf(tmp_path / "grf.sto", edit=lambda t, d: d.__setitem__((slice(400, 403), 1), np.nan))
    with pytest.raises(TrialError, match=r"grf.sto column 'fy' has 3 NaN samples \(0.4000–0.4020 s\)"):
        read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]
    _grf(tmp_path / "grf.sto", edit=lambda t, d: d.__setitem__((slice(500, 503), 3), np.nan))
    with pytest.raises(TrialError, match="column 'px' has 3 NaN samples where the plate is loaded"):
        read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]
    _grf(tmp_path / "grf.sto", edit=lambda t, d: d.__setitem__((slice(0, 100), slice(3, 9)), np.nan))
    read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]  # NaN CoP/moment while unloaded: fine
    with pytest.raises(TrialError, match="grf.sto has no column 'fyy'; did you mean 'fy'?"):
        read_force_plates(dict(TABLE, force=["fx", "fyy", "fz"]), tmp_path, "T", MARKER_TIME, "y", 6.0)[0]


def test_cop_at_heel_strike_is_never_blended_with_unloaded_samples(tmp_path):
    """The plate's CoP moves along the foot during stance and reads 0 while unloaded (as exports
    write it): at every marker frame where the resampled plate is loaded, the CoP lies on the
    loaded path (0.1–0.3 m in x), never pulled towards the lab origin."""
    def walk_cop(t, d):
        stance = (t > 0.2) & (t < 0.8)
        d[:, 3] = np.where(stance, 0.1 + 0.2 * (t - 0.2) / 0.6, 0.0)
        d[:, 5] = np.where(stance, 0.2, 0.0)

    _grf(tmp_path / "grf.sto", edit=walk_cop)
    plate = read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]
    loaded = plate.loaded
    assert loaded.sum() > 40
    cop = plate.cop_m[loaded]
    assert np.all((cop[:, 0] >= 0.1 - 1e-9) & (cop[:, 0] <= 0.3 + 1e-9)), cop[:, 0].min()
    assert np.allclose(cop[:, 2], 0.2)


def test_several_plates_under_one_foot_sum(tmp_path):
    """The foot moves from plate A onto plate B during stance: ID with both equals ID with one
    plate carrying the sum, wherever both are loaded."""
    from hkf.model import build_model

    model = build_model(sex="male")
    share = lambda t: np.clip((0.8 - t) / 0.6, 0, 1)  # A carries all at heel strike, B all at toe-off
    _grf(tmp_path / "a.sto", weight=share)
    _grf(tmp_path / "b.sto", weight=lambda t: 1 - share(t))
    _grf(tmp_path / "grf.sto")
    plates = [read_force_plates(dict(TABLE, file=f), tmp_path, "T", MARKER_TIME, "y", 6.0)[0] for f in ("a.sto", "b.sto")]
    whole = read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0]
    q = model.neutral_q()[None].repeat(len(MARKER_TIME), 0)
    v = np.zeros((len(q), model.pin_model.nv))
    both = inverse_dynamics(model, q, v, v, plates).tau
    one = inverse_dynamics(model, q, v, v, [whole]).tau
    loaded = plates[0].loaded & plates[1].loaded
    assert loaded.sum() > 40
    np.testing.assert_allclose(both[loaded], one[loaded], atol=1e-8)


def _xml(path, forces, datafile="grf.sto"):
    objects = "".join(
        f"<ExternalForce name='{name}'><applied_to_body> {body} </applied_to_body>"
        f"<force_expressed_in_body>{frame}</force_expressed_in_body><point_expressed_in_body>ground"
        f"</point_expressed_in_body><force_identifier>{prefix}f</force_identifier>"
        f"<point_identifier>{prefix}p</point_identifier><torque_identifier>{prefix}m</torque_identifier>"
        "</ExternalForce>" for name, body, prefix, frame in forces)
    path.write_text(f"<OpenSimDocument><ExternalLoads><objects>{objects}</objects><datafile>{datafile}</datafile>"
                    "</ExternalLoads></OpenSimDocument>")
    ET.parse(path)
    return path


def test_opensim_external_loads_pick_the_right_leg(tmp_path, caplog):
    _grf(tmp_path / "grf.sto")
    _xml(tmp_path / "loads.xml", [("FP1", "calcn_r", "", "ground"), ("FP2", "calcn_l", "", "ground")])
    with caplog.at_level(logging.INFO, logger="hkf.trial"):
        plates = read_force_plates({"external_loads": "loads.xml"}, tmp_path, "T", MARKER_TIME, "y", 6.0)
    assert [(p.name, p.body) for p in plates] == [("grf.sto:FP1", "foot")]
    assert "FP2 acts on calcn_l (left leg, not modelled); skipped" in caplog.text
    np.testing.assert_allclose(plates[0].force_n, read_force_plates(TABLE, tmp_path, "T", MARKER_TIME, "y", 6.0)[0].force_n)
    _xml(tmp_path / "loads.xml", [("knee", "tibia_r", "", "ground")], datafile="elsewhere.sto")
    (tmp_path / "sub").mkdir()
    shutil.copy(tmp_path / "grf.sto", tmp_path / "sub" / "mine.sto")
    plates = read_force_plates({"external_loads": "loads.xml", "data_file": "sub/mine.sto"}, tmp_path, "T", MARKER_TIME, "y", 6.0)
    assert plates[0].body == "tibia"
    with pytest.raises(TrialError, match="elsewhere.sto"):
        read_force_plates({"external_loads": "loads.xml"}, tmp_path, "T", MARKER_TIME, "y", 6.0)
    _xml(tmp_path / "loads.xml", [("FP1", "pelvis", "", "ground")])
    with pytest.raises(TrialError, match="ExternalForce FP1 acts on 'pelvis'; hkf models the right leg bodies"):
        read_force_plates({"external_loads": "loads.xml"}, tmp_path, "T", MARKER_TIME, "y", 6.0)
    _xml(tmp_path / "loads.xml", [("FP1", "calcn_r", "", "calcn_r")])
    with pytest.raises(TrialError, match="force_expressed_in_body = 'calcn_r'; only ground"):
        read_force_plates({"external_loads": "loads.xml"}, tmp_path, "T", MARKER_TIME, "y", 6.0)
    with pytest.raises(TrialError, match="T file: not used with external_loads"):
        read_force_plates({"external_loads": "loads.xml", "file": "grf.sto"}, tmp_path, "T", MARKER_TIME, "y", 6.0)


# --- 5. measured-contact CSVs ------------------------------------------------------------------
def _contact_csv(path, angle_label="knee_flexion [deg]", angles=None):
    angles = np.r_[np.linspace(100, 150, 21), np.linspace(149, 110, 10)] if angles is None else np.asarray(angles)
    rows = [f"{angle_label},force [N],cof_x [m],cof_y [m],cof_z [m],normal_x [1],normal_y [1],normal_z [1]"]
    rows += [f"{a},{max(a - 110, 0) * 5},-0.05,-0.3,0.0,-1,0,0" for a in angles]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_contact_csv_angles_need_units_range_and_order(tmp_path):
    c = read_measured_contact(_contact_csv(tmp_path / "ok.csv"), region="thigh_calf", index="knee_flexion")
    assert np.degrees(c.knee_flexion_rad).max() == pytest.approx(150)
    with pytest.raises(HkfError, match=r"bare.csv: column 'knee_flexion' has no unit; label it 'knee_flexion \[deg\]'"):
        read_measured_contact(_contact_csv(tmp_path / "bare.csv", "knee_flexion"), region="thigh_calf",
                              index="knee_flexion")
    with pytest.raises(HkfError, match=r"range.csv: column 'knee_flexion' is outside 0–180° in rows \[2\]"):
        read_measured_contact(_contact_csv(tmp_path / "range.csv", angles=[190, 100, 120]), region="thigh_calf",
                              index="knee_flexion")
    jumbled = [100, 120, 110, 130, 150, 140]
    with pytest.raises(HkfError, match=r"jumbled.csv: column 'knee_flexion' is not in recording order .* rows \[4\]"):
        read_measured_contact(_contact_csv(tmp_path / "jumbled.csv", angles=jumbled), region="thigh_calf",
                              index="knee_flexion")
    noisy = [100, 110, 109.95, 120, 150, 140, 140.05, 130]  # sensor noise within half a 0.25° bin
    read_measured_contact(_contact_csv(tmp_path / "noisy.csv", angles=noisy), region="thigh_calf", index="knee_flexion")
    rad = read_measured_contact(_contact_csv(tmp_path / "rad.csv", "knee_flexion [rad]", np.radians([100, 120])),
                                region="thigh_calf", index="knee_flexion")
    np.testing.assert_allclose(np.degrees(rad.knee_flexion_rad), [100, 120])


# --- 6. subject landmarks against the stature ----------------------------------------------------
SWAP = {"lateral_epicondyle": "medial_epicondyle", "medial_epicondyle": "lateral_epicondyle",
        "heel": "toe", "toe": "heel"}



def test_contact_csv_that_is_not_utf8_is_an_hkf_error(tmp_path):
    path = tmp_path / "tc.csv"
    path.write_bytes(b"time [s],force [N]\n0,\xff\xfe\n")
    with pytest.raises(HkfError, match=r"tc.csv: line 2: not UTF-8 text"):
        read_measured_contact(path, region="thigh_calf")

@pytest.mark.parametrize("transform, message", [
    (lambda lm, k: 10 * lm[k], "the pelvis landmarks .* are 10× the donor's pelvis, but the stature 1.74 m predicts 1×"),
    (lambda lm, k: 0.2 * lm[k], "the pelvis landmarks .* are 0.2× the donor's pelvis"),
    (lambda lm, k: lm[k] * [1, 1, -1], "the pelvis landmarks fit the donor's shape with 79 mm RMS residual "
                                       r"\(limit 30 mm; .*\): mirrored \(left/right\) or swapped landmarks"),
    (lambda lm, k: lm[SWAP.get(k, k)] if "epicondyle" in k else lm[k], "the femur landmarks fit the donor's shape with 51 mm"),
    (lambda lm, k: lm[SWAP.get(k, k)] if k in ("heel", "toe") else lm[k], "the foot landmarks fit the donor's shape with 36 mm"),
])
def test_implausible_landmarks_are_refused_naming_the_segment(tmp_path, capsys, transform, message):
    """Subject landmarks scaled ×10 / ×0.2 against the stated stature, mirrored or swapped: refused."""
    import re

    source = {k: np.asarray(p) for k, (_, p) in load_landmarks().items()}
    rows = "\n".join(f"{k} = [{', '.join(f'{x:.6f}' for x in transform(source, k))}]" for k in source)
    subject = tmp_path / "s.toml"
    subject.write_text(f'sex = "male"\nheight_m = 1.74\nmass_kg = 80.0\n[landmarks]\n{rows}\n')
    out = tmp_path / "out" / "S.urdf"
    assert main(["urdf", "--subject", str(subject), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and err.count("\n") == 1, err
    assert not out.parent.exists()


# --- 7. too short, interrupted, out of memory, no permission -------------------------------------
def test_demo_rate_too_low_writes_nothing(tmp_path, capsys):
    assert main(["demo", "--rate", "0", "-o", str(tmp_path / "d")]) == 2
    assert "--rate 0: the sampling rate of the synthetic movements must be > 0 Hz" in capsys.readouterr().err
    assert main(["demo", "--rate", "1", "-o", str(tmp_path / "d")]) == 2
    assert "--rate 1 Hz is too low for the synthetic movements: descent, static and ascent need at least 3 frames" \
           in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_memory_and_permission_errors_are_one_line(tmp_path, capsys, monkeypatch):
    import hkf.demo
    import hkf.outputs

    def no_memory(*args, **kwargs):
        raise MemoryError()

    monkeypatch.setattr(hkf.demo, "run_demo", no_memory)
    assert main(["demo", "--rate", "4", "--no-plots", "-o", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hkf demo: error: trial too long for the memory of this machine: ") and " frames, try " in err
    assert err.count("\n") == 1 and not (tmp_path / "d").exists()
    assert not [p for p in tmp_path.iterdir()]  # no temporary folder either

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / "m"))

    monkeypatch.setattr(hkf.outputs.tempfile, "mkdtemp", denied)
    args = ["urdf", "--sex", "male", "--height", "1.8", "--mass", "80", "-o", str(tmp_path / "m" / "S.urdf")]
    assert main(args) == 2
    assert capsys.readouterr().err == f"hkf urdf: error: Permission denied: {tmp_path / 'm'}\n"
    with pytest.raises(PermissionError):
        main(["--debug"] + args)


def _walk_toml(tmp_path, dynamic, options=""):
    path = tmp_path / "walk.toml"
    path.write_text(
        f'name = "walk"\n[subject]\nsex = "male"\nheight_m = 1.80\nmass_kg = 72.6\n[markers]\n'
        f'static = "{GAIT / "subject01_static.trc"}"\ndynamic = "{dynamic}"\n'
        f'[[force_plates]]\nexternal_loads = "{GAIT / "subject01_walk1_grf.xml"}"\n{options}')
    return path


@needs_gait
def test_one_frame_trial_is_refused(tmp_path, capsys):
    walk = read_trc(GAIT / "subject01_walk1.trc")
    one = write_trc(tmp_path / "one.trc", type(walk)(walk.time_s[:1], walk.labels, walk.data[:1], walk.rate_hz))
    assert main(["id", str(_walk_toml(tmp_path, one)), "-o", str(tmp_path / "out")]) == 2
    assert "one.trc has 1 frame(s); a trial needs at least 10" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# --- 4. crop ----------------------------------------------------------------------------------
@needs_gait
def test_markers_missing_at_the_start_need_crop(tmp_path, capsys):
    walk = read_trc(GAIT / "subject01_walk1.trc")
    data = walk.data.copy()
    data[:15, walk.labels.index("R.Thigh.Upper")] = 0.0  # occluded, written as 0 0 0 like real exports
    dynamic = write_trc(tmp_path / "holed.trc", walk.replace_data(data))
    assert main(["id", str(_walk_toml(tmp_path, dynamic)), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "R.Thigh.Upper frames 0–14" in err and 'crop = "longest_complete"' in err
    assert not (tmp_path / "out").exists()
    trial = _walk_toml(tmp_path, dynamic, '[options]\ncrop = "longest_complete"\n')
    assert main(["id", str(trial), "-o", str(tmp_path / "out")]) == 0
    sto = read_sto(tmp_path / "out" / "walk_no_contact_joint_loads.sto")
    assert sto.time_s[0] == pytest.approx(walk.time_s[15]) and len(sto.time_s) == len(walk.time_s) - 15
    assert sto.header["hkf_crop"].startswith(f"frames 15–{len(walk.time_s) - 1} of {len(walk.time_s)}")
    # zero_is_missing = false: the zeros are taken as positions, and the thigh cluster's shape refuses them
    literal = tmp_path / "literal.toml"
    literal.write_text(_walk_toml(tmp_path, dynamic).read_text().replace("[markers]\n", "[markers]\nzero_is_missing = false\n"))
    with pytest.raises(HkfError, match=r"cluster femur .* departs from its static shape .* at frames 0–1\d"):
        load_trial(literal)


# --- 9. the real exports and the example trial files -------------------------------------------
@pytest.mark.parametrize("example, data, n_plates", [
    ("gait2354_walk.toml", GAIT, 1), ("gc6_dm_smooth1.toml", GC6, 1), ("gc6_dm_bouncy5.toml", GC6, 1),
    ("gc4_jw_gait.toml", SHARED / "gc4_jw_gait", 2)])
@pytest.mark.slow
def test_example_trials_run_hkf_id(tmp_path, caplog, example, data, n_plates):
    """Every shipped example trial runs `hkf id` on the real exports as they are."""
    if not data.is_dir():
        pytest.skip(f"{data} not present")
    with caplog.at_level(logging.WARNING):
        assert main(["id", str(EXAMPLES / example), "-o", str(tmp_path / "out")]) == 0
    trial = load_trial(EXAMPLES / example)
    kin, plates = trial.kinematics, trial.plates
    # the one force on calcn_r of each ExternalLoads XML; GC4: the right foot crosses two plates
    assert [p.body for p in plates] == ["foot"] * n_plates
    peak = sum(p.force_n[:, 1] for p in plates).max() / (trial.model.subject.mass_kg * 9.81)
    assert 0.9 < peak < 1.6, peak  # walking: about 1.1–1.3 body weights
    sto = read_sto(next((tmp_path / "out").glob("*_no_contact_joint_loads.sto")))
    assert len(sto.time_s) == len(kin.time_s) and sto.header["hkf_crop"] == "none (whole trial)"
    if data == GC6:
        # knee/ankle landmarks are 0 0 0 in every dynamic frame: reconstructed from the clusters
        assert "lat_epicondyle" in kin.methods["reconstructed"] and "lat_malleolus" in kin.methods["reconstructed"]
        assert "zero load in the 1 marker frame(s) outside the plate record" in caplog.text  # the STO starts 1 ms late
        assert np.all(np.isfinite(kin.q))


@needs_gait
def test_external_loads_equal_the_explicit_columns(tmp_path):
    explicit = _walk_toml(tmp_path, GAIT / "subject01_walk1.trc").read_text().split("[[force_plates]]")[0] + (
        f'[[force_plates]]\nfile = "{GAIT / "subject01_walk1_grf.mot"}"\n'
        'force = ["ground_force_vx", "ground_force_vy", "ground_force_vz"]\n'
        'cop = ["ground_force_px", "ground_force_py", "ground_force_pz"]\n'
        'moment = ["ground_torque_x", "ground_torque_y", "ground_torque_z"]\n')
    (tmp_path / "explicit.toml").write_text(explicit)
    a = load_trial(tmp_path / "explicit.toml").plates[0]
    b = load_trial(EXAMPLES / "gait2354_walk.toml").plates[0]
    np.testing.assert_array_equal(a.force_n, b.force_n)
    np.testing.assert_array_equal(a.cop_m, b.cop_m)


def test_subject_file_keys_name_the_nearest(tmp_path):
    from hkf.urdf_gen.subject import Subject, SubjectError

    path = tmp_path / "s.toml"
    path.write_text('sex = "male"\nheigth_m = 1.8\nmass_kg = 80.0\n')
    with pytest.raises(SubjectError, match=r"s.toml: unknown key 'heigth_m'; did you mean 'height_m'\?"):
        Subject.from_toml(path)
    path.write_text('sex = "male"\nheight_m = 1.8\nmass_kg = 80.0\n[anthropometrics]\nthigh_lenght_m = 0.4\n')
    with pytest.raises(SubjectError, match=r"s.toml: unknown anthropometric 'thigh_lenght_m'; did you mean "
                                           r"'thigh_length_m'\?"):
        Subject.from_toml(path)
