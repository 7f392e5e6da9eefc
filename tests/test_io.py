"""Readers and writers of hkf.io: TRC, MOT/STO, CSV, C3D."""

import dataclasses
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from hkf import io

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim_gait2354_subject01"

TRC = (
    "PathFileType\t4\t(X/Y/Z)\tsmall.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
    "100.00\t100.00\t3\t2\t{units}\t100.00\t1\t3\n"
    "Frame#\tTime\tA\t\t\tB\t\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\t\n"
    "\n"
    "1\t0.00\t1000\t2000\t3000\t10\t20\t30\t\n"
    "2\t0.01\t1001\t2001\t3001\t\t\t\t\n"
    "3\t0.02\t1002\t2002\t3002\t12\t22\n"
)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_trc_units_missing_samples_and_axes(tmp_path):
    m = io.read_trc(write(tmp_path, "a.trc", TRC.format(units="mm")))
    assert m.labels == ("A", "B") and m.rate == 100.0 and m.source_units == "mm" and m.units == "m"
    np.testing.assert_allclose(m.marker("A")[0], [1.0, 2.0, 3.0])
    assert np.isnan(m.marker("B")[1]).all()  # empty fields
    assert np.isnan(m.marker("B")[2, 2])  # short row: trailing value missing
    np.testing.assert_allclose(m.time, [0.0, 0.01, 0.02])
    # Z-up source: (x, y, z) -> (x, z, -y)
    z = io.read_trc(write(tmp_path, "z.trc", TRC.format(units="m")), up_axis="z")
    np.testing.assert_allclose(z.marker("A")[0], [1000.0, 3000.0, -2000.0])
    np.testing.assert_allclose(np.linalg.det(io.lab_rotation("z")), 1.0)


def test_trc_write_read_round_trip_keeps_gaps(tmp_path):
    rng = np.random.default_rng(1)
    data = rng.uniform(-1, 2, (6, 3, 3))
    data[2, 1] = np.nan
    m = io.MarkerData(np.arange(6) / 120.0, ("R.ASIS", "L ASIS", "V_Sacral"), data, 120.0, "m", "synthetic", "m")
    for units in ("mm", "m"):
        back = io.read_trc(io.write_trc(tmp_path / f"r_{units}.trc", m, units=units))
        assert back.labels == m.labels and back.rate == 120.0 and back.source_units == units
        np.testing.assert_allclose(back.time, m.time, atol=1e-12)
        np.testing.assert_allclose(back.data, data, atol=1e-12, equal_nan=True)
    with pytest.raises(ValueError, match="units"):
        io.write_trc(tmp_path / "x.trc", m, units="in")
    stripped = m.without_prefix("R.")
    assert stripped.labels == ("ASIS", "L ASIS", "V_Sacral") and stripped.data is m.data


def test_trc_errors_name_file_and_column(tmp_path):
    with pytest.raises(io.LabFileError, match=r"Units 'inch'"):
        io.read_trc(write(tmp_path, "u.trc", TRC.format(units="inch")))
    bad = TRC.format(units="mm").replace("1001\t2001", "1001\tx2001")
    with pytest.raises(io.LabFileError, match=r"b\.trc: line 8, marker A Y: cannot read 'x2001'"):
        io.read_trc(write(tmp_path, "b.trc", bad))
    with pytest.raises(io.LabFileError, match=r"NumMarkers=3"):
        io.read_trc(write(tmp_path, "n.trc", TRC.format(units="mm").replace("3\t2\tmm", "3\t3\tmm")))
    with pytest.raises(KeyError, match=r"no marker 'C'"):
        io.read_trc(write(tmp_path, "c.trc", TRC.format(units="mm"))).marker("C")


def test_sto_round_trip_and_flag(tmp_path):
    series = io.TimeSeries(
        time=np.linspace(0, 0.2, 5), labels=("knee_flexion", "ankle_tx"),
        data=np.column_stack([np.linspace(0, 90, 5), np.linspace(0, 0.01, 5)]), rate=20.0,
        units=("deg", "m"), in_degrees=True,
    )
    path = io.write_sto(tmp_path / "c.sto", series)
    back = io.read_sto(path)
    assert back.labels == series.labels and back.in_degrees is True and back.name == "c"
    assert back.header["nRows"] == "5" and back.header["nColumns"] == "3"
    np.testing.assert_allclose(back.data, series.data)
    np.testing.assert_allclose(back.rate, 20.0)
    with pytest.raises(ValueError, match="state in_degrees"):
        io.write_mot(tmp_path / "d.mot", io.TimeSeries(series.time, series.labels, series.data, 20.0, ("", "")))
    # provenance travels as key=value header lines
    noted = dataclasses.replace(series, header={"hkf_hip_centre": "Harrington et al. 2007 (PW 262 mm)", "nRows": "9"})
    back = io.read_sto(io.write_sto(tmp_path / "e.sto", noted))
    assert back.header["hkf_hip_centre"] == "Harrington et al. 2007 (PW 262 mm)" and back.header["nRows"] == "5"
    for bad in ({"hip centre": "x"}, {"note": "two\nlines"}):
        with pytest.raises(ValueError, match="one key=value line"):
            io.write_sto(tmp_path / "f.sto", dataclasses.replace(series, header=bad))


def test_mot_errors_name_line_and_column(tmp_path):
    head = "t\nversion=1\ninDegrees=no\nendheader\ntime\tq\n"
    with pytest.raises(io.LabFileError, match="no 'endheader'"):
        io.read_mot(write(tmp_path, "a.mot", "t\nversion=1\ntime\tq\n0\t1\n"))
    with pytest.raises(io.LabFileError, match=r"line 7 has 3 fields, expected 2"):
        io.read_mot(write(tmp_path, "b.mot", head + "0\t1\n0.1\t2\t3\n"))
    with pytest.raises(io.LabFileError, match=r"line 6, column q: cannot read 'abc'"):
        io.read_mot(write(tmp_path, "c.mot", head + "0\tabc\n"))
    with pytest.raises(io.LabFileError, match="expected 'time'"):
        io.read_mot(write(tmp_path, "d.mot", "endheader\nframe\tq\n0\t1\n"))


def test_csv_units_stated_or_labelled(tmp_path):
    path = write(tmp_path, "a.csv", "time,knee [deg],x\n0,90,1000\n0.1,,2000\n")
    s = io.read_csv(path, units={"x": "mm"})
    assert s.units == ("rad", "m") and s.in_degrees is None
    np.testing.assert_allclose(s.column("knee")[0], np.pi / 2)
    np.testing.assert_allclose(s.column("x"), [1.0, 2.0])
    assert np.isnan(s.column("knee")[1])
    with pytest.raises(io.LabFileError, match=r"column 'x' has no unit"):
        io.read_csv(path)
    with pytest.raises(io.LabFileError, match=r"column 'knee' is labelled \[deg\] but units='rad'"):
        io.read_csv(path, units="rad")
    with pytest.raises(io.LabFileError, match=r"line 3, column x: cannot read 'oops'"):
        io.read_csv(write(tmp_path, "b.csv", "time,x [m]\n0,1\n1,oops\n"))
    back = io.read_csv(io.write_csv(tmp_path / "c.csv", s))
    assert back.labels == s.labels and back.units == s.units
    np.testing.assert_allclose(back.data, s.data)


def _c3d_int(c3d, group, name, values):
    """Integer C3D parameter (ezc3d's add_parameter stores Python ints as floats)."""
    from ezc3d import ezc3d as sw

    param = sw.Parameter(name, "")
    arr = np.asarray(values)
    param.set(sw.VecInt([int(v) for v in arr.ravel(order="F")]), list(arr.shape))
    c3d["parameters"].add_parameter(group, param)


def test_c3d_markers_analogs_platform_z_up(tmp_path):
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, 2, 10))
    points[:3, 0] = np.array([100.0, 200.0, 300.0])[:, None]
    points[:3, 1, 4] = np.nan
    c["data"]["points"] = points
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fx", "Fy", "Fz", "Mx", "My", "Mz", "EMG")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N", "N", "N", "Nmm", "Nmm", "Nmm", "V")
    analogs = np.zeros((1, 7, 100))
    analogs[0, :6] = np.array([10.0, 20.0, -500.0, 1000.0, -2000.0, 300.0])[:, None]
    analogs[0, 6] = np.linspace(0, 1, 100)
    c["data"]["analogs"] = analogs
    _c3d_int(c, "FORCE_PLATFORM", "USED", [1])
    _c3d_int(c, "FORCE_PLATFORM", "TYPE", [2])
    _c3d_int(c, "FORCE_PLATFORM", "ZERO", [1, 0])
    _c3d_int(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 7).reshape(6, 1))
    corners = np.array([[200, 300, 0], [-200, 300, 0], [-200, -300, 0], [200, -300, 0]], float)
    c.add_parameter("FORCE_PLATFORM", "CORNERS", corners.T.reshape(3, 4, 1))
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.array([[0.0], [0.0], [0.0]]))
    path = tmp_path / "t.c3d"
    c.write(str(path))

    d = io.read_c3d(path, up_axis="z")
    rot = io.lab_rotation("z")
    assert d.markers.labels == ("A", "B") and d.markers.rate == 100.0 and d.markers.source_units == "mm"
    np.testing.assert_allclose(d.markers.marker("A")[0], rot @ [0.1, 0.2, 0.3])
    assert np.isnan(d.markers.marker("B")[4]).all()
    assert d.analogs.units == ("N", "N", "N", "N·m", "N·m", "N·m", "V") and d.analogs.rate == 1000.0
    np.testing.assert_allclose(d.analogs.column("Mx"), 1.0)
    (pf,) = d.platforms
    fz, mx, my, mz = -500.0, 1.0, -2.0, 0.3  # N, N·m, plate frame = source frame here
    cop = np.array([-my / fz, mx / fz, 0.0])
    tz = mz - (cop[0] * 20.0 - cop[1] * 10.0)
    np.testing.assert_allclose(pf.force[0], rot @ [10.0, 20.0, fz])
    np.testing.assert_allclose(pf.cop[0], rot @ cop, atol=1e-12)
    np.testing.assert_allclose(pf.free_moment[0], rot @ [0.0, 0.0, tz], atol=1e-12)
    np.testing.assert_allclose(pf.corners[0], rot @ [0.2, 0.3, 0.0])
    assert pf.force.shape == (100, 3) and pf.rate == 1000.0


def test_c3d_without_point_units_is_refused(tmp_path):
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A",)
    c["data"]["points"] = np.ones((4, 1, 5))
    path = tmp_path / "nounits.c3d"
    c.write(str(path))
    with pytest.raises(io.LabFileError, match=r"nounits\.c3d: POINT:UNITS ''"):
        io.read_c3d(path, up_axis="y")


@pytest.mark.skipif(not DATA.is_dir(), reason="shared Gait2354 data absent")
def test_real_opensim_files():
    static = io.read_trc(DATA / "subject01_static.trc")
    assert static.data.shape == (300, 49, 3) and static.source_units == "mm"
    assert 0.9 < np.nanmean(static.marker("R.ASIS")[:, 1]) < 1.2  # ASIS height in m, Y up
    ik = io.read_mot(DATA / "subject01_walk1_ik.mot")
    assert ik.in_degrees is True and ik.data.shape == (73, 23)
    assert ik.column("knee_angle_r").min() < -50  # Gait2354: negative in flexion
    grf = io.read_mot(DATA / "subject01_walk1_grf.mot")
    assert grf.labels[0] == "ground_force_vx" and abs(grf.rate - 600) < 1
