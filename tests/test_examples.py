"""Every example script runs on a short input (the scripts are part of the product)."""

import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # each runs a whole example script

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "opensim_gait2354_subject01"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generate_subject_urdf(tmp_path):
    model = load("generate_subject_urdf").main(["--out", str(tmp_path)])
    assert (tmp_path / "S01.urdf").is_file() and model.pin_model.nq == 20


def test_squat_inverse_dynamics(capsys):
    load("squat_inverse_dynamics").main(["--rate", "20"])
    out = capsys.readouterr().out
    assert "no contact" in out and "contact" in out


def test_contact_study(tmp_path):
    comparisons = load("contact_study").main(["--out", str(tmp_path), "--rate", "8", "--postures", "HS", "DUK"])
    assert all(c.knee_flexion_change_bwht < 0 for c in comparisons)


def test_specific_tension():
    rows = load("specific_tension").main(["--posture", "DK", "--rate", "8"])
    infeasible = {sigma: s.infeasible_frames for sigma, s in rows if s.condition == "no_contact"}
    assert infeasible[88.0] <= infeasible[61.0] <= infeasible[30.0]  # stronger muscles need fewer reserves


def test_moment_arm_table(tmp_path):
    out = tmp_path / "table.md"
    load("moment_arm_table").main(out)
    assert "quadriceps knee extension" in out.read_text()


@pytest.mark.skipif(not DATA.is_dir(), reason=f"{DATA} not present")
def test_walking_trial(tmp_path):
    assert load("walking_trial").main([str(DATA), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "subject01_walk1_no_contact_muscle_forces.sto").is_file()
