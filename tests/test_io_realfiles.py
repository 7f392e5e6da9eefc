"""hkf.io on real lab exports in ../shared/data (skipped where that folder is absent).

Each reader is checked against an independent parse of the same file (numpy's
text reader), so "reads" means "reads the numbers the file holds".
"""

import re
from pathlib import Path

import numpy as np
import pytest

from hkf import io

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
GC6, GC4, GAIT = DATA / "gc6_dm_gait", DATA / "gc4_jw_gait", DATA / "opensim_gait2354_subject01"

needs = {d: pytest.mark.skipif(not d.is_dir(), reason=f"{d} absent") for d in (GC6, GC4, GAIT)}


def independent_trc(path):
    """Labels, times and positions (F, M, 3) in the file's units, by numpy, zeros kept."""
    lines = path.read_text().splitlines()
    labels = re.split(r"\t+", lines[3].strip())[2:]
    table = np.genfromtxt(path, delimiter="\t", skip_header=5)
    table = table[~np.isnan(table).all(axis=1)]
    return labels, table[:, 1], table[:, 2 : 2 + 3 * len(labels)].reshape(len(table), len(labels), 3)


@pytest.mark.parametrize("name", ["DM_smooth1_new.trc", "DM_bouncy5_new.trc", "DM_static_virtual.trc"])
@needs[GC6]
def test_gc6_trc_zeros_are_missing(name):
    path = GC6 / name
    labels, time, raw = independent_trc(path)
    m = io.read_trc(path)
    assert m.labels == tuple(labels) and m.rate_hz == 120.0 and m.source_units == "mm"
    np.testing.assert_array_equal(m.time_s, time)
    zero = (raw == 0).all(axis=2)
    assert zero.any()
    np.testing.assert_allclose(m.data, np.where(zero[..., None], np.nan, raw * 1e-3), rtol=0, atol=1e-12)
    entirely = tuple(lab for lab, z in zip(labels, zero.all(axis=0)) if z)
    assert m.missing_labels() == entirely
    kept = io.read_trc(path, zero_is_missing=False)
    np.testing.assert_allclose(kept.data, raw * 1e-3, rtol=0, atol=1e-12)


@needs[GC6]
def test_gc6_dynamic_trials_lack_the_knee_and_ankle_landmarks():
    m = io.read_trc(GC6 / "DM_smooth1_new.trc")
    landmarks = {"R_Knee_Lateral", "R_Knee_Medial", "R_Ankle_Lateral", "RankleMedial"}
    assert landmarks <= set(m.missing_labels())
    static = io.read_trc(GC6 / "DM_static_virtual.trc")
    assert not landmarks & set(static.missing_labels())


@pytest.mark.parametrize("name", ["subject01_static.trc", "subject01_walk1.trc"])
@needs[GAIT]
def test_gait2354_trc_reads_the_file_numbers(name):
    path = GAIT / name
    labels, time, raw = independent_trc(path)
    m = io.read_trc(path)
    assert m.labels == tuple(labels) and m.rate_hz == 60.0 and m.missing_labels() == ()
    np.testing.assert_array_equal(m.time_s, time)
    np.testing.assert_allclose(m.data, raw * 1e-3, rtol=0, atol=1e-12)


def independent_table(path):
    lines = path.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    labels = lines[end + 1].split("\t")
    return [s.strip() for s in labels if s.strip()], np.loadtxt(path, skiprows=end + 2, ndmin=2)


@pytest.mark.parametrize("name", ["DM_smooth1_grf.sto", "DM_bouncy5_grf.sto"])
@needs[GC6]
def test_gc6_grf_sto(name):
    labels, table = independent_table(GC6 / name)
    t = io.read_sto(GC6 / name)
    assert ("time",) + t.labels == tuple(labels) and len(labels) == int(t.header["nColumns"]) == 28
    assert t.labels[:3] == ("ground_force_1_vx", "ground_force_1_vy", "ground_force_1_vz") and t.in_degrees is None
    assert t.header["nRows"] == str(len(table)) and t.header["OpenSimVersion"].startswith("4.3")
    np.testing.assert_array_equal(np.column_stack([t.time_s, t.data]), table)
    assert abs(t.rate_hz - 1200) < 0.01


@pytest.mark.parametrize("name", ["subject01_walk1_grf.mot", "subject01_walk1_ik.mot", "opensim_inverse_dynamics.sto"])
@needs[GAIT]
def test_gait2354_tables(name):
    labels, table = independent_table(GAIT / name)
    t = io.read_mot(GAIT / name)
    assert ("time",) + t.labels == tuple(labels)
    np.testing.assert_array_equal(np.column_stack([t.time_s, t.data]), table)
    assert t.in_degrees is {"opensim_inverse_dynamics.sto": False}.get(name, True)


@needs[GC4]
def test_gc4_knee_force_csv_in_lbf():
    path = GC4 / "jw_ngait_og3_knee_forces.csv"
    table = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(7))
    t = io.read_csv(path, units={c: "lbf" for c in ("PM", "AM", "AL", "PL")} | {"GON": "deg", "GRFz": "V"},
                    time_column="Time(sec)")
    assert t.labels == ("PM", "AM", "AL", "PL", "GON", "GRFz") and t.units == ("N",) * 4 + ("rad", "V")
    np.testing.assert_array_equal(t.time_s, table[:, 0])
    np.testing.assert_allclose(t.data[:, :4], table[:, 1:5] * 4.4482216152605)
    total_bw = t.data[:, :4].sum(axis=1) / (66.7 * 9.81)
    assert 2.3 < total_bw.max() < 2.6  # README: peak about 2.45 BW


@pytest.mark.slow
@needs[GC4]
def test_gc4_standing_platforms_carry_body_weight_upward():
    """jw_1legstand1, frames 0-119 (analog samples 0-1199): both feet on the plates.

    ezc3d's force is the reaction on the subject here: summed vertical force
    about +66.7 kg × 9.81 m/s² in the Y-up lab frame (measured 643.6 N, 1.6 % low).
    """
    d = io.read_c3d(GC4 / "jw_1legstand1.c3d", up_axis="z")
    assert len(d.platforms) == 3 and d.analogs.rate_hz == 1200.0 and d.markers.rate_hz == 120.0
    standing = d.vertical_force()[:1200]
    assert standing.mean() == pytest.approx(66.7 * 9.81, rel=0.03)
    assert standing.min() > 0.9 * 66.7 * 9.81
    assert not d.platforms[2].loaded.any() and np.isnan(d.platforms[2].cop).all()


@needs[GC4]
def test_gc4_gait_unloaded_plates_and_origin_marker():
    d = io.read_c3d(GC4 / "jw_ngait_og3.c3d", up_axis="z")
    assert d.markers.data.shape == (291, 56, 3) and d.markers.time_s[0] == pytest.approx(217 / 120)
    assert d.markers.missing_labels() == ("Oglobal",)  # the lab-origin marker, (0, 0, 0) throughout
    for pf in d.platforms:
        assert 0 < pf.loaded.sum() < len(pf.loaded) and pf.rate_hz == 1200.0
        np.testing.assert_array_equal(np.isnan(pf.cop).any(axis=1), ~pf.loaded)
        assert np.isfinite(pf.force).all() and np.isfinite(pf.free_moment).all()
        assert (pf.force[~pf.loaded] == 0).all() and (pf.force[pf.loaded, 1] > 0).all()  # reaction: up
        cop = pf.cop[pf.force[:, 1] > 100.0]  # within the plate's corners (x, z in the lab) under real load
        lo, hi = pf.corners.min(axis=0), pf.corners.max(axis=0)
        assert ((cop[:, [0, 2]] > lo[[0, 2]] - 0.01) & (cop[:, [0, 2]] < hi[[0, 2]] + 0.01)).all()
    kept = io.read_c3d(GC4 / "jw_ngait_og3.c3d", up_axis="z", zero_is_missing=False)
    np.testing.assert_array_equal(kept.markers.marker("Oglobal"), np.zeros((291, 3)))
