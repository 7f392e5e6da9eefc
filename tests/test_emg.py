"""hkf.emg on synthetic signals: reading, delay, envelope, MVC, time normalisation, metrics, model comparison."""

import ezc3d
import numpy as np
import pytest

from hkf import emg as E
from hkf.io import LabFileError, TimeSeries, write_csv

RATE = 2000.0


def am_noise(duration_s=8.0, f_mod=0.2, seed=0, sigma=1.0):
    t = np.arange(int(duration_s * RATE)) / RATE
    modulation = 1.0 + 0.8 * np.sin(2 * np.pi * f_mod * t)
    return t, modulation, sigma * modulation * np.random.default_rng(seed).standard_normal(len(t))


def series(t, data, labels, units=None):
    data = np.asarray(data, float).reshape(len(t), -1)
    return TimeSeries(t, tuple(labels), data, RATE, tuple(units or ["V"] * len(labels)))


def r2_linear(x, y):
    return np.corrcoef(x, y)[0, 1] ** 2


# ------------------------------------------------------------------ envelope


def test_envelope_recovers_am_modulation():
    t, m, x = am_noise()
    inner = (t > 1.0) & (t < 7.0)
    expected = np.sqrt(2 / np.pi) * m  # E|N(0, m²)| = m·√(2/π)
    env = E.linear_envelope(x, RATE)  # thesis: 2 Hz single pass
    assert r2_linear(env[inner], m[inner]) >= 0.95
    lag = int(round(np.sqrt(2) / (2 * np.pi * 2.0) * RATE))  # low-frequency delay of the single pass
    np.testing.assert_allclose(env[inner][lag:].mean(), expected[inner][:-lag].mean(), rtol=0.03)
    zp = E.linear_envelope(x, RATE, zero_phase=True)
    assert r2_linear(zp[inner], m[inner]) >= 0.98
    np.testing.assert_allclose(zp[inner] / expected[inner], 1.0, atol=0.15)
    # column-wise, any axis
    two = E.linear_envelope(np.column_stack([x, 2 * x]), RATE)
    np.testing.assert_allclose(two[:, 1], 2 * two[:, 0], rtol=1e-9)
    np.testing.assert_allclose(E.linear_envelope(np.column_stack([x, 2 * x]).T, RATE, axis=1), two.T)
    with pytest.raises(E.EmgError, match="Nyquist"):
        E.linear_envelope(x, 3.0)


def test_remove_delay_shifts_time_only():
    t, _, x = am_noise(1.0)
    s = series(t, x, ["VL"])
    out = E.remove_delay(s, E.THESIS_DELAY_S)
    np.testing.assert_allclose(out.time_s, t - 0.014)
    np.testing.assert_array_equal(out.data, s.data)


# ------------------------------------------------------------ reading files


def test_read_emg_from_csv_and_c3d(tmp_path):
    t, _, x = am_noise(0.5)
    path = write_csv(tmp_path / "emg.csv", series(t, np.column_stack([x, -x]), ["ch1", "ch2"], ["mV", "mV"]))
    s = E.read_emg(path, {"ch2": "VL"}, rate_hz=RATE)
    assert s.labels == ("VL",) and s.units == ("mV",)
    np.testing.assert_allclose(s.data[:, 0], -x, rtol=1e-9)
    with pytest.raises(LabFileError, match=r"rate_hz=1000 Hz was stated but the file is sampled at 2000 Hz"):
        E.read_emg(path, rate_hz=1000)
    with pytest.raises(E.EmgError, match=r"no channels \['RF'\]; channels present: \['ch1', 'ch2'\]"):
        E.read_emg(path, ["RF"])

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("M",)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["data"]["points"] = np.ones((4, 1, 10))
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("EMG1", "EMG2")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("V", "V")
    analogs = np.zeros((1, 2, 100))
    analogs[0, 1] = np.linspace(-1, 1, 100)
    c["data"]["analogs"] = analogs
    c3d_path = tmp_path / "t.c3d"
    c.write(str(c3d_path))
    d = E.read_emg(c3d_path, {"EMG2": "VM"}, rate_hz=1000.0)
    assert d.labels == ("VM",) and d.rate_hz == 1000.0
    np.testing.assert_allclose(d.data[:, 0], np.linspace(-1, 1, 100), atol=1e-6)
    with pytest.raises(LabFileError, match="rate_hz=2000.0 Hz"):
        E.read_emg(c3d_path, rate_hz=2000.0)


def test_csv_with_uneven_sampling_is_refused(tmp_path):
    t = np.r_[0.0, 0.001, 0.002, 0.004, 0.005]
    path = write_csv(tmp_path / "uneven.csv", TimeSeries(t, ("VL",), np.zeros((5, 1)), 1000.0, ("V",)))
    with pytest.raises(LabFileError, match="not uniformly sampled"):
        E.read_emg(path)


# ---------------------------------------------------------------------- MVC


def test_mvc_normalisation_and_process_emg():
    t, _, _ = am_noise(4.0)
    rng = np.random.default_rng(3)
    noise = rng.standard_normal((len(t), 2))
    mvc_trials = {
        "leg_extension": series(t, 2.0 * noise[:, 0], ["VL"]),
        "prone_flexion": series(t, 1.0 * noise[:, 1], ["BF"]),
        "second_extension": series(t, 1.5 * noise[:, 0], ["VL"]),
    }
    ref = E.mvc_amplitudes(mvc_trials, ["VL", "BF"])
    np.testing.assert_allclose(ref["VL"], E.linear_envelope(2.0 * noise[:, 0], RATE).max())
    task = series(t, np.column_stack([1.0 * noise[:, 0], 0.5 * noise[:, 1]]), ["VL", "BF"])
    out = E.process_emg(task, mvc_trials, delay_s=E.THESIS_DELAY_S)
    assert out.units == ("%MVC", "%MVC")
    np.testing.assert_allclose(out.time_s, t - 0.014)
    np.testing.assert_allclose(out.data, 100 * E.linear_envelope(task.data, RATE) / [ref["VL"], ref["BF"]])
    # half the MVC amplitude -> ≈ 50 %MVC on average (peak envelope slightly above the mean)
    assert 40 < out.data[:, 0].mean() < 55

    with pytest.raises(E.EmgError, match=r"no MVC trial for muscle 'RF'"):
        E.mvc_amplitudes(mvc_trials, ["VL", "RF"])
    with pytest.raises(E.EmgError, match=r"muscle 'VL': it is not a channel of trials \['prone_flexion'\]"):
        E.mvc_amplitudes(mvc_trials, ["VL"], assignment={"VL": ["prone_flexion"]})
    with pytest.raises(E.EmgError, match="names unknown trials"):
        E.mvc_amplitudes(mvc_trials, ["VL"], assignment={"VL": ["squat"]})
    with pytest.raises(E.EmgError, match=r"no MVC trial for muscle 'RF'"):
        E.process_emg(series(t, noise[:, 0], ["RF"]), mvc_trials, delay_s=0.0)
    with pytest.raises(E.EmgError, match="task channel in 'mV'"):
        E.process_emg(series(t, noise[:, 0], ["VL"], ["mV"]), mvc_trials, delay_s=0.0)
    with pytest.raises(E.EmgError, match="no MVC reference for"):
        E.normalise_to_mvc(task, {"VL": 1.0})


# -------------------------------------------------- time normalisation, metrics


def test_time_normalise_is_exact_for_linear_data():
    t = np.linspace(0.0, 2.0, 201)
    y = np.column_stack([3 * t + 1, -t])
    percent, v = E.time_normalise(t, y, 0.5, 1.5)
    np.testing.assert_allclose(percent, np.arange(101.0))
    np.testing.assert_allclose(v[:, 0], 3 * (0.5 + percent / 100) + 1)
    assert v.shape == (101, 2)
    with pytest.raises(E.EmgError, match="not an interval inside the samples"):
        E.time_normalise(t, y, 1.5, 2.5)


def test_rmsd_and_quadratic_r2_match_hand_values():
    assert E.rmsd([0, 1, 2, 3], [1, 1, 1, 1]) == pytest.approx(np.sqrt(1.5))
    x = np.array([-2.0, -1, 0, 1, 2])
    y = np.array([0.0, 1, 0, 1, 0])
    # by hand: c1 = 0, c2 = -1/7, c0 = 24/35; SS_res = 1120/1225, SS_tot = 1.2 -> R² = 5/21
    assert E.quadratic_r2(x, y) == pytest.approx(5 / 21, rel=1e-12)
    assert E.quadratic_r2(x, 2 - x + 0.5 * x**2) == pytest.approx(1.0)
    assert np.isnan(E.quadratic_r2(x, np.ones(5)))
    with pytest.raises(E.EmgError, match="differ in shape"):
        E.rmsd([1, 2], [1, 2, 3])


def test_compare_sites_averages_repetitions_then_participants():
    x = np.array([-2.0, -1, 0, 1, 2])
    y = np.array([0.0, 1, 0, 1, 0])
    reference = {"P01": np.vstack([y + 1, y - 1]), "P02": 2 - x + 0.5 * x**2}
    proxy = {"P01": x, "P02": np.vstack([x, x])}
    c = E.compare_sites(reference, proxy)
    r1, r2 = E.rmsd(x, y), E.rmsd(x, 2 - x + 0.5 * x**2)
    np.testing.assert_allclose(c.rmsd, [r1, r2])
    np.testing.assert_allclose(c.r2, [5 / 21, 1.0])
    np.testing.assert_allclose([c.rmsd_mean, c.rmsd_sd], [np.mean([r1, r2]), np.std([r1, r2], ddof=1)])
    np.testing.assert_allclose(c.r2_mean, (5 / 21 + 1) / 2)
    assert c.meets() == (c.rmsd_mean < 10, False)
    with pytest.raises(E.EmgError, match="participants differ"):
        E.compare_sites(reference, {"P01": x})


# ------------------------------------------------------------- model vs EMG


def test_muscle_percent_max_and_model_comparison_plot(tmp_path):
    forces = np.array([[10.0, 20.0, 30.0], [0.0, 40.0, 60.0]])
    max_force = np.array([100.0, 100.0, 60.0])
    pm = E.muscle_percent_max(forces, max_force, [0, 0, 1], ["Vastus Lateralis", "Biceps Femoris"])
    np.testing.assert_allclose(pm["Vastus Lateralis"], [15.0, 20.0])
    np.testing.assert_allclose(pm["Biceps Femoris"], [50.0, 100.0])

    t = np.linspace(0.0, 2.0, 201)
    emg = TimeSeries(t, ("VL", "BF"), np.column_stack([np.full_like(t, 30.0), 10 + 10 * t]), 100.0, ("%MVC",) * 2)
    tm = np.linspace(0.0, 2.0, 21)
    model = {
        "with contact": {"Vastus Lateralis": np.full_like(tm, 20.0), "Biceps Femoris": 10 + 10 * tm},
        "without contact": {"Vastus Lateralis": np.full_like(tm, 26.0), "Biceps Femoris": 10 + 10 * tm},
    }
    cmp = E.compare_model_to_emg(emg, tm, model, (0.5, 1.5))
    assert cmp.muscles == {"VL": "Vastus Lateralis", "BF": "Biceps Femoris"}
    np.testing.assert_allclose(cmp.rmsd["with contact"]["VL"], 10.0)
    np.testing.assert_allclose(cmp.rmsd["without contact"]["VL"], 4.0)
    np.testing.assert_allclose(cmp.rmsd["with contact"]["BF"], 0.0, atol=1e-12)
    np.testing.assert_allclose(cmp.emg["BF"], 10 + 10 * (0.5 + cmp.percent / 100))
    fig = E.plot_model_vs_emg(cmp, tmp_path / "cmp.png", title="test")
    assert (tmp_path / "cmp.png").stat().st_size > 0 and len(fig.axes) == 2

    with pytest.raises(E.EmgError, match=r"EMG channels \['XX'\] name no model muscle"):
        E.compare_model_to_emg(TimeSeries(t, ("XX",), np.ones((201, 1)), 100.0, ("%MVC",)), tm, model, (0.5, 1.5))
    with pytest.raises(E.EmgError, match=r"has no force for \['Biceps Femoris'\]"):
        E.compare_model_to_emg(emg, tm, {"m": {"Vastus Lateralis": tm}}, (0.5, 1.5))


@pytest.mark.slow
def test_example_runs(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "emg_example.py"
    spec = importlib.util.spec_from_file_location("emg_example", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--out", str(tmp_path)]) == 0
    assert {"P01_squat_1.csv", "emg_sites.png", "model_vs_emg.png"} <= {p.name for p in tmp_path.iterdir()}
    assert "RMSD" in capsys.readouterr().out
