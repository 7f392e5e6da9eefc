"""Lab file readers and writers: OpenSim TRC, MOT/STO, C3D (through ezc3d), CSV.

Every reader returns SI values (m, s, N, N·m, rad where the file says so) in a
small dataclass that names the file it came from (docs/contract.md §1, §5). Lengths in mm
or cm are converted to m as they are read. Axis conventions are never guessed:
the lab frame of hkf is right-handed with Y up, and a file recorded in another
convention is rotated only when the caller names the source's vertical axis
(``up_axis="z"``).

Errors
------
Malformed input raises :class:`LabFileError` (a :class:`hkf.errors.HkfError`)
naming the file and, where there is one, the line, column, marker or platform;
that includes text that is not UTF-8 and fields that are not numbers. The only
other error a reader raises is the :class:`OSError` of a file that cannot be
opened (:class:`FileNotFoundError`, :class:`IsADirectoryError`,
:class:`PermissionError`), as Python's ``open`` raises it. Text files are read
as UTF-8 (a byte-order mark is ignored) with ``\\n``, ``\\r\\n`` or ``\\r`` line ends.

Formats
-------
TRC
    OpenSim marker file (read and written): a 5-line header (``Units`` in mm,
    cm or m, ``DataRate``), then ``Frame#``, ``Time`` and X/Y/Z per marker, tab
    separated. In the header, runs of tabs count as one separator, as in
    OpenSim's TRCFileAdapter; in the data rows every tab separates a field and
    an empty field is a missing sample (NaN), as is a marker written ``0 0 0``
    (how some exports, e.g. the Grand Challenge data, write an occluded
    marker) unless ``zero_is_missing=False``.
MOT / STO
    OpenSim tables: ``key=value`` header lines (``inDegrees``, ``nRows``,
    ``nColumns`` among them; hkf adds ``hkf_units``) up to ``endheader``, a row
    of column labels starting with ``time``, then numbers.
OSIM
    OpenSim 4 model XML: only its markers (body, location) and where each
    joint sits on its parent body are read (:func:`read_osim`).
C3D
    Markers (POINT:UNITS), analog channels (ANALOG:LABELS/UNITS) and force
    platforms (force, centre of pressure and free moment in the lab frame, as
    computed by ezc3d from FORCE_PLATFORM parameters; unloaded samples are
    zero load, see :func:`read_c3d`).
CSV
    One header row ``time,label,...``; each label may carry its unit as
    ``"label [unit]"``, otherwise the caller states the units.
"""

from __future__ import annotations

import csv
import logging
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import ezc3d
import numpy as np

from hkf.errors import HkfError

__all__ = [
    "LabFileError",
    "MarkerData",
    "TimeSeries",
    "ForcePlatform",
    "C3dData",
    "LENGTH_SCALE",
    "UNIT_SCALE",
    "lab_rotation",
    "read_trc",
    "write_trc",
    "read_mot",
    "read_sto",
    "read_c3d",
    "read_csv",
    "OsimGeometry",
    "read_osim",
    "write_sto",
    "write_mot",
    "write_csv",
    "write_sto_csv",
    "UNITS_KEY",
]

log = logging.getLogger(__name__)

#: Length units accepted in marker files, as factors to metres.
LENGTH_SCALE = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}

#: Units converted to SI on reading (factor, SI unit). Units outside this
#: table are kept as they are (e.g. analog volts) and reported unchanged.
UNIT_SCALE = {
    "m": (1.0, "m"),
    "mm": (1e-3, "m"),
    "cm": (1e-2, "m"),
    "s": (1.0, "s"),
    "ms": (1e-3, "s"),
    "N": (1.0, "N"),
    "lbf": (4.4482216152605, "N"),
    "N.m": (1.0, "N·m"),
    "Nm": (1.0, "N·m"),
    "N·m": (1.0, "N·m"),
    "N.mm": (1e-3, "N·m"),
    "Nmm": (1e-3, "N·m"),
    "N·mm": (1e-3, "N·m"),
    "rad": (1.0, "rad"),
    "deg": (math.pi / 180.0, "rad"),
    "kg": (1.0, "kg"),
}

# Rotation taking source coordinates to the Y-up lab frame, by the source's
# vertical axis. Z up (most C3D files: X forward, Y left, Z up) maps
# (x, y, z) -> (x, z, -y): a proper rotation of -90 deg about X.
_LAB_FROM_SOURCE = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
}


#: STO/MOT header key of the column units that :func:`write_sto` writes and :func:`read_mot` reads.
UNITS_KEY = "hkf_units"


class LabFileError(HkfError):
    """A lab file is malformed or inconsistent; the message names file and column."""


def lab_rotation(up_axis: str) -> np.ndarray:
    """Rotation (3, 3) from a source frame with the given vertical axis to the lab frame.

    Parameters
    ----------
    up_axis : {"y", "z"}
        The source's vertical axis. ``"y"`` is the identity (OpenSim files);
        ``"z"`` maps (x, y, z) to (x, z, -y), i.e. source X stays forward,
        source Z becomes lab Y (up) and source Y (left) becomes lab -Z.
    """
    try:
        return _LAB_FROM_SOURCE[up_axis.lower()].copy()
    except KeyError:
        raise ValueError(f"up_axis must be one of {sorted(_LAB_FROM_SOURCE)}, got {up_axis!r}") from None


@dataclass(frozen=True)
class MarkerData:
    """Marker trajectories in the lab frame (Y up), in metres.

    Attributes
    ----------
    time_s : ndarray, shape (F,)
        Sample times in s.
    labels : tuple of str, length M
        Marker labels, in column order.
    data : ndarray, shape (F, M, 3)
        Positions in m in the lab frame; NaN where a marker was not seen.
    rate_hz : float
        Sampling rate in Hz.
    units : str
        Units of ``data``; always ``"m"`` once read.
    source : str
        The file the data came from (for error messages).
    source_units : str
        The length unit stated in the file, before conversion.
    """

    time_s: np.ndarray
    labels: tuple[str, ...]
    data: np.ndarray
    rate_hz: float
    units: str = "m"
    source: str = ""
    source_units: str = "m"

    def __post_init__(self):
        n_frames, n_markers = len(self.time_s), len(self.labels)
        if self.data.shape != (n_frames, n_markers, 3):
            raise ValueError(
                f"{self.source or 'MarkerData'}: data has shape {self.data.shape}, "
                f"expected ({n_frames}, {n_markers}, 3)"
            )
        if len(set(self.labels)) != n_markers:
            dupes = sorted({x for x in self.labels if self.labels.count(x) > 1})
            raise LabFileError(f"{self.source or 'MarkerData'}: duplicate marker labels {dupes}")

    def marker(self, label: str) -> np.ndarray:
        """Trajectory (F, 3) in m of one marker; KeyError naming the file if absent."""
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"{self.source or 'MarkerData'}: no marker {label!r}") from None

    def missing_labels(self) -> tuple[str, ...]:
        """Labels of the markers with no finite position in any frame (all NaN), in column order.

        E.g. landmarks written ``0 0 0`` throughout a dynamic trial: the caller
        reconstructs them from their cluster or refuses them by name.
        """
        seen = np.isfinite(self.data).all(axis=2).any(axis=0)
        return tuple(lab for lab, ok in zip(self.labels, seen) if not ok)

    def replace_data(self, data: np.ndarray) -> MarkerData:
        """Copy with new positions (same shape), e.g. after filtering."""
        return MarkerData(self.time_s, self.labels, data, self.rate_hz, self.units, self.source, self.source_units)

    def without_prefix(self, prefix: str) -> MarkerData:
        """Copy with ``prefix`` removed from the labels that carry it (e.g. Vicon's ``"Subject01:"``);
        labels without it are kept as they are."""
        labels = tuple(lab[len(prefix):] if lab.startswith(prefix) else lab for lab in self.labels)
        return MarkerData(self.time_s, labels, self.data, self.rate_hz, self.units, self.source, self.source_units)


@dataclass(frozen=True)
class TimeSeries:
    """Columns of samples over time (MOT/STO/CSV tables, analog channels).

    Attributes
    ----------
    time_s : ndarray, shape (F,)
        Sample times in s.
    labels : tuple of str, length C
        Column labels, time excluded.
    data : ndarray, shape (F, C)
        Values, SI where the unit is known (see ``units``).
    rate_hz : float
        Mean sampling rate in Hz, (F - 1) / (time[-1] - time[0]); NaN if F < 2 or the
        index does not increase (a CSV indexed by something other than time).
    units : tuple of str, length C
        Unit of each column after conversion; ``""`` where the file does not
        say (e.g. OpenSim tables, whose angles follow ``in_degrees``).
    in_degrees : bool or None
        The OpenSim ``inDegrees`` flag; None where the format has none.
    header : dict
        Header ``key=value`` entries as read.
    name : str
        Table name (first header line of MOT/STO).
    source : str
        The file the data came from.
    """

    time_s: np.ndarray
    labels: tuple[str, ...]
    data: np.ndarray
    rate_hz: float
    units: tuple[str, ...]
    in_degrees: bool | None = None
    header: dict = field(default_factory=dict)
    name: str = ""
    source: str = ""

    def __post_init__(self):
        if self.data.shape != (len(self.time_s), len(self.labels)) or len(self.units) != len(self.labels):
            raise ValueError(
                f"{self.source or 'TimeSeries'}: data {self.data.shape}, {len(self.time_s)} times, "
                f"{len(self.labels)} labels and {len(self.units)} units do not agree"
            )

    def column(self, label: str) -> np.ndarray:
        """Samples (F,) of one column; KeyError naming the file if absent."""
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"{self.source or 'TimeSeries'}: no column {label!r}") from None


@dataclass(frozen=True)
class ForcePlatform:
    """Load measured by one force platform, in the lab frame (Y up), SI.

    The values are those ezc3d computes from the FORCE_PLATFORM parameters and
    the analog channels, rotated into the lab frame, with the unloaded samples
    set to zero load (see :func:`read_c3d`). The centre of pressure is not
    otherwise thresholded (it is noisy at low force; docs/contract.md §6 leaves that to
    the dynamics layer).

    Sign convention: ezc3d changes no sign, so ``force`` is the plate's force
    channels as the file records them. In the Grand Challenge 4 files (Bertec
    plates) it is the ground reaction on the subject: the vertical component
    points up and the plates together carry +body weight while the subject
    stands (``tests/test_io_realfiles.py`` checks it); a plate that records
    the action on the plate gives the negative. The trial layer decides which
    from a standing interval of :meth:`C3dData.vertical_force`, not from the
    file format.

    Attributes
    ----------
    time_s : ndarray, shape (F,)
        Sample times in s (analog rate).
    force : ndarray, shape (F, 3)
        Force in N; 0 where unloaded.
    cop : ndarray, shape (F, 3)
        Centre of pressure in m; NaN where unloaded (and only there).
    free_moment : ndarray, shape (F, 3)
        Free moment about the CoP in N·m (along the platform normal; ezc3d's
        Tz); 0 where unloaded.
    corners : ndarray, shape (4, 3)
        Platform corners in m.
    rate_hz : float
        Sampling rate in Hz.
    loaded : ndarray of bool, shape (F,)
        False where the sample was read as unloaded (zero load).
    """

    time_s: np.ndarray
    force: np.ndarray
    cop: np.ndarray
    free_moment: np.ndarray
    corners: np.ndarray
    rate_hz: float
    loaded: np.ndarray


@dataclass(frozen=True)
class C3dData:
    """Content of a C3D file: markers, analog channels, force platforms."""

    markers: MarkerData
    analogs: TimeSeries
    platforms: tuple[ForcePlatform, ...]

    def vertical_force(self) -> np.ndarray:
        """Lab-vertical (Y) force summed over the platforms, N, per analog sample (F,).

        About +body weight over a standing interval when the platforms give the
        reaction on the subject, -body weight when they give the load on the
        plates (see :class:`ForcePlatform`). Zeros if the file has no platform.
        """
        total = np.zeros(len(self.analogs.time_s))
        for pf in self.platforms:
            total += pf.force[:, 1]
        return total


def _rate_of(time: np.ndarray) -> float:
    """Mean sampling rate in Hz; NaN for fewer than 2 samples or an index that does not increase."""
    span = time[-1] - time[0] if len(time) > 1 else 0.0
    return (len(time) - 1) / span if span > 0 else float("nan")


def _to_si(values: np.ndarray, unit: str, where: str) -> tuple[np.ndarray, str]:
    """Values converted by UNIT_SCALE; units outside the table stay as they are."""
    if unit in UNIT_SCALE:
        scale, si = UNIT_SCALE[unit]
        return values * scale, si
    log.debug("%s: unit %r is not converted", where, unit)
    return values, unit


def _number(text: str, where: str) -> float:
    """A field as a float; an empty field (or ``nan``) is NaN, an infinite one an error."""
    text = text.strip()
    if not text:
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise LabFileError(f"{where}: cannot read {text!r} as a number") from None
    if math.isinf(value):
        raise LabFileError(f"{where}: {text!r} is not a finite number")
    return value


def _count(text: str, where: str) -> int:
    """A header count (``NumMarkers``, ``nRows``, ...): a whole number >= 0, written as such."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value >= 0 and value.is_integer()):
        raise LabFileError(f"{where}: {text!r} is not a whole number >= 0")
    return int(value)


def _read_lines(path: Path) -> list[str]:
    """Lines of a UTF-8 text file (BOM dropped; LF, CR LF or CR end a line).

    OSError (e.g. FileNotFoundError) propagates; bytes that are not UTF-8 raise
    LabFileError naming the line.
    """
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise LabFileError(f"{path}: line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x})") from None
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def _check_time(time: np.ndarray, linenos: list[int], path: Path, column: str) -> None:
    """Sample times must be finite and strictly increasing; the error names the line."""
    bad = ~np.isfinite(time)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise LabFileError(f"{path}: line {linenos[k]}, column {column}: time {time[k]:g} is not a finite number")
    back = np.flatnonzero(np.diff(time) <= 0)
    if back.size:
        k = int(back[0]) + 1
        raise LabFileError(
            f"{path}: line {linenos[k]}, column {column}: time {time[k]:.10g} s does not increase "
            f"(line {linenos[k - 1]} has {time[k - 1]:.10g} s)"
        )


def _zeros_missing(points: np.ndarray, labels: tuple[str, ...], where: str) -> np.ndarray:
    """Positions (F, M, 3) with samples exactly (0, 0, 0) set to NaN; logs the count per marker."""
    zero = (points == 0).all(axis=2)
    counts = zero.sum(axis=0)
    if counts.any():
        points = points.copy()
        points[zero] = np.nan
        listed = ", ".join(f"{lab} {n}" for lab, n in zip(labels, counts) if n)
        log.info("%s: samples written as 0 0 0 read as missing (of %d frames): %s", where, len(points), listed)
    return points


# --------------------------------------------------------------------------- TRC


def _header_fields(line: str) -> list[str]:
    """Tab-separated fields of a TRC header line, empty ones dropped (runs of tabs are one separator)."""
    return [s.strip() for s in line.split("\t") if s.strip()]


def _fields_by_position(line: str) -> list[str]:
    """Tab-separated fields, stripped, trailing empty ones dropped."""
    fields = [s.strip() for s in line.split("\t")]
    while fields and not fields[-1]:
        fields.pop()
    return fields


def _trc_header(keys_line: str, values_line: str, path: Path) -> dict[str, str]:
    """TRC header lines 2 (keys) and 3 (values) as a mapping.

    Empty fields are dropped from both lines, as OpenSim's TRCFileAdapter does,
    and the n-th key takes the n-th value. Where the counts then differ, the
    fields are paired by position instead: a value field left empty (or
    missing at the end) gives its key no value.
    """
    keys, values = _header_fields(keys_line), _header_fields(values_line)
    if len(keys) != len(values):
        keys, values = _fields_by_position(keys_line), _fields_by_position(values_line)
        if "" in keys or len(values) > len(keys):
            raise LabFileError(
                f"{path}: line 3 has {len(_header_fields(values_line))} values for the "
                f"{len(_header_fields(keys_line))} keys of line 2"
            )
    return {k: v for k, v in zip(keys, values) if v}


def read_trc(path: str | Path, *, up_axis: str = "y", zero_is_missing: bool = True) -> MarkerData:
    """Read an OpenSim TRC marker file.

    Parameters
    ----------
    path : path-like
        The ``.trc`` file.
    up_axis : {"y", "z"}
        Vertical axis of the file's frame. OpenSim's convention (and the
        default) is Y up; pass ``"z"`` for a Z-up export (see :func:`lab_rotation`).
    zero_is_missing : bool
        Read a marker written exactly ``0 0 0`` (in the file's units) as
        missing (NaN), as exports that write occluded markers so need; the
        number of such samples per marker is logged at INFO. A marker missing
        in every frame stays, all NaN (:meth:`MarkerData.missing_labels`).
        False keeps zeros as positions at the origin.

    Returns
    -------
    MarkerData
        Positions in m in the lab frame (Y up), converted from the header's
        ``Units``; NaN for empty fields (and ``0 0 0``, see above).

    Notes
    -----
    Line 1 starts with ``PathFileType``. Lines 2 and 3 are header keys and
    their values, tab separated; runs of tabs count as one separator
    (OpenSim's TRCFileAdapter); if that leaves fewer values than keys, the
    fields are paired by position (an empty value field: no value).
    ``DataRate`` (Hz, > 0), ``NumMarkers`` and ``Units`` (mm, cm or m) are required;
    ``NumFrames``, if it disagrees with the rows read, is logged as a warning.
    Line 4 is ``Frame#``, ``Time`` and the marker labels (empty fields
    dropped, labels may contain spaces); line 5 names the coordinates
    ``X1 Y1 Z1 X2 ...``. Data rows follow (blank lines skipped): every tab
    separates a field, empty fields and missing trailing fields are NaN. Time
    must be finite and strictly increasing.

    Raises
    ------
    LabFileError
        Missing header keys, unknown units, label/column count mismatch, a
        field that is not a number (the message names line, marker and axis),
        a time that does not increase, or text that is not UTF-8.
    """
    path = Path(path)
    lines = _read_lines(path)
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise LabFileError(f"{path}: not a TRC file (needs 5 header lines, the first starting with 'PathFileType')")
    header = _trc_header(lines[1], lines[2], path)
    for key in ("DataRate", "NumMarkers", "Units"):
        if key not in header:
            raise LabFileError(f"{path}: header lines 2-3 give no {key!r}")
    unit = header["Units"]
    if unit not in LENGTH_SCALE:
        raise LabFileError(f"{path}: line 3: header Units {unit!r} is not one of {sorted(LENGTH_SCALE)}")
    rate = _number(header["DataRate"], f"{path}: line 3, DataRate")
    if not (math.isfinite(rate) and rate > 0):
        raise LabFileError(f"{path}: line 3: DataRate {header['DataRate']!r} is not a positive rate in Hz")
    n_markers = _count(header["NumMarkers"], f"{path}: line 3, NumMarkers")

    label_fields = _header_fields(lines[3])
    if label_fields[:2] != ["Frame#", "Time"]:
        raise LabFileError(f"{path}: line 4 must start with 'Frame#' and 'Time', found {label_fields[:2]}")
    labels = tuple(label_fields[2:])
    if len(labels) != n_markers:
        raise LabFileError(f"{path}: header NumMarkers={header['NumMarkers']} but line 4 names {len(labels)} markers")
    axes = _header_fields(lines[4])
    expected = [f"{c}{i + 1}" for i in range(n_markers) for c in "XYZ"]
    if axes[: len(expected)] != expected:
        k = next((i for i, (a, e) in enumerate(zip(axes, expected)) if a != e), len(axes))
        found = repr(axes[k]) if k < len(axes) else "nothing"
        raise LabFileError(
            f"{path}: line 5: coordinate {k + 1} of marker {labels[k // 3]!r} must be {expected[k]!r}, found {found}"
        )

    n_values = 2 + 3 * n_markers
    rows, linenos = [], []
    for lineno, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        fields = line.split("\t")
        while len(fields) > n_values and not fields[-1].strip():
            fields.pop()  # trailing tabs
        if len(fields) > n_values:
            raise LabFileError(f"{path}: line {lineno} has {len(fields)} fields, expected {n_values}")
        fields += [""] * (n_values - len(fields))  # trailing markers missing
        row = [_number(fields[0], f"{path}: line {lineno}, column Frame#"),
               _number(fields[1], f"{path}: line {lineno}, column Time")]
        for j, text in enumerate(fields[2:]):
            row.append(_number(text, f"{path}: line {lineno}, marker {labels[j // 3]} {'XYZ'[j % 3]}"))
        rows.append(row)
        linenos.append(lineno)
    if not rows:
        raise LabFileError(f"{path}: no data rows after line 5")
    table = np.array(rows)
    _check_time(table[:, 1], linenos, path, "Time")
    if "NumFrames" in header and _count(header["NumFrames"], f"{path}: line 3, NumFrames") != len(rows):
        log.warning("%s: header NumFrames=%s but %d data rows were read", path, header["NumFrames"], len(rows))

    points = table[:, 2:].reshape(len(rows), n_markers, 3)
    if zero_is_missing:
        points = _zeros_missing(points, labels, str(path))
    data = points * LENGTH_SCALE[unit] @ lab_rotation(up_axis).T
    return MarkerData(table[:, 1], labels, data, rate, "m", str(path), unit)


def _format_rows(table: np.ndarray, sep: str, nan: str) -> list[str]:
    """Each row of a 2-D float table as one line, every value ``%.10g``, ``sep`` between them, NaN as ``nan``.

    One ``%`` per row over a preformatted pattern (not one format call per value); rows holding NaN
    are formatted value by value so that NaN can be written as ``nan`` ("" for a gap, "nan", ...).
    """
    table = np.asarray(table, dtype=float)
    if table.ndim != 2:
        raise ValueError(f"a table must be 2-D, got shape {table.shape}")
    pattern = sep.join(["%.10g"] * table.shape[1])
    lines = [pattern % tuple(row) for row in table.tolist()]
    for k in np.flatnonzero(np.isnan(table).any(axis=1)):
        lines[k] = sep.join(nan if x != x else "%.10g" % x for x in table[k].tolist())
    return lines


def write_trc(path: str | Path, markers: MarkerData, *, units: str = "mm") -> Path:
    """Write markers as an OpenSim TRC file (Y up, as hkf holds them), readable by :func:`read_trc`.

    Parameters
    ----------
    path : path-like
    markers : MarkerData
        Positions in m; NaN samples are written as empty fields (gaps).
    units : {"mm", "cm", "m"}
        Length unit of the file.
    """
    path = Path(path)
    if units not in LENGTH_SCALE:
        raise ValueError(f"{path}: units must be one of {sorted(LENGTH_SCALE)}, got {units!r}")
    n_frames, n_markers = markers.data.shape[:2]
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{markers.rate_hz:g}\t{markers.rate_hz:g}\t{n_frames}\t{n_markers}\t{units}\t{markers.rate_hz:g}\t1\t{n_frames}",
        "\t".join(["Frame#", "Time"] + [f"{lab}\t\t" for lab in markers.labels]).rstrip("\t"),
        "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(n_markers)),
    ]
    values = markers.data.reshape(n_frames, -1) / LENGTH_SCALE[units]
    rows = _format_rows(np.column_stack([markers.time_s, values]), "\t", "")
    lines += [f"{k + 1}\t{row}" for k, row in enumerate(rows)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ------------------------------------------------------------------- MOT / STO


def read_mot(path: str | Path) -> TimeSeries:
    """Read an OpenSim MOT or STO table.

    The header runs to the line ``endheader``; ``key=value`` lines fill
    ``header`` (other lines are free text, the first one the table name).
    ``inDegrees`` (yes/no) sets ``in_degrees``; ``nRows`` and ``nColumns``,
    where given, must equal the data rows and the columns (time included).
    The first non-blank line after ``endheader`` holds the column labels,
    tab separated (whitespace separated if it has no tab), ``time`` first;
    then one row of numbers per sample, whitespace separated. Time is in s and
    must be finite and strictly increasing. Values are returned as stored:
    angular columns stay in degrees when ``in_degrees`` is True, because only
    the model knows which columns are angles (OpenSim mixes angles and
    translations). ``units`` are those of the header's ``hkf_units`` line
    (:func:`write_sto`), not converted; ``""`` where the file has none.

    Raises
    ------
    LabFileError
        No ``endheader``, a bad ``inDegrees``/``nRows``/``nColumns``/``hkf_units`` value or
        count, first column not ``time``, an empty or repeated label, no data
        rows, a row with the wrong number of fields, a field that is not a
        number, a time that does not increase, or text that is not UTF-8. The
        message names the file and the line (and the column where there is one).
    """
    path = Path(path)
    lines = _read_lines(path)
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise LabFileError(f"{path}: no 'endheader' line") from None
    header, header_line, name = {}, {}, ""
    for i, line in enumerate(lines[:end]):
        text = line.strip()
        if "=" in text:
            key, value = text.split("=", 1)
            header[key.strip()] = value.strip()
            header_line[key.strip()] = i + 1
        elif i == 0 and text:
            name = text
    flag = header.get("inDegrees", "").lower()
    in_degrees = {"yes": True, "no": False}.get(flag)
    if flag and in_degrees is None:
        raise LabFileError(
            f"{path}: line {header_line['inDegrees']}: inDegrees={header['inDegrees']!r} is neither yes nor no"
        )

    body = [(n, line) for n, line in enumerate(lines[end + 1:], start=end + 2) if line.strip()]
    if not body:
        raise LabFileError(f"{path}: no column labels after endheader (line {end + 1})")
    label_line, label_text = body[0]
    labels = [s.strip() for s in (label_text.split("\t") if "\t" in label_text else label_text.split())]
    while labels and not labels[-1]:
        labels.pop()
    if labels[0].lower() != "time":
        raise LabFileError(f"{path}: line {label_line}: first column is {labels[0]!r}, expected 'time'")
    if "" in labels:
        raise LabFileError(f"{path}: line {label_line}: column {labels.index('') + 1} has no label")
    repeated = sorted({lab for lab in labels if labels.count(lab) > 1})
    if repeated:
        raise LabFileError(f"{path}: line {label_line}: repeated column labels {repeated}")
    if len(body) < 2:
        raise LabFileError(f"{path}: no data rows after the column labels (line {label_line})")
    rows = []
    for lineno, line in body[1:]:
        fields = line.split()
        if len(fields) != len(labels):
            raise LabFileError(f"{path}: line {lineno} has {len(fields)} fields, expected {len(labels)}")
        rows.append([_number(t, f"{path}: line {lineno}, column {labels[j]}") for j, t in enumerate(fields)])
    table = np.array(rows, dtype=float)
    for key, found in (("nRows", len(rows)), ("nColumns", len(labels))):
        if key in header:
            where = f"{path}: line {header_line[key]}"
            if _count(header[key], f"{where}, {key}") != found:
                what = "data rows follow" if key == "nRows" else f"columns are labelled on line {label_line}"
                raise LabFileError(f"{where}: {key}={header[key]} but {found} {what}")
    _check_time(table[:, 0], [n for n, _ in body[1:]], path, labels[0])
    units = [""] * len(labels)
    if UNITS_KEY in header:
        units = [u.strip() for u in header[UNITS_KEY].split(",")]
        where = f"{path}: line {header_line[UNITS_KEY]}"
        if len(units) != len(labels):
            raise LabFileError(f"{where}: {UNITS_KEY} lists {len(units)} units but {len(labels)} columns are "
                               f"labelled on line {label_line}")
        if units[0] not in ("", "s"):
            raise LabFileError(f"{where}: {UNITS_KEY} gives time in {units[0]!r}; STO/MOT time is in s")
    return TimeSeries(
        time_s=table[:, 0], labels=tuple(labels[1:]), data=table[:, 1:], rate_hz=_rate_of(table[:, 0]),
        units=tuple(units[1:]), in_degrees=in_degrees, header=header, name=name, source=str(path),
    )


read_sto = read_mot
"""Read an OpenSim STO table (same format as MOT; see :func:`read_mot`)."""


def write_sto(path: str | Path, series: TimeSeries, *, in_degrees: bool | None = None) -> Path:
    """Write a table in the OpenSim 4 STO/MOT format (readable by OpenSim and :func:`read_mot`).

    Parameters
    ----------
    path : path-like
        Output file (``.sto`` or ``.mot``).
    series : TimeSeries
        The columns to write, as they are (no unit conversion).
    in_degrees : bool, optional
        The ``inDegrees`` flag; defaults to ``series.in_degrees`` and must be
        known from one of them.

    ``series.header`` entries other than those written here (version, nRows,
    nColumns, inDegrees, hkf_units) follow as ``key=value`` lines, e.g. how the data were
    made; keys are letters, digits, ``_`` and ``.``, values one line. Where a column's unit
    is known, ``hkf_units`` lists the unit of every column, time (``s``) first, comma
    separated in the order of the labels (empty where unknown), e.g.
    ``hkf_units=s,deg,m``; :func:`read_mot` reads it back into ``TimeSeries.units``.
    Values are written ``%.10g``; NaN as ``nan``.
    """
    return _write_sto(Path(path), series, in_degrees, _format_rows(_with_time(series), "\t", "nan"))


def _with_time(series: TimeSeries) -> np.ndarray:
    return np.column_stack([series.time_s, series.data])


def _write_sto(path: Path, series: TimeSeries, in_degrees: bool | None, rows: list[str]) -> Path:
    """:func:`write_sto` of rows already formatted (tab separated, time first)."""
    flag = series.in_degrees if in_degrees is None else in_degrees
    if flag is None:
        raise ValueError(f"{path}: state in_degrees (the series does not say whether its angles are degrees)")
    n_rows, n_cols = series.data.shape
    extra = []
    if any(series.units):
        bad = [u for u in series.units if "," in u or "\n" in u]
        if bad:
            raise ValueError(f"{path}: unit {bad[0]!r} cannot be written in hkf_units (no commas or line breaks)")
        extra.append(f"{UNITS_KEY}=" + ",".join(("s",) + tuple(series.units)))
    for key, value in series.header.items():
        if key in ("version", "nRows", "nColumns", "inDegrees", UNITS_KEY):
            continue
        value = str(value)
        if not re.fullmatch(r"[A-Za-z0-9_.]+", key) or "\n" in value or value.strip().lower() == "endheader":
            raise ValueError(f"{path}: header entry {key!r}={value!r} cannot be written as one key=value line")
        extra.append(f"{key}={value}")
    lines = [
        series.name or path.stem,
        "version=1",
        f"nRows={n_rows}",
        f"nColumns={n_cols + 1}",
        f"inDegrees={'yes' if flag else 'no'}",
        *extra,
        "endheader",
        "\t".join(("time",) + tuple(series.labels)),
    ]
    path.write_text("\n".join(lines + rows) + "\n", encoding="utf-8")
    return path


write_mot = write_sto
"""Write an OpenSim MOT table (same format as STO; see :func:`write_sto`)."""


# -------------------------------------------------------------------------- CSV


def split_unit_label(label: str) -> tuple[str, str]:
    """'knee [deg]' -> ('knee', 'deg'); 'knee' -> ('knee', '')."""
    label = label.strip()
    if label.endswith("]") and "[" in label:
        name, unit = label[:-1].rsplit("[", 1)
        return name.strip(), unit.strip()
    return label, ""


def read_csv(
    path: str | Path,
    units: str | dict[str, str] | None = None,
    *,
    time_column: str = "time",
    delimiter: str = ",",
    require_units: Iterable[str] = (),
) -> TimeSeries:
    """Read a plain CSV table and convert its columns to SI.

    Columns whose unit is in :data:`UNIT_SCALE` are converted (mm to m, deg to
    rad, ...); other units (e.g. V, %BW) are kept and reported in ``units``.

    Parameters
    ----------
    path : path-like
        File with one header row of labels and one row per sample; empty
        fields are NaN, blank rows are skipped, empty fields after the last
        labelled column are ignored (spreadsheet exports end rows with a comma).
    units : str or dict, optional
        Units stated by the caller: one unit for every data column, or a
        mapping label -> unit. Columns written as ``"label [unit]"`` carry their
        own unit; a stated unit that contradicts it is an error. The index
        (``time_column``) is in s unless labelled otherwise.
    time_column : str
        Label (without its unit) of the index column, usually time; its values
        become ``TimeSeries.time_s`` (any unit it is labelled with is converted,
        e.g. ``knee_flexion [deg]`` to rad).
    delimiter : str
        Field separator.
    require_units : iterable of str
        Labels (without unit) of columns that must carry their unit in the
        file, as ``"label [unit]"``, e.g. an angle that may be in deg or rad: a
        unit stated in ``units`` does not stand in for it.

    Raises
    ------
    LabFileError
        No time column, an empty or repeated label, a column without a unit
        (neither in the file nor stated) or a required column without a
        labelled unit, conflicting units, a row with more or fewer fields than
        the header, a field that is not a number, or text that is not UTF-8
        (the message names file, line and column).
    """
    path = Path(path)
    reader = csv.reader(_read_lines(path), delimiter=delimiter)
    rows = []
    try:
        for row in reader:
            if any(s.strip() for s in row):
                rows.append((reader.line_num, row))
    except csv.Error as exc:
        raise LabFileError(f"{path}: line {reader.line_num}: {exc}") from None
    if not rows:
        raise LabFileError(f"{path}: empty file")
    header_line, header = rows[0]
    while header and not header[-1].strip():
        header.pop()
    parsed = [split_unit_label(s) for s in header]
    names = [n for n, _ in parsed]
    if "" in names:
        raise LabFileError(f"{path}: line {header_line}: column {names.index('') + 1} has no label")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise LabFileError(f"{path}: line {header_line}: repeated column labels {repeated}")
    if time_column not in names:
        raise LabFileError(f"{path}: no time column {time_column!r} in the header {names}")
    it = names.index(time_column)
    file_units = dict(parsed)
    for name in require_units:
        if name not in file_units:
            raise LabFileError(f"{path}: no column {name!r} (it is required, labelled with its unit)")
        if not file_units[name]:
            raise LabFileError(
                f"{path}: line {header_line}: column {name!r} must carry its unit in the file, as '{name} [unit]'"
            )

    def stated(name: str) -> str:
        if isinstance(units, dict):
            return units.get(name, "")
        return units or ""

    column_units = []
    for j, (name, file_unit) in enumerate(parsed):
        given = stated(name) if j != it else ("" if file_unit else "s")
        if file_unit and given and file_unit != given:
            raise LabFileError(f"{path}: column {name!r} is labelled [{file_unit}] but units={given!r} was stated")
        unit = file_unit or given
        if not unit:
            raise LabFileError(f"{path}: column {name!r} has no unit; label it '{name} [unit]' or pass units=")
        column_units.append(unit)

    table = np.empty((len(rows) - 1, len(names)))
    for i, (lineno, row) in enumerate(rows[1:]):
        while len(row) > len(names) and not row[-1].strip():
            row.pop()  # trailing delimiters
        if len(row) != len(names):
            raise LabFileError(f"{path}: line {lineno} has {len(row)} fields, expected {len(names)}")
        table[i] = [_number(t, f"{path}: line {lineno}, column {names[j]}") for j, t in enumerate(row)]
    si_units = []
    for j, unit in enumerate(column_units):
        table[:, j], si = _to_si(table[:, j], unit, f"{path}: column {names[j]}")
        si_units.append(si)
    keep = [j for j in range(len(names)) if j != it]
    time = table[:, it]
    return TimeSeries(
        time_s=time, labels=tuple(names[j] for j in keep), data=table[:, keep], rate_hz=_rate_of(time),
        units=tuple(si_units[j] for j in keep), in_degrees=None, source=str(path),
    )


def write_csv(path: str | Path, series: TimeSeries, *, delimiter: str = ",") -> Path:
    """Write a table as CSV: header ``time [s],label [unit],...``, NaN as empty fields.

    Columns with an unknown unit (``""``) are written without a bracket; when
    read back with :func:`read_csv` their unit must then be stated.
    """
    path = Path(path)
    if delimiter.isalnum() or delimiter in ".+-" or len(delimiter) != 1:
        raise ValueError(f"{path}: delimiter {delimiter!r} could be part of a number; use one of , ; or a tab")
    return _write_csv(path, series, delimiter, _format_rows(_with_time(series), delimiter, ""))


def _write_csv(path: Path, series: TimeSeries, delimiter: str, rows: list[str]) -> Path:
    """:func:`write_csv` of rows already formatted (``delimiter`` separated, time first, NaN empty)."""
    header = ["time [s]"] + [f"{lab} [{u}]" if u else lab for lab, u in zip(series.labels, series.units)]
    with path.open("w", newline="", encoding="utf-8") as fh:
        csv.writer(fh, delimiter=delimiter).writerow(header)  # labels quoted where they need it; numbers never do
        fh.write("\r\n".join(rows) + "\r\n")
    return path


def write_sto_csv(stem: str | Path, series: TimeSeries) -> list[Path]:
    """``STEM.sto`` (:func:`write_sto`) and ``STEM.csv`` (:func:`write_csv`) of one table, each value
    formatted once for both files; returns both paths."""
    stem = Path(stem)
    table = _with_time(series)
    rows = _format_rows(table, "\t", "nan")
    csv_rows = [row.replace("\t", ",") for row in rows]
    for k in np.flatnonzero(np.isnan(table).any(axis=1)):  # NaN: "nan" in STO, an empty field in CSV
        csv_rows[k] = ",".join("" if field == "nan" else field for field in rows[k].split("\t"))
    return [_write_sto(stem.with_name(stem.name + ".sto"), series, None, rows),
            _write_csv(stem.with_name(stem.name + ".csv"), series, ",", csv_rows)]


# -------------------------------------------------------------------------- C3D


def _c3d_strings(params, group: str, name: str) -> list[str]:
    try:
        return [str(s).strip() for s in params[group][name]["value"]]
    except KeyError:
        return []


def _c3d_platform(
    pf: dict, time: np.ndarray, rate: float, rot: np.ndarray, threshold_n: float, where: str
) -> ForcePlatform:
    """One ezc3d platform in the lab frame, SI, with its unloaded samples set to zero load."""
    pos_unit, mom_unit, f_unit = pf["unit_position"].strip(), pf["unit_moment"].strip(), pf["unit_force"].strip()
    if pos_unit not in LENGTH_SCALE:
        raise LabFileError(f"{where}: position unit {pos_unit!r} is not one of {sorted(LENGTH_SCALE)}")
    if UNIT_SCALE.get(mom_unit, (0, ""))[1] != "N·m" or UNIT_SCALE.get(f_unit, (0, ""))[1] != "N":
        raise LabFileError(f"{where}: force/moment units {f_unit!r}/{mom_unit!r} are not N and N·m or N·mm")
    f_scale, m_scale, p_scale = UNIT_SCALE[f_unit][0], UNIT_SCALE[mom_unit][0], LENGTH_SCALE[pos_unit]
    force = np.asarray(pf["force"], dtype=float).T * f_scale @ rot.T
    cop = np.asarray(pf["center_of_pressure"], dtype=float).T * p_scale @ rot.T
    moment = np.asarray(pf["Tz"], dtype=float).T * m_scale @ rot.T

    nan_force = np.isnan(force).any(axis=1)
    if nan_force.any():
        k = int(np.flatnonzero(nan_force)[0])
        raise LabFileError(
            f"{where}: sample {k} (t = {time[k]:.6g} s): force {force[k].tolist()} N has NaN; the analog force "
            f"channels have a gap there ({int(nan_force.sum())} of {len(force)} samples), so whether the plate is "
            "loaded cannot be told"
        )
    magnitude = np.linalg.norm(force, axis=1)
    loaded = magnitude >= threshold_n
    undefined = loaded & ~(np.isfinite(cop).all(axis=1) & np.isfinite(moment).all(axis=1))
    if undefined.any():
        k = int(np.flatnonzero(undefined)[0])
        log.warning(
            "%s: %d loaded samples have no finite centre of pressure or free moment and are read as unloaded "
            "(first: sample %d, t = %.6g s, |F| = %.4g N)", where, int(undefined.sum()), k, time[k], magnitude[k],
        )
        loaded &= ~undefined
    force[~loaded] = 0.0
    moment[~loaded] = 0.0
    cop[~loaded] = np.nan
    return ForcePlatform(
        time_s=time, force=force, cop=cop, free_moment=moment,
        corners=np.asarray(pf["corners"], dtype=float).T * p_scale @ rot.T,
        rate_hz=rate, loaded=loaded,
    )


def read_c3d(
    path: str | Path, *, up_axis: str, zero_is_missing: bool = True, load_threshold_n: float = 1.0
) -> C3dData:
    """Read a C3D file with ezc3d: markers, analog channels and force platforms.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    up_axis : {"y", "z"}
        Vertical axis of the file's lab frame; required because C3D files have
        no standard one (many are Z up). Markers, CoP, forces and moments are
        rotated into the Y-up lab frame with :func:`lab_rotation`.
    zero_is_missing : bool
        Read a marker at exactly (0, 0, 0) (in POINT:UNITS) as missing (NaN),
        as exports that write occluded markers so need; counts per marker are
        logged at INFO. A marker missing in every frame stays, all NaN
        (:meth:`MarkerData.missing_labels`).
    load_threshold_n : float
        Force magnitude in N below which a platform sample is unloaded.

    Returns
    -------
    C3dData
        ``markers`` in m (from POINT:UNITS; points with a negative residual are
        NaN), ``analogs`` as ezc3d scales them, converted to SI where
        ANALOG:UNITS is a known unit (volts stay volts), and ``platforms`` with
        force (N), CoP (m) and free moment (N·m) in the lab frame (Y up). Times
        in s counted from C3D frame 0: the first recorded frame is at
        ``first_frame / rate``, for markers and analogs alike.

    Notes
    -----
    Unloaded platform samples: ezc3d gives NaN (or infinite) centre of
    pressure and free moment while a plate is unloaded. A sample is read as
    unloaded, i.e. force 0, free moment 0 and CoP NaN, when its force
    magnitude is below ``load_threshold_n``, or when its CoP or free moment is
    not finite (that second case, with a force above the threshold, is logged
    as a warning: measured force is dropped). So CoP is NaN exactly where the
    force is zero. A NaN force is an error naming the file, the platform and
    the sample: it comes from a gap in the analog force channels (ezc3d then
    gives NaN in all three components), so whether the plate was loaded there
    cannot be told.

    Raises
    ------
    FileNotFoundError
        No such file.
    LabFileError
        A file ezc3d cannot read, unknown units, label/data count mismatches,
        or a NaN platform force.
    """
    path = Path(path)
    rot = lab_rotation(up_axis)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such C3D file")
    try:
        c3d = ezc3d.c3d(str(path), extract_forceplat_data=True)
    except (OSError, RuntimeError, ValueError, IndexError) as exc:  # ezc3d: OSError for a malformed file
        raise LabFileError(f"{path}: ezc3d cannot read it as C3D: {exc}") from None
    params = c3d["parameters"]

    # markers
    head = c3d["header"]["points"]
    rate = float(head["frame_rate"])
    labels = tuple(_c3d_strings(params, "POINT", "LABELS"))
    points = np.array(c3d["data"]["points"][:3], dtype=float)  # (3, M, F)
    residuals = c3d["data"]["meta_points"]["residuals"][0]  # (M, F)
    points[:, residuals < 0] = np.nan
    unit_list = _c3d_strings(params, "POINT", "UNITS")
    unit = unit_list[0] if unit_list else ""
    if points.shape[1] and unit not in LENGTH_SCALE:
        raise LabFileError(f"{path}: POINT:UNITS {unit!r} is not one of {sorted(LENGTH_SCALE)}")
    if len(labels) != points.shape[1]:
        raise LabFileError(f"{path}: POINT:LABELS names {len(labels)} markers, the data hold {points.shape[1]}")
    n_frames = points.shape[2]
    t0 = head["first_frame"] / rate
    time = t0 + np.arange(n_frames) / rate
    points = np.transpose(points, (2, 1, 0))  # (F, M, 3)
    if zero_is_missing:
        points = _zeros_missing(points, labels, str(path))
    data = points * LENGTH_SCALE.get(unit, 1.0) @ rot.T
    markers = MarkerData(time, labels, data, rate, "m", str(path), unit or "m")

    # analog channels
    ahead = c3d["header"]["analogs"]
    arate = float(ahead["frame_rate"]) if ahead["size"] else float("nan")
    analog = np.array(c3d["data"]["analogs"][0], dtype=float).T  # (Fa, C)
    alabels = _c3d_strings(params, "ANALOG", "LABELS")[: analog.shape[1]]
    if len(alabels) != analog.shape[1]:
        raise LabFileError(f"{path}: ANALOG:LABELS names {len(alabels)} channels, the data hold {analog.shape[1]}")
    aunits_file = _c3d_strings(params, "ANALOG", "UNITS")
    aunits = []
    for j, lab in enumerate(alabels):
        u = aunits_file[j] if j < len(aunits_file) else ""
        analog[:, j], si = _to_si(analog[:, j], u, f"{path}: analog {lab}")
        aunits.append(si)
    atime = t0 + np.arange(analog.shape[0]) / arate if analog.shape[0] else np.zeros(0)
    analogs = TimeSeries(atime, tuple(alabels), analog, arate, tuple(aunits), source=str(path))

    # force platforms (ezc3d: lab-frame force, CoP and free moment Tz)
    platforms = tuple(
        _c3d_platform(pf, atime, arate, rot, load_threshold_n, f"{path}: force platform {k + 1}")
        for k, pf in enumerate(c3d["data"]["platform"])
    )
    return C3dData(markers, analogs, platforms)


@dataclass(frozen=True)
class OsimGeometry:
    """Markers and joint locations of an OpenSim model (all in body frames, m).

    Attributes
    ----------
    markers : dict of str to (str, ndarray (3,))
        Marker name → (body name, location in that body's frame).
    joints : dict of str to (str, ndarray (3,))
        Joint name → (parent body name, "ground" for the lab, the joint's
        location in the parent body frame: the translation of its parent
        offset frame).
    source : str
    """

    markers: dict
    joints: dict
    source: str


def _osim_vector(element, tag: str, where: str) -> np.ndarray:
    text = element.findtext(tag)
    try:
        v = np.array(text.split(), float)
    except (AttributeError, ValueError):
        raise LabFileError(f"{where}: <{tag}> is not 3 numbers: {text!r}") from None
    if v.shape != (3,) or not np.isfinite(v).all():
        raise LabFileError(f"{where}: <{tag}> is not 3 finite numbers: {text!r}")
    return v


def read_osim(path: str | Path) -> OsimGeometry:
    """Markers and joint locations of an OpenSim 4 ``.osim`` model (:class:`OsimGeometry`).

    Reads ``<Marker>`` (``socket_parent_frame`` and ``location``) and, per
    ``<Joint>``, the ``translation`` of the ``PhysicalOffsetFrame`` its
    ``socket_parent_frame`` names (OpenSim 4 format). A marker or joint on an
    offset frame rather than a body is refused, as are OpenSim 3 files.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise LabFileError(f"{path}: cannot read OpenSim model: {exc}") from None
    version = root.get("Version", "")
    if root.tag != "OpenSimDocument" or not version.isdigit() or int(version) < 40000:
        raise LabFileError(f"{path}: not an OpenSim 4 model (root <{root.tag}> Version {root.get('Version')!r})")

    def body_of(socket: str | None, where: str) -> str:
        if socket == "/ground":
            return "ground"
        if not socket or not socket.startswith("/bodyset/") or socket.count("/") != 2:
            raise LabFileError(f"{path}: {where} is attached to {socket!r}, not to a body (/bodyset/NAME)")
        return socket.rsplit("/", 1)[1]

    markers = {}
    for m in root.iter("Marker"):
        where = f"marker {m.get('name')!r}"
        markers[m.get("name")] = (body_of(m.findtext("socket_parent_frame"), where),
                                  _osim_vector(m, "location", f"{path}: {where}"))
    joints = {}
    for objects in root.iterfind(".//JointSet/objects"):
        for joint in objects:
            name, where = joint.get("name"), f"joint {joint.get('name')!r}"
            parent = joint.findtext("socket_parent_frame")
            frames = {f.get("name"): f for f in joint.iter("PhysicalOffsetFrame")}
            if parent not in frames:
                if joint.find("location_in_parent") is not None:
                    raise LabFileError(f"{path}: {where} is in OpenSim 3 format (location_in_parent); "
                                       "open and save the model in OpenSim 4")
                continue  # attached to its parent's own frame: no offset to read
            offset = frames[parent]
            joints[name] = (body_of(offset.findtext("socket_parent"), f"{where} parent frame {parent!r}"),
                            _osim_vector(offset, "translation", f"{path}: {where} parent frame {parent!r}"))
    return OsimGeometry(markers, joints, str(path))
