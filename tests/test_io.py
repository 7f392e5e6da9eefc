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
    assert m.labels == ("A", "B") and m.rate_hz == 100.0 and m.source_units == "mm" and m.units == "m"
    np.testing.assert_allclose(m.marker("A")[0], [1.0, 2.0, 3.0])
    assert np.isnan(m.marker("B")[1]).all()  # empty fields
    assert np.isnan(m.marker("B")[2, 2])  # short row: trailing value missing
    np.testing.assert_allclose(m.time_s, [0.0, 0.01, 0.02])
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
        assert back.labels == m.labels and back.rate_hz == 120.0 and back.source_units == units
        np.testing.assert_allclose(back.time_s, m.time_s, atol=1e-12)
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
        time_s=np.linspace(0, 0.2, 5), labels=("knee_flexion", "ankle_tx"),
        data=np.column_stack([np.linspace(0, 90, 5), np.linspace(0, 0.01, 5)]), rate_hz=20.0,
        units=("deg", "m"), in_degrees=True,
    )
    path = io.write_sto(tmp_path / "c.sto", series)
    back = io.read_sto(path)
    assert back.labels == series.labels and back.in_degrees is True and back.name == "c"
    assert back.units == ("deg", "m") and back.header["hkf_units"] == "s,deg,m"
    assert back.header["nRows"] == "5" and back.header["nColumns"] == "3"
    np.testing.assert_allclose(back.data, series.data)
    np.testing.assert_allclose(back.rate_hz, 20.0)
    with pytest.raises(ValueError, match="state in_degrees"):
        io.write_mot(tmp_path / "d.mot", io.TimeSeries(series.time_s, series.labels, series.data, 20.0, ("", "")))
    # provenance travels as key=value header lines
    noted = dataclasses.replace(series, header={"hkf_hip_centre": "Harrington et al. 2007 (PW 262 mm)", "nRows": "9"})
    back = io.read_sto(io.write_sto(tmp_path / "e.sto", noted))
    assert back.header["hkf_hip_centre"] == "Harrington et al. 2007 (PW 262 mm)" and back.header["nRows"] == "5"
    for bad in ({"hip centre": "x"}, {"note": "two\nlines"}):
        with pytest.raises(ValueError, match="one key=value line"):
            io.write_sto(tmp_path / "f.sto", dataclasses.replace(series, header=bad))


def test_units_line_and_nan_in_sto_and_csv(tmp_path):
    """hkf_units lists every column's unit (time first) and must match the labels; NaN is ``nan`` in
    STO and an empty field in CSV; values are written to 10 significant digits either way."""
    head = "t\nversion=1\ninDegrees=no\n{units}endheader\ntime\tq\tf\n0\t1\t2\n"
    with pytest.raises(io.LabFileError, match=r"u\.sto: line 4: hkf_units lists 2 units but 3 columns"):
        io.read_mot(write(tmp_path, "u.sto", head.format(units="hkf_units=s,deg\n")))
    with pytest.raises(io.LabFileError, match=r"line 4: hkf_units gives time in 'ms'"):
        io.read_mot(write(tmp_path, "v.sto", head.format(units="hkf_units=ms,deg,N\n")))
    assert io.read_mot(write(tmp_path, "w.sto", head.format(units="hkf_units=s,,N\n"))).units == ("", "N")
    assert io.read_mot(write(tmp_path, "x.sto", head.format(units=""))).units == ("", "")
    data = np.array([[1 / 3, np.nan], [-2.5e-12, 123456789.123]])
    series = io.TimeSeries(np.array([0.0, 0.1]), ("a", "b"), data, 10.0, ("N", "N·m"), in_degrees=False)
    sto = io.write_sto(tmp_path / "n.sto", series).read_text(encoding="utf-8").splitlines()
    assert sto[-2:] == ["0\t0.3333333333\tnan", "0.1\t-2.5e-12\t123456789.1"]
    lines = io.write_csv(tmp_path / "n.csv", series).read_bytes().decode().split("\r\n")
    assert lines == ["time [s],a [N],b [N·m]", "0,0.3333333333,", "0.1,-2.5e-12,123456789.1", ""]
    back = io.read_csv(tmp_path / "n.csv")
    np.testing.assert_allclose(back.data, data, rtol=5e-10)  # 10 significant digits
    with pytest.raises(ValueError, match="hkf_units"):
        io.write_sto(tmp_path / "c.sto", dataclasses.replace(series, units=("N,m", "N")))
    # write_sto_csv formats each value once for both files, and gives the same bytes as the two writers
    both = io.write_sto_csv(tmp_path / "both", dataclasses.replace(series, name="n"))
    assert [p.name for p in both] == ["both.sto", "both.csv"]
    assert both[0].read_text(encoding="utf-8").splitlines()[1:] == sto[1:]
    assert both[1].read_bytes() == (tmp_path / "n.csv").read_bytes()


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


def _one_type2_plate(c) -> None:
    """FORCE_PLATFORM parameters of one type-2 plate on analog channels 1–6, 400 × 600 mm, origin at its centre."""
    _c3d_int(c, "FORCE_PLATFORM", "USED", [1])
    _c3d_int(c, "FORCE_PLATFORM", "TYPE", [2])
    _c3d_int(c, "FORCE_PLATFORM", "ZERO", [1, 0])
    _c3d_int(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 7).reshape(6, 1))
    corners = np.array([[200, 300, 0], [-200, 300, 0], [-200, -300, 0], [200, -300, 0]], float)
    c.add_parameter("FORCE_PLATFORM", "CORNERS", corners.T.reshape(3, 4, 1))
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.array([[0.0], [0.0], [0.0]]))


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
    _one_type2_plate(c)
    path = tmp_path / "t.c3d"
    c.write(str(path))

    d = io.read_c3d(path, up_axis="z")
    rot = io.lab_rotation("z")
    assert d.markers.labels == ("A", "B") and d.markers.rate_hz == 100.0 and d.markers.source_units == "mm"
    np.testing.assert_allclose(d.markers.marker("A")[0], rot @ [0.1, 0.2, 0.3])
    assert np.isnan(d.markers.marker("B")[4]).all()
    assert d.analogs.units == ("N", "N", "N", "N·m", "N·m", "N·m", "V") and d.analogs.rate_hz == 1000.0
    np.testing.assert_allclose(d.analogs.column("Mx"), 1.0)
    (pf,) = d.platforms
    fz, mx, my, mz = -500.0, 1.0, -2.0, 0.3  # N, N·m, plate frame = source frame here
    cop = np.array([-my / fz, mx / fz, 0.0])
    tz = mz - (cop[0] * 20.0 - cop[1] * 10.0)
    np.testing.assert_allclose(pf.force[0], rot @ [10.0, 20.0, fz])
    np.testing.assert_allclose(pf.cop[0], rot @ cop, atol=1e-12)
    np.testing.assert_allclose(pf.free_moment[0], rot @ [0.0, 0.0, tz], atol=1e-12)
    np.testing.assert_allclose(pf.corners[0], rot @ [0.2, 0.3, 0.0])
    assert pf.force.shape == (100, 3) and pf.rate_hz == 1000.0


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
    assert grf.labels[0] == "ground_force_vx" and abs(grf.rate_hz - 600) < 1


# ----------------------------------------------------------------- issue #12

REPEATED_TABS = (
    "PathFileType\t4\t(X/Y/Z)\tmotion_capture.trc\n"
    "DataRate\t\tCameraRate\t\tNumFrames\tNumMarkers\t\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
    "100.00\t\t\t100.00\t3\t\t2\tmm\t\t100.00\t1\t\t3\t\t\n"
    "Frame#\t\tTime\tA\t\t\t\t\tB\n"
    "\t\t\tX1\tY1\tZ1\t\tX2\tY2\tZ2\n"
    "\n"
    "1\t0.00\t1000\t2000\t3000\t10\t20\t30\t\n"
    "2\t0.01\t1001\t2001\t3001\t\t\t\t\n"
    "3\t0.02\t1002\t2002\t3002\t12\t22\n"
)


def test_trc_header_with_runs_of_tabs_reads_as_the_plain_one(tmp_path):
    plain = io.read_trc(write(tmp_path, "plain.trc", TRC.format(units="mm")))
    tabs = io.read_trc(write(tmp_path, "tabs.trc", REPEATED_TABS))
    assert tabs.labels == plain.labels == ("A", "B") and tabs.rate_hz == 100.0 and tabs.source_units == "mm"
    np.testing.assert_array_equal(tabs.time_s, plain.time_s)
    np.testing.assert_array_equal(tabs.data, plain.data)
    # a value field left empty: the fields pair by position (CameraRate has no value)
    gap = TRC.format(units="mm").replace("100.00\t100.00\t3\t2", "100.00\t\t3\t2")
    np.testing.assert_array_equal(io.read_trc(write(tmp_path, "gap.trc", gap)).data, plain.data)
    extra = TRC.format(units="mm").replace("\t1\t3\n", "\t1\t3\t7\n", 1)
    with pytest.raises(io.LabFileError, match=r"extra\.trc: line 3 has 9 values for the 8 keys of line 2"):
        io.read_trc(write(tmp_path, "extra.trc", extra))


def test_trc_header_and_axis_line_errors(tmp_path):
    text = TRC.format(units="mm")
    cases = {
        "rate.trc": (text.replace("100.00\t100.00\t3", "0\t100.00\t3"),
                     r"rate\.trc: line 3: DataRate '0' is not a positive"),
        "count.trc": (text.replace("3\t2\tmm", "3\t2.5\tmm"), r"count\.trc: line 3, NumMarkers: '2.5' is not a whole"),
        "nokey.trc": (text.replace("Units\t", "Unit\t"), r"nokey\.trc: header lines 2-3 give no 'Units'"),
        "axes.trc": (text.replace("X2\tY2", "X2\tQ2"),
                     r"axes\.trc: line 5: coordinate 5 of marker 'B' must be 'Y2', found 'Q2'"),
        "axes2.trc": (text.replace("\tX2\tY2\tZ2", ""),
                      r"axes2\.trc: line 5: coordinate 4 of marker 'B' must be 'X2', found nothing"),
        "frame.trc": (text.replace("Frame#\tTime", "Frame\tTime"),
                      r"frame\.trc: line 4 must start with 'Frame#' and 'Time'"),
        "time.trc": (text.replace("3\t0.02", "3\t0.005"),
                     r"time\.trc: line 9, column Time: time 0\.005 s does not increase \(line 8"),
        "empty.trc": (text.split("\n\n")[0] + "\n", r"empty\.trc: no data rows after line 5"),
    }
    for name, (content, message) in cases.items():
        with pytest.raises(io.LabFileError, match=message):
            io.read_trc(write(tmp_path, name, content))
    path = tmp_path / "latin1.trc"
    path.write_bytes(text.replace("\tA\t", "\tCaf\u00e9\t").encode("latin-1"))
    with pytest.raises(io.LabFileError, match=r"latin1\.trc: line 4: not UTF-8 text \(byte 0xe9\)"):
        io.read_trc(path)


ZEROS = TRC.format(units="mm").replace("1001\t2001\t3001\t\t\t", "0\t0\t0\t0\t0\t0").replace(
    "1002\t2002\t3002\t12\t22", "1002\t2002\t3002\t0\t0\t0").replace("10\t20\t30", "0\t0\t0")


def test_trc_zero_is_missing(tmp_path, caplog):
    path = write(tmp_path, "z.trc", ZEROS)
    with caplog.at_level("INFO", logger="hkf.io"):
        m = io.read_trc(path)
    assert f"{path}: samples written as 0 0 0 read as missing (of 3 frames): A 1, B 3" in caplog.messages
    expected_a = np.array([[1.0, 2.0, 3.0], [np.nan] * 3, [1.002, 2.002, 3.002]])
    np.testing.assert_allclose(m.marker("A"), expected_a)
    assert np.isnan(m.marker("B")).all() and m.missing_labels() == ("B",)
    kept = io.read_trc(path, zero_is_missing=False)
    np.testing.assert_array_equal(kept.marker("B"), np.zeros((3, 3)))
    assert kept.missing_labels() == ()
    # (0, 0, 0) only: a sample with one zero coordinate is a position
    one = io.read_trc(write(tmp_path, "one.trc", TRC.format(units="mm").replace("10\t20\t30", "0\t20\t0")))
    np.testing.assert_allclose(one.marker("B")[0], [0.0, 0.02, 0.0])


def test_mot_header_counts_and_flags_name_the_line(tmp_path):
    good = "walk\nversion=1\nnRows=2\nnColumns=2\ninDegrees=yes\nendheader\ntime\tq\n0\t1\n0.1\t2\n"
    t = io.read_mot(write(tmp_path, "g.mot", good))
    assert t.name == "walk" and t.in_degrees is True and t.labels == ("q",)
    np.testing.assert_array_equal(t.data[:, 0], [1.0, 2.0])
    cases = {
        "rows.mot": (good.replace("nRows=2", "nRows=3"), r"rows\.mot: line 3: nRows=3 but 2 data rows follow"),
        "cols.mot": (good.replace("nColumns=2", "nColumns=5"),
                     r"cols\.mot: line 4: nColumns=5 but 2 columns are labelled on line 7"),
        "nrows.mot": (good.replace("nRows=2", "nRows=two"), r"nrows\.mot: line 3, nRows: 'two' is not a whole number"),
        "deg.mot": (good.replace("inDegrees=yes", "inDegrees=maybe"),
                    r"deg\.mot: line 5: inDegrees='maybe' is neither"),
        "dup.mot": (good.replace("time\tq", "time\tq\tq").replace("0\t1\n0.1\t2", "0\t1\t1\n0.1\t2\t2"),
                    r"dup\.mot: line 7: repeated column labels \['q'\]"),
        "blank.mot": (good.replace("time\tq", "time\t\tq"), r"blank\.mot: line 7: column 2 has no label"),
        "norows.mot": (good.split("0\t1")[0], r"norows\.mot: no data rows after the column labels \(line 7\)"),
        "back.mot": (good.replace("0.1\t2", "0\t2"), r"back\.mot: line 9, column time: time 0 s does not increase"),
        "nan.mot": (good.replace("0.1\t2", "nan\t2"), r"nan\.mot: line 9, column time: time nan is not a finite"),
        "nolabels.mot": ("x\nendheader\n\n", r"nolabels\.mot: no column labels after endheader \(line 2\)"),
    }
    for name, (content, message) in cases.items():
        with pytest.raises(io.LabFileError, match=message):
            io.read_mot(write(tmp_path, name, content))


def test_csv_require_units_trailing_delimiters_and_lines(tmp_path):
    path = write(tmp_path, "a.csv", "time,angle,force [lbf]\n\n0,10,1,\n0.1,20,2,\n")
    s = io.read_csv(path, units={"angle": "deg"})
    np.testing.assert_allclose(s.column("angle"), np.radians([10.0, 20.0]))
    np.testing.assert_allclose(s.column("force"), [4.4482216152605, 8.896443230521])
    assert s.units == ("rad", "N")
    with pytest.raises(io.LabFileError, match=r"a\.csv: line 1: column 'angle' must carry its unit in the file"):
        io.read_csv(path, units={"angle": "deg"}, require_units=["angle"])
    with pytest.raises(io.LabFileError, match=r"a\.csv: no column 'knee' \(it is required"):
        io.read_csv(path, units={"angle": "deg"}, require_units=["knee"])
    assert io.read_csv(path, units={"angle": "deg"}, require_units=["force"]).labels == ("angle", "force")
    # line numbers are the file's, blank lines counted
    with pytest.raises(io.LabFileError, match=r"b\.csv: line 4, column x: cannot read 'oops'"):
        io.read_csv(write(tmp_path, "b.csv", "time,x [m]\n0,1\n\n1,oops\n"))
    with pytest.raises(io.LabFileError, match=r"c\.csv: line 1: repeated column labels \['x'\]"):
        io.read_csv(write(tmp_path, "c.csv", "time,x [m],x [mm]\n0,1,2\n"))
    with pytest.raises(io.LabFileError, match=r"d\.csv: line 3 has 3 fields, expected 2"):
        io.read_csv(write(tmp_path, "d.csv", "time,x [m]\n0,1\n1,2,3,\n"))
    bom = tmp_path / "e.csv"
    bom.write_bytes("time,x [mm]\n0,5\n".encode("utf-8-sig"))
    np.testing.assert_allclose(io.read_csv(bom).column("x"), [0.005])


def _platform_c3d(path, fz, fx=None):
    """One type-2 plate (Z up, mm, channels N and N·mm) with the given Fz (and Fx) per analog sample."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    n = len(fz) // 10
    points = np.ones((4, 2, n))
    points[:3, 0] = np.array([100.0, 200.0, 300.0])[:, None]
    points[:3, 1, : n // 2] = 0.0
    c["data"]["points"] = points
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N", "N", "N", "Nmm", "Nmm", "Nmm")
    analogs = np.zeros((1, 6, len(fz)))
    analogs[0, 0] = 0.0 if fx is None else fx
    analogs[0, 2] = fz
    analogs[0, 3] = 1000.0 * (np.asarray(fz) != 0)  # Mx: CoP y = Mx / Fz
    c["data"]["analogs"] = analogs
    _one_type2_plate(c)
    c.write(str(path))
    return path


def test_c3d_unloaded_samples_are_zero_load_and_zeros_are_missing(tmp_path, caplog):
    fz = np.zeros(100)
    fz[40:] = 500.0  # upward reaction in the Z-up source
    fz[20] = 0.5  # below the 1 N threshold: unloaded although ezc3d gives a CoP
    fx = np.zeros(100)
    fx[10] = 50.0  # above the threshold, but Fz = 0: no CoP, read as unloaded (warned)
    with caplog.at_level("INFO", logger="hkf.io"):
        d = io.read_c3d(_platform_c3d(tmp_path / "p.c3d", fz, fx), up_axis="z")
    (pf,) = d.platforms
    loaded = fz >= 1.0
    assert any("force platform 1: 1 loaded samples have no finite centre of pressure or free moment and are read "
               "as unloaded (first: sample 10, t = 0.01 s, |F| = 50 N)" in m for m in caplog.messages)
    np.testing.assert_array_equal(pf.loaded, loaded)
    np.testing.assert_array_equal(np.isnan(pf.cop).any(axis=1), ~loaded)
    assert np.isnan(pf.cop[~loaded]).all() and (pf.force[~loaded] == 0).all() and (pf.free_moment[~loaded] == 0).all()
    np.testing.assert_allclose(pf.force[loaded], np.tile([0.0, 500.0, 0.0], (60, 1)))  # lab Y up
    np.testing.assert_allclose(pf.cop[loaded], np.tile([0.0, 0.0, -1000.0 / 500.0 * 1e-3], (60, 1)), atol=1e-12)
    np.testing.assert_allclose(d.vertical_force(), np.where(loaded, 500.0, 0.0))
    # markers: B is 0 0 0 in the first 5 of 10 frames
    assert np.isnan(d.markers.marker("B")[:5]).all() and np.isfinite(d.markers.marker("B")[5:]).all()
    assert f"{tmp_path / 'p.c3d'}: samples written as 0 0 0 read as missing (of 10 frames): B 5" in caplog.messages
    assert d.markers.missing_labels() == ()
    kept = io.read_c3d(tmp_path / "p.c3d", up_axis="z", zero_is_missing=False, load_threshold_n=0.1)
    assert np.isfinite(kept.markers.data).all() and kept.platforms[0].loaded[20]


def test_c3d_nan_force_is_refused(tmp_path):
    fz = np.full(100, 500.0)
    fx = np.zeros(100)
    fx[37] = np.nan
    path = _platform_c3d(tmp_path / "nan.c3d", fz, fx)
    message = r"nan\.c3d: force platform 1: sample 37 \(t = 0\.037 s\): force \[nan, nan, nan\] N has NaN; .* \(1 of"
    with pytest.raises(io.LabFileError, match=message):
        io.read_c3d(path, up_axis="z")
    garbage = write(tmp_path, "g.c3d", "not a c3d file")
    with pytest.raises(io.LabFileError, match=r"g\.c3d: ezc3d cannot read it as C3D"):
        io.read_c3d(garbage, up_axis="z")
    with pytest.raises(FileNotFoundError, match="none.c3d"):
        io.read_c3d(tmp_path / "none.c3d", up_axis="z")


def test_lab_file_error_is_an_hkf_error():
    from hkf.errors import HkfError

    assert issubclass(io.LabFileError, HkfError) and issubclass(HkfError, ValueError)
