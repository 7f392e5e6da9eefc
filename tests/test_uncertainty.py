"""Contact uncertainty (hkf.uncertainty): draws with Table 3-2's means and SDs, and bands that
collapse onto the ordinary contact run when the SDs are zero."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from hkf.cli import main
from hkf.contact import load_contact_norms, normative_contact
from hkf.io import read_sto
from hkf.model import build_model
from hkf.movements import synthetic_movement
from hkf.study import analyse_trial
from hkf.uncertainty import contact_uncertainty, sample_normative_contacts


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.mark.parametrize("posture", ["HS", "DUK"])
def test_draws_have_the_table_means_and_sds(model, posture):
    contact = normative_contact(model, posture)
    row = load_contact_norms()[(posture, "male")]
    draws = sample_normative_contacts(contact, 4000, seed=1)
    force = np.array([d.tc_force_n for d in draws])
    cof_mm = 1e3 * np.array([d.tc_cof_m for d in draws])
    onset = np.degrees([d.onset_rad for d in draws])
    assert force.mean() == pytest.approx(row.tc_force_n, rel=0.05)
    assert force.std() == pytest.approx(row.sd["tc_force_n"], rel=0.10)
    assert force.min() > 0
    assert cof_mm.mean() == pytest.approx(row.tc_cof_mm, abs=0.1 * row.sd["tc_cof_mm"] + 0.5)
    assert onset.max() < math.degrees(contact.max_angle_rad) - 1.0 + 1e-9  # the ramp stays defined
    assert onset.mean() == pytest.approx(row.onset_deg, abs=0.5)
    again = sample_normative_contacts(contact, 4000, seed=1)
    assert [d.tc_force_n for d in again] == list(force)  # deterministic for a seed
    if row.hg_n:
        hg = np.array([d.hg_force_n for d in draws])
        assert hg.mean() == pytest.approx(contact.hg_force_n, rel=0.05)


def test_bands_collapse_onto_the_contact_run_when_the_sds_are_zero(model):
    mv = synthetic_movement(model, "HS", rate_hz=20)
    contact = normative_contact(model, "HS")
    norms = load_contact_norms()
    row = norms[("HS", "male")]
    norms[("HS", "male")] = dataclasses.replace(row, sd={k: 0.0 for k in row.sd})
    bands = contact_uncertainty(model, mv, wrenches=mv.wrenches_without_contact, contact=contact, n_samples=3,
                                norms=norms)
    reference = analyse_trial(model, mv, name="HS", wrenches=mv.wrenches_without_contact,
                              contact_pairs=contact.pairs(model, mv.q), posture="HS", phases=mv.phases,
                              synthetic=True).conditions["contact"].tibial
    for name in ("compression_bw", "ap_shear_bw", "ml_shear_bw"):
        for side in (0, 1):
            np.testing.assert_allclose(getattr(bands, name)[side], getattr(reference, name), atol=1e-6)
    assert (bands.frames_with_reserve == bands.frames_with_reserve[0]).all()


def test_bands_are_ordered_and_widen_with_contact(model):
    mv = synthetic_movement(model, "PK", rate_hz=20)
    bands = contact_uncertainty(model, mv, wrenches=mv.wrenches_without_contact, contact=normative_contact(model, "PK"),
                                n_samples=8, seed=3)
    assert np.all(bands.compression_bw[0] <= bands.compression_bw[1])
    static = mv.phases.mask("static")
    width = bands.compression_bw[1] - bands.compression_bw[0]
    knee = mv.q[:, model.q_index["knee_flexion"]]
    low = knee < min(c.onset_rad for c in bands.contacts)  # no draw has contact there: no spread
    assert np.all(width[low] < 1e-12)
    assert width[static].min() > 0.01  # a real spread where the thigh presses on the calf
    lo, hi = bands.mean_band(static)["compression_bw"]
    assert lo < hi


ROOT = Path(__file__).resolve().parents[1]
WALK = ROOT / "examples" / "trials" / "gait2354_walk.toml"
DATA = ROOT.parent / "shared" / "data" / "opensim_gait2354_subject01"


def _walk_with(tmp_path: Path, contact: str) -> Path:
    """The shipped Gait2354 trial file with another [contact] table, written to tmp_path (paths made absolute)."""
    text = WALK.read_text(encoding="utf-8").replace('"../', f'"{WALK.parent}/../')
    head, _ = text.split("[contact]")
    path = tmp_path / f"walk_{len(list(tmp_path.glob('*.toml')))}.toml"
    path.write_text(head + "[contact]\n" + contact + "\n", encoding="utf-8")
    return path


@pytest.mark.skipif(not DATA.is_dir(), reason=f"{DATA} not present")
def test_hkf_run_contact_uncertainty_needs_normative_contact(tmp_path, capsys):
    normative = _walk_with(tmp_path, 'source = "normative"\nposture = "FS"')
    assert main(["run", str(normative), "-o", str(tmp_path / "out"), "--contact-uncertainty", "3"]) == 0
    bands = read_sto(tmp_path / "out" / "subject01_walk1_contact_bands.sto")
    assert bands.header["hkf_contact_draws"] == "3" and "band over 3 draws" in capsys.readouterr().out
    plain = _walk_with(tmp_path, 'source = "none"')
    assert main(["run", str(plain), "-o", str(tmp_path / "out2"), "--contact-uncertainty", "3"]) == 2
    assert "samples normative contact" in capsys.readouterr().err
    assert not (tmp_path / "out2").exists()
