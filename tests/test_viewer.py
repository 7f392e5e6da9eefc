"""hkf view (hkf.viewer): one self-contained HTML page per trial, checked in Python and in a real
headless browser (playwright driving Debian's Chromium; skipped where either is missing)."""

import base64
import json
import math
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hkf.cli import main
from hkf.demo import run_demo
from hkf.io import read_sto
from hkf.model import build_model
from hkf.movements import synthetic_movement
from hkf.outputs import output_folder, verify_manifest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run"]
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "opensim_gait2354_subject01"
RATE_HZ = 5.0  # the demo's PK posture at 5 Hz: 34 frames


@pytest.fixture(scope="module")
def motion():
    """The demo's PK movement at :data:`RATE_HZ` and its model."""
    model = build_model()
    return model, synthetic_movement(model, "PK", rate_hz=RATE_HZ).q


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """``hkf demo`` output of one posture at a low rate (its URDF, sidecar, meshes and tables)."""
    out = tmp_path_factory.mktemp("out") / "demo"
    with output_folder(out, command="hkf demo (one posture)") as tmp:  # as hkf demo writes it
        run_demo(tmp, rate_hz=RATE_HZ, postures=("PK",), plots=False)
    return out


@pytest.fixture(scope="module")
def page(demo, tmp_path_factory):
    html = tmp_path_factory.mktemp("page") / "demo.html"
    assert main(["view", str(demo), "-o", str(html)]) == 0
    return html


def _data(html: Path) -> dict:
    text = html.read_text(encoding="utf-8")
    match = re.search(r'<script type="application/json" id="hkf-data">(.*?)</script>', text, re.S)
    return json.loads(match.group(1))


def _decode(text: str, dtype, width: int) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype=dtype).reshape(-1, width)


def test_page_is_one_self_contained_file(page, demo):
    text = page.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and page.stat().st_size < 5e6
    assert not re.search(r"<script[^>]+src=|<link\b|<img\b|@import|url\(", text)  # nothing fetched
    assert "THREE.OrbitControls" in text and "MIT" in text  # three.js inside, with its licence
    verify_manifest(demo)  # the page was not written into the output folder


def test_page_holds_the_trial_as_forward_kinematics_and_result_columns(page, demo, motion):
    model, q = motion
    FRAMES = len(q)
    data = _data(page)
    (trial,) = data["trials"]
    assert trial["name"] == "synthetic_PK_male" and trial["frames"] == trial["source_frames"] == FRAMES
    assert any("SYNTHETIC" in n for n in trial["notes"]) and not any("held at the lab origin" in n for n in trial["notes"])
    # body poses: Pinocchio FK of the (re-made, checked) demo movement, pelvis pose included
    poses = _decode(trial["poses"], "<f4", 5 * 7).reshape(FRAMES, 5, 7)
    data_pin = model.pin_model.createData()
    for k in (0, FRAMES // 2, FRAMES - 1):
        pin.framesForwardKinematics(model.pin_model, data_pin, q[k])
        for b, body in enumerate(("pelvis", "femur", "tibia", "foot")):
            M = data_pin.oMf[model.body_frame_ids[body]]
            assert np.allclose(poses[k, b, :3], M.translation, atol=1e-6)
            quat = pin.Quaternion(M.rotation).coeffs()  # x, y, z, w
            assert abs(abs(np.dot(poses[k, b, 3:], quat)) - 1) < 1e-6
    assert not np.allclose(poses[0, 0, :3], poses[FRAMES // 2, 0, :3])  # the pelvis moves
    # loads: two plates (knee-floor, foot) and the two contact pairs of PK; both conditions
    assert len(trial["ground"]) == 2 and len(trial["contact"]) == 2
    conditions = {c["name"]: c for c in trial["conditions"]}
    assert list(conditions) == ["contact", "no_contact"] and conditions["contact"]["contact_applied"]
    assert not conditions["no_contact"]["contact_applied"]
    forces = read_sto(demo / "synthetic_PK_male_contact_muscle_forces.sto")
    c = conditions["contact"]
    elements = data["muscles"]["element_names"]
    activation = _decode(c["activation"], "u1", len(elements))  # % of maximum per element, rounded
    max_n = model.muscles.max_force_n(float(forces.header["hkf_specific_tension_n_per_cm2"]))
    for name in ("Vastus Lateralis (inferior) 1", "Biceps Femoris Longus 1", "Soleus (medial) 1"):
        k = elements.index(name)
        assert np.array_equal(activation[:, k], np.clip(np.round(100 * forces.column(name) / max_n[k]), 0, 254))
    assert activation.max() > 5  # the muscles are active somewhere
    sto = read_sto(demo / "synthetic_PK_male_contact_tibial_force.sto")
    tibial_bw = _decode(c["tibial_bw"], "<f4", 3)
    assert np.allclose(tibial_bw[:, 0], sto.column("tibial_compression_bw"), atol=1e-5)
    assert np.allclose(tibial_bw[:, 1], sto.column("tibial_ap_shear_bw"), atol=1e-5)
    # the femur-on-tibia arrow starts at the tibia origin and is as long as the force
    force = _decode(c["tibial"]["force"], "<f4", 3)
    assert np.allclose(np.linalg.norm(force, axis=1) / data["body_weight_n"], np.linalg.norm(tibial_bw, axis=1),
                       atol=1e-4)
    assert np.allclose(_decode(c["tibial"]["point"], "<f4", 3), poses[:, 2, :3])
    # meshes: the five bodies; muscles: every element's path
    assert sorted(data["meshes"]) == sorted(data["bodies"]) == sorted(["pelvis", "femur", "tibia", "foot", "patella"])
    assert len(data["muscles"]["element_start"]) == len(data["muscles"]["element_names"]) + 1 == 162


def test_tables_without_the_motion_show_their_pelvis_and_decimate(demo, motion, tmp_path, capsys):
    """Result tables whose movement cannot be re-made: the kinematics table's pelvis pose is shown, or,
    in a table without it, the pelvis is held at the origin, and the page says so; max_frames
    decimates and says so too."""
    from hkf.io import write_sto

    model, q = motion
    FRAMES = len(q)
    folder = tmp_path / "run"
    folder.mkdir()
    for path in demo.glob("synthetic_PK_male_*.sto"):
        if "bands" not in path.name:
            shutil.copy(path, folder / path.name.replace("synthetic_PK_male", "squat"))
    html = tmp_path / "squat.html"
    assert main(["view", str(folder), "-o", str(html)]) == 2  # no URDF there, none given
    err = capsys.readouterr().err
    assert "no URDF in the folder; give the trial file (--trial TRIAL.toml) or the model" in err and err.count("\n") == 1
    args = ["view", str(folder), "--model", str(demo / "generic_male.urdf"), "--max-frames", "10", "-o", str(html)]
    assert main(args) == 0
    assert f"wrote {html}" in capsys.readouterr().out
    (trial,) = _data(html)["trials"]
    stride = math.ceil(FRAMES / 10)
    assert trial["stride"] == stride and trial["frames"] == len(range(0, FRAMES, stride))
    assert any(f"every {stride}th of {FRAMES} frames" in n for n in trial["notes"])
    assert any("no ground reaction" in n for n in trial["notes"]) and trial["ground"] == []
    poses = _decode(trial["poses"], "<f4", 35).reshape(trial["frames"], 5, 7)
    np.testing.assert_allclose(poses[:, 0, :3], q[::stride, :3], atol=1e-6)  # the pelvis of the kinematics table
    time = np.frombuffer(base64.b64decode(trial["time"]), "<f4")
    assert np.allclose(time, read_sto(folder / "squat_kinematics.sto").time_s[::stride])
    # a kinematics table with the joint coordinates only
    table = read_sto(folder / "squat_kinematics.sto")
    keep = [i for i, label in enumerate(table.labels) if not label.startswith("pelvis_")]
    write_sto(folder / "squat_kinematics.sto", replace(table, labels=tuple(table.labels[i] for i in keep),
                                                       data=table.data[:, keep], units=tuple(table.units[i] for i in keep)))
    assert main(args) == 0
    (trial,) = _data(html)["trials"]
    assert any("held at the lab origin" in n for n in trial["notes"])
    poses = _decode(trial["poses"], "<f4", 35).reshape(trial["frames"], 5, 7)
    assert np.allclose(poses[:, 0, :3], 0) and np.allclose(poses[:, 0, 3:], [0, 0, 0, 1])


def test_opensim_named_tables_show_the_same_motion_and_activations(demo, page, tmp_path):
    """A folder written with OpenSim's names (hkf demo --opensim-names) gives the page of hkf's names."""
    out = tmp_path / "osim"
    with output_folder(out, command="hkf demo --opensim-names (one posture)") as tmp:
        run_demo(tmp, rate_hz=RATE_HZ, postures=("PK",), plots=False, contact_uncertainty=0, opensim_names=True)
    assert "knee_angle_r" in read_sto(out / "synthetic_PK_male_kinematics.sto").labels
    html = tmp_path / "osim.html"
    assert main(["view", str(out), "-o", str(html)]) == 0
    (mine,), (theirs,) = _data(html)["trials"], _data(page)["trials"]
    for key in ("poses", "angles", "time"):
        assert mine[key] == theirs[key], key
    for a, b in zip(mine["conditions"], theirs["conditions"]):
        assert a["activation"] == b["activation"] and a["tibial_bw"] == b["tibial_bw"]


def test_bad_sources_are_one_line_errors(demo, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for args, message in (
        (["view", str(tmp_path / "empty"), "-o", str(tmp_path / "x.html")], "no trial results"),
        (["view", str(tmp_path / "nothing.txt"), "-o", str(tmp_path / "x.html")], "neither a result folder nor a trial"),
        (["view", str(demo), "-o", str(demo / "inside.html")], "hkf output folder; write the page elsewhere"),
        (["view", str(demo), "-o", str(tmp_path / "x.png")], "the output must be FILE.html"),
    ):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.html").exists() and not (demo / "inside.html").exists()


@pytest.mark.skipif(not DATA.is_dir(), reason=f"{DATA} not present")
def test_a_lab_trial_file_shows_its_motion_and_ground_reaction(tmp_path, capsys):
    trial = tmp_path / "walk.toml"
    trial.write_text(
        f'name = "walk"\n[subject]\nsex = "male"\nheight_m = 1.80\nmass_kg = 72.6\ngeometry_from_static = true\n'
        f'[markers]\nstatic = "{DATA / "subject01_static.trc"}"\ndynamic = "{DATA / "subject01_walk1.trc"}"\n'
        f'markerset = "gait2354"\n[[force_plates]]\nfile = "{DATA / "subject01_walk1_grf.mot"}"\n'
        'force = ["ground_force_vx", "ground_force_vy", "ground_force_vz"]\n'
        'cop = ["ground_force_px", "ground_force_py", "ground_force_pz"]\n'
        'moment = ["ground_torque_x", "ground_torque_y", "ground_torque_z"]\nbody = "foot"\n'
        '[contact]\nsource = "none"\n')
    html = tmp_path / "walk.html"
    assert main(["view", str(trial), "-o", str(html)]) == 0
    (shown,) = _data(html)["trials"]
    assert shown["conditions"] == [] and len(shown["ground"]) == 1
    force = _decode(shown["ground"][0]["force"], "<f4", 3)
    assert force[:, 1].max() > 500  # the stance phase's vertical ground reaction, N
    poses = _decode(shown["poses"], "<f4", 35).reshape(shown["frames"], 5, 7)
    pelvis = poses[:, 0, :3]  # the trial's pelvis pose, lab frame: mid-ASIS about 1 m up, rising and falling
    assert 0.8 < pelvis[:, 1].mean() < 1.2 and np.ptp(pelvis[:, 1]) > 0.02


# --- in a real browser ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; it is in hkf's [test] extra)")
    if not CHROMIUM.is_file():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


def test_the_page_runs_in_a_headless_browser(browser, page, motion):
    from io import BytesIO

    from PIL import Image

    FRAMES = len(motion[1])
    tab = browser.new_page(viewport={"width": 1100, "height": 750})
    problems = []
    tab.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    tab.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    tab.on("request", lambda r: problems.append(f"request: {r.url}") if not r.url.startswith(("file:", "data:")) else None)
    tab.goto(page.as_uri())
    tab.wait_for_function("window.hkfViewer && window.hkfViewer.ready", timeout=30000)
    viewer = "window.hkfViewer"
    assert tab.evaluate(f"{viewer}.frames") == FRAMES
    assert tab.evaluate(f"{viewer}.trials") == ["synthetic_PK_male"]
    assert tab.evaluate(f"{viewer}.condition") == "contact"
    assert tab.evaluate("document.querySelectorAll('canvas').length") == 1
    assert tab.evaluate(f"(() => {{ const gl = {viewer}.renderer.getContext(); return (gl instanceof WebGL2RenderingContext"
                        " || gl instanceof WebGLRenderingContext) && !gl.isContextLost(); })()")
    assert tab.evaluate("document.getElementById('frame').max") == str(FRAMES - 1)
    femur_first = tab.evaluate(f"{viewer}.bodyMatrix('femur')")
    # drag the time slider to three quarters: another frame is shown, the femur has moved
    box = tab.locator("#frame").bounding_box()
    tab.mouse.click(box["x"] + 0.75 * box["width"], box["y"] + box["height"] / 2)
    frame = tab.evaluate(f"{viewer}.frame")
    assert abs(frame - 0.75 * (FRAMES - 1)) <= 2
    assert f"frame {frame + 1}/{FRAMES}" in tab.inner_text("#time")
    assert not np.allclose(tab.evaluate(f"{viewer}.bodyMatrix('femur')"), femur_first, atol=1e-3)
    tab.keyboard.press("ArrowRight")
    assert tab.evaluate(f"{viewer}.frame") == frame + 1
    # play runs the clock forward, pause stops it
    tab.evaluate(f"{viewer}.setFrame(0)")
    tab.click("#play")
    tab.wait_for_function(f"{viewer}.frame > 0", timeout=10000)
    tab.click("#play")
    assert not tab.evaluate(f"{viewer}.playing")
    # the other condition: no contact arrows, other tibial numbers
    tab.select_option("#condition", label="no contact")
    assert tab.evaluate(f"{viewer}.condition") == "no_contact"
    assert "thigh-calf" not in tab.inner_text("#info") and "tibial force (no_contact)" in tab.inner_text("#info")
    # something is drawn: the canvas is not one flat colour
    pixels = np.asarray(Image.open(BytesIO(tab.locator("canvas").screenshot())).convert("RGB"), float)
    assert pixels.std() > 5 and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50
    assert problems == []
    tab.close()
