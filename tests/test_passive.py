"""Passive hip moment (hkf.passive) and its use in the static optimization."""

import numpy as np
import pytest

from hkf.model import build_model
from hkf.muscle_forces import static_optimization
from hkf.passive import passive_moments, riener_edrich_1999_hip_nm


def test_passive_hip_moment_resists_extension_and_flexion():
    hip = np.radians([-20.0, -10.0, 0.0, 30.0, 60.0, 90.0])
    m = riener_edrich_1999_hip_nm(hip, np.zeros_like(hip))
    assert np.all(np.diff(m) < 0)  # more flexing the further the hip is extended
    assert m[0] > 15.0 and m[0] - m[2] > 10.0  # the capsule and iliopsoas take up extension
    # knee extension stretches the hamstrings: at 60° hip flexion the straight knee pulls the hip less into flexion
    assert riener_edrich_1999_hip_nm(np.radians(60.0), 0.0) < riener_edrich_1999_hip_nm(np.radians(60.0), np.radians(90.0))


def test_passive_moments_fill_only_the_hip_flexion_column():
    model = build_model()
    q = model.q_reference({"hip_flexion": np.array([-15.0, 10.0])}, degrees=True)
    out = passive_moments("riener_edrich_1999", q)
    assert out.shape == (2, model.pin_model.nv)
    j = model.v_index["hip_flexion"]
    assert np.count_nonzero(np.delete(out, j, axis=1)) == 0 and np.all(out[:, j] != 0)
    with pytest.raises(ValueError, match="unknown passive-moment law"):
        passive_moments("hill", q)


def test_muscles_balance_what_the_passive_hip_leaves():
    """Push-off as on the GC4 walk: hip extended 16°, flexion and abduction moments; the passive law
    takes its share off the muscles and lowers rectus femoris, the flexor-abductor that crosses the knee."""
    model = build_model()
    q = model.q_reference({"hip_flexion": -16.0, "knee_flexion": 1.0, "ankle_flexion": 12.0}, degrees=True)[None]
    tau = np.zeros((1, model.pin_model.nv))
    for name, value in (("hip_flexion", 42.0), ("hip_adduction", -44.0), ("ankle_flexion", -69.0)):
        tau[0, model.v_index[name]] = value
    plain = static_optimization(model, q, tau)
    relieved = static_optimization(model, q, tau, passive="riener_edrich_1999")
    j = relieved.balanced.index("hip_flexion")
    passive = riener_edrich_1999_hip_nm(q[0, model.q_index["hip_flexion"]], q[0, model.q_index["knee_flexion"]])
    assert relieved.passive_nm[0, j] == pytest.approx(passive)
    produced = np.einsum("fnd,fn->fd", relieved.moment_arms_m, relieved.forces_n) + relieved.solution.reserves_nm
    cols = [model.v_index[c] for c in relieved.balanced]
    np.testing.assert_allclose(produced, tau[:, cols] - relieved.passive_nm, atol=1e-6)
    assert plain.passive_nm is None and plain.passive is None
    rf = [i for i, n in enumerate(model.muscles.names) if n.startswith("Rectus Femoris")]
    assert relieved.forces_n[0, rf].sum() < plain.forces_n[0, rf].sum()


def test_deep_flexion_is_flagged_as_beyond_the_walking_law(caplog):
    model = build_model()
    q = model.q_reference({"hip_flexion": np.array([10.0, 110.0]), "knee_flexion": np.array([20.0, 150.0])},
                          degrees=True)
    with caplog.at_level("WARNING", logger="hkf.passive"):
        out = passive_moments("riener_edrich_1999", q)
    assert "1 of 2 frames" in caplog.text
    assert out[1, model.v_index["hip_flexion"]] > 0  # the sense the warning is about


def test_trial_options_name_the_law_for_every_runner():
    """``hkf run`` and ``hkf batch`` take σ and the passive law from ``TrialInputs.analysis_options``."""
    from hkf.trial import TrialInputs

    model = build_model()
    plain = TrialInputs("t", model, None, [], options={})
    assert plain.analysis_options() == {"specific_tension_n_per_cm2": 30.0, "passive": None}
    assert plain.analysis_options(45.0)["specific_tension_n_per_cm2"] == 45.0
    set_ = TrialInputs("t", model, None, [], options={"passive_moments": "riener_edrich_1999",
                                                     "specific_tension_n_per_cm2": 61})
    assert set_.analysis_options() == {"specific_tension_n_per_cm2": 61.0, "passive": "riener_edrich_1999"}
