"""Pressure-sensor files: sensel frames exported as ASCII/CSV (Tekscan layout), read and written.

``KEY value [unit]`` header lines, then ``Frame N`` blocks of rows × columns.
Pressures become Pa on reading (:data:`PRESSURE_UNITS`; "raw" keeps
uncalibrated counts), lengths m, times s. Malformed files raise
:class:`hkf.io.LabFileError` naming the file and line.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hkf.io import LabFileError

log = logging.getLogger(__name__)

#: Pressure units accepted in files, as factors to Pa; "raw" marks uncalibrated counts.
PRESSURE_UNITS = {
    "pa": 1.0,
    "kpa": 1e3,
    "mpa": 1e6,
    "bar": 1e5,
    "psi": 6894.757293168361,
    "mmhg": 133.322387415,
    "raw": None,
}
_LENGTH = {"m": 1.0, "meters": 1.0, "cm": 1e-2, "centimeters": 1e-2, "mm": 1e-3, "millimeters": 1e-3}
_FRAME_LINE = re.compile(r"^\s*frame\s*[,:]?\s*(\d+)\s*[,;]*\s*$", re.IGNORECASE)
_NON_SENSING = "B"  # Tekscan marks sensels outside the sensing area with 'B'


# ------------------------------------------------------------------ frames


@dataclass(frozen=True)
class PressureFrames:
    """Sensel frames of one pressure-sensor recording.

    Attributes
    ----------
    values : ndarray, shape (F, R, C)
        Pressure in Pa (``units == "Pa"``) or raw sensor counts (``units == "raw"``),
        ≥ 0; 0 on non-sensing sensels.
    rate_hz : float
        Frame rate, Hz.
    sensel_pitch_m : tuple of float
        (row pitch, column pitch), m: centre-to-centre sensel spacing along the
        row index and along the column index.
    units : {"Pa", "raw"}
    sensing : ndarray of bool, shape (R, C), optional
        False for sensels outside the sensing area; default all True.
    time_s : ndarray, shape (F,), optional
        Frame times, s; default ``arange(F) / rate_hz``.
    sensor : str
        Sensor model or serial (from the file's SENSOR_TYPE, if any).
    source : str
        The file the frames came from.
    header : dict
        Header entries as read (key -> text).
    """

    values: np.ndarray
    rate_hz: float
    sensel_pitch_m: tuple[float, float]
    units: str
    sensing: np.ndarray | None = None
    time_s: np.ndarray | None = None
    sensor: str = ""
    source: str = ""
    header: dict = field(default_factory=dict)

    def __post_init__(self):
        name = self.source or "PressureFrames"
        values = np.asarray(self.values, dtype=float)
        if values.ndim != 3 or min(values.shape) == 0:
            raise ValueError(f"{name}: frames must have shape (frames, rows, columns), got {values.shape}")
        if self.units not in ("Pa", "raw"):
            raise ValueError(f"{name}: units must be 'Pa' or 'raw', got {self.units!r}")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"{name}: frame rate must be > 0 Hz, got {self.rate_hz}")
        pitch = tuple(float(p) for p in self.sensel_pitch_m)
        if len(pitch) != 2 or not all(np.isfinite(p) and p > 0 for p in pitch):
            raise ValueError(f"{name}: sensel_pitch_m must be two lengths > 0 m, got {self.sensel_pitch_m}")
        bad = np.flatnonzero(~np.isfinite(values).all(axis=(1, 2)) | (values < 0).any(axis=(1, 2)))
        if bad.size:
            raise ValueError(f"{name}: negative or non-finite sensel values in frames {bad[:10].tolist()}")
        sensing = np.ones(values.shape[1:], bool) if self.sensing is None else np.asarray(self.sensing, bool)
        if sensing.shape != values.shape[1:]:
            raise ValueError(f"{name}: sensing mask has shape {sensing.shape}, frames are {values.shape[1:]}")
        time = np.arange(len(values)) / self.rate_hz if self.time_s is None else np.asarray(self.time_s, float)
        if time.shape != (len(values),) or np.any(np.diff(time) <= 0):
            raise ValueError(f"{name}: time_s must be increasing with shape ({len(values)},), got {time.shape}")
        for key, value in (("values", values), ("sensel_pitch_m", pitch), ("sensing", sensing), ("time_s", time)):
            object.__setattr__(self, key, value)

    @property
    def n_frames(self) -> int:
        return self.values.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of sensels."""
        return self.values.shape[1], self.values.shape[2]

    @property
    def sensel_area_m2(self) -> float:
        return self.sensel_pitch_m[0] * self.sensel_pitch_m[1]


def _header_number(header: dict, key: str, path: Path) -> tuple[float, str] | None:
    """(value, unit text) of a numeric header entry, or None if absent."""
    if key not in header:
        return None
    tokens, lineno = header[key]
    if not tokens:
        raise LabFileError(f"{path}: line {lineno}: {key} has no value")
    try:
        return float(tokens[0]), " ".join(tokens[1:]).lower()
    except ValueError:
        raise LabFileError(f"{path}: line {lineno}: {key} {tokens[0]!r} is not a number") from None


def _area_scale(unit: str) -> float | None:
    """Factor to m² of an area unit written 'cm2', 'sq cm', 'cm^2', 'mm²', ... (None if unknown)."""
    u = unit.replace(" ", "").replace("^2", "2").replace("²", "2")
    if u.startswith("sq"):
        u = u[2:] + "2"
    return {"m2": 1.0, "cm2": 1e-4, "mm2": 1e-6}.get(u)


def _split_fields(line: str) -> list[str]:
    parts = line.split(",") if "," in line else line.replace(";", " ").split()
    parts = [p.strip() for p in parts]
    while parts and not parts[-1]:
        parts.pop()  # trailing delimiter
    return parts


def read_pressure_frames(
    path: str | Path,
    *,
    rate_hz: float | None = None,
    sensel_pitch_m: tuple[float, float] | None = None,
    units: str | None = None,
) -> PressureFrames:
    """Read sensel frames exported as ASCII or CSV (Tekscan F-Scan/I-Scan layout).

    Layout: header lines ``KEY value [unit]`` (fields separated by blanks or
    commas) up to the first ``Frame N`` line; then, for every frame, a
    ``Frame N`` line followed by ``ROWS`` lines of ``COLS`` values separated
    by commas (or blanks/semicolons). ``B`` marks a non-sensing sensel (read as 0,
    flagged in ``sensing``). Header keys used:

    ``ROWS``, ``COLS``
        Frame shape; without them the first frame sets it.
    ``SECONDS_PER_FRAME`` (s) or ``FRAME_RATE`` (Hz)
        Frame rate.
    ``ROW_SPACING``, ``COL_SPACING`` (with a length unit: mm, cm, m)
        Sensel pitch; ``SENSEL_AREA`` (cm2, mm2, m2), when present, must agree
        with their product to 1 %.
    ``UNITS``
        kPa, MPa, Pa, bar, psi, mmHg or Raw (uncalibrated counts).
    ``SENSOR_TYPE``
        Kept as ``sensor``.

    Frame times are ``(N - N_first) / rate`` from the frame numbers N.

    Parameters
    ----------
    path : path-like
    rate_hz, sensel_pitch_m, units : optional
        Stated by the caller where the file lacks them; where the file has
        them too, they must agree (rate and pitch to 1e-6 relative).

    Raises
    ------
    LabFileError
        A frame with the wrong number of rows or values, a value that is not
        a number, missing rate, pitch or units, or a stated value that
        disagrees with the file (naming file, line and frame).
    """
    path = Path(path)
    lines = path.read_text(errors="replace").splitlines()
    header: dict = {}
    i = 0
    while i < len(lines) and not _FRAME_LINE.match(lines[i]):
        tokens = [t for t in re.split(r"[,\s]+", lines[i].strip()) if t]
        if tokens:
            header[tokens[0].upper()] = (tokens[1:], i + 1)
        i += 1

    # frames
    numbers, frames, sensing_rows = [], [], []
    shape = None
    for key in ("ROWS", "COLS"):
        if key in header:
            value, _ = _header_number(header, key, path)
            shape = (shape or ()) + (int(value),)
    if shape is not None and len(shape) != 2:
        raise LabFileError(f"{path}: header gives only one of ROWS and COLS")
    while i < len(lines):
        match = _FRAME_LINE.match(lines[i])
        frame_line, number = i + 1, int(match.group(1))
        i += 1
        rows, where = [], []
        while i < len(lines) and not _FRAME_LINE.match(lines[i]):
            if lines[i].strip() and set(lines[i].strip()) != {","}:
                rows.append(_split_fields(lines[i]))
                where.append(i + 1)
            i += 1
        if shape is None and rows:
            shape = (len(rows), len(rows[0]))
        if shape is None or len(rows) != shape[0]:
            expected = shape[0] if shape else "some"
            raise LabFileError(f"{path}: frame {number} (line {frame_line}) has {len(rows)} rows, expected {expected}")
        values = np.empty(shape)
        non_sensing = np.zeros(shape, bool)
        for r, (fields, lineno) in enumerate(zip(rows, where)):
            if len(fields) != shape[1]:
                raise LabFileError(
                    f"{path}: line {lineno}: frame {number} row {r + 1} has {len(fields)} values, expected {shape[1]}"
                )
            try:
                values[r] = np.array(fields, dtype=float)
            except ValueError:  # 'B' sensels or a bad field: parse one by one
                for c, text in enumerate(fields):
                    if text.upper() == _NON_SENSING:
                        values[r, c], non_sensing[r, c] = 0.0, True
                        continue
                    try:
                        values[r, c] = float(text)
                    except ValueError:
                        raise LabFileError(
                            f"{path}: line {lineno}: frame {number} row {r + 1} column {c + 1}: cannot read {text!r}"
                        ) from None
            bad = np.flatnonzero(~np.isfinite(values[r]) | (values[r] < 0))
            if bad.size:
                raise LabFileError(
                    f"{path}: line {lineno}: frame {number} row {r + 1} column {bad[0] + 1}: "
                    f"{fields[bad[0]]!r} is not a finite value ≥ 0"
                )
        numbers.append(number)
        frames.append(values)
        sensing_rows.append(non_sensing)
    if not frames:
        raise LabFileError(f"{path}: no 'Frame N' blocks")
    numbers = np.array(numbers)
    if np.any(np.diff(numbers) <= 0):
        bad = int(np.flatnonzero(np.diff(numbers) <= 0)[0])
        raise LabFileError(f"{path}: frame numbers must increase; frame {numbers[bad + 1]} follows {numbers[bad]}")

    # rate
    spf, hz = _header_number(header, "SECONDS_PER_FRAME", path), _header_number(header, "FRAME_RATE", path)
    for key, entry in (("SECONDS_PER_FRAME", spf), ("FRAME_RATE", hz)):
        if entry is not None and not entry[0] > 0:
            raise LabFileError(f"{path}: line {header[key][1]}: {key} must be > 0, got {entry[0]}")
    file_rate = 1.0 / spf[0] if spf else hz[0] if hz else None
    if file_rate is not None and rate_hz is not None and abs(file_rate - rate_hz) > 1e-6 * rate_hz:
        raise LabFileError(f"{path}: rate_hz={rate_hz} Hz was stated but the file says {file_rate:.6g} Hz")
    rate = file_rate if file_rate is not None else rate_hz
    if rate is None:
        raise LabFileError(f"{path}: no SECONDS_PER_FRAME or FRAME_RATE in the header; pass rate_hz=")

    # sensel pitch
    pitch = []
    for key in ("ROW_SPACING", "COL_SPACING"):
        entry = _header_number(header, key, path)
        if entry is None:
            pitch.append(None)
            continue
        value, unit = entry
        unit = unit.split(" ")[0]
        if not unit:  # a spacing without unit is not guessed
            pitch.append(None)
            continue
        if unit not in _LENGTH:
            raise LabFileError(f"{path}: line {header[key][1]}: {key} unit {unit!r} is not one of mm, cm, m")
        pitch.append(value * _LENGTH[unit])
    if None in pitch:
        if sensel_pitch_m is None:
            raise LabFileError(f"{path}: no ROW_SPACING/COL_SPACING with a length unit in the header; "
                               "pass sensel_pitch_m=")
        pitch = [float(p) for p in sensel_pitch_m]
    elif sensel_pitch_m is not None and not np.allclose(pitch, sensel_pitch_m, rtol=1e-6, atol=0):
        raise LabFileError(f"{path}: sensel_pitch_m={tuple(sensel_pitch_m)} m was stated but the file says {pitch} m")
    area = _header_number(header, "SENSEL_AREA", path)
    if area is not None:
        scale = _area_scale(area[1])
        if scale is None:
            raise LabFileError(f"{path}: line {header['SENSEL_AREA'][1]}: SENSEL_AREA unit {area[1]!r} unknown")
        if abs(area[0] * scale - pitch[0] * pitch[1]) > 0.01 * pitch[0] * pitch[1]:
            raise LabFileError(
                f"{path}: SENSEL_AREA {area[0] * scale:.4g} m² disagrees with the spacings "
                f"{pitch[0]:.4g} × {pitch[1]:.4g} m"
            )

    # units
    file_units = " ".join(header["UNITS"][0]) if "UNITS" in header else None
    if file_units and units and file_units.lower() != units.lower():
        raise LabFileError(f"{path}: units={units!r} was stated but the file says UNITS {file_units}")
    unit = file_units or units
    if unit is None:
        raise LabFileError(f"{path}: no UNITS in the header; pass units=")
    if unit.lower() not in PRESSURE_UNITS:
        raise LabFileError(f"{path}: pressure unit {unit!r} is not one of {sorted(PRESSURE_UNITS)}")
    factor = PRESSURE_UNITS[unit.lower()]
    values = np.stack(frames) * (1.0 if factor is None else factor)
    sensing = ~np.any(sensing_rows, axis=0)
    sensor = " ".join(header["SENSOR_TYPE"][0]) if "SENSOR_TYPE" in header else ""
    return PressureFrames(
        values=values, rate_hz=float(rate), sensel_pitch_m=tuple(pitch), units="raw" if factor is None else "Pa",
        sensing=sensing, time_s=(numbers - numbers[0]) / rate, sensor=sensor, source=str(path),
        header={k: " ".join(v[0]) for k, v in header.items()},
    )


def write_pressure_frames(path: str | Path, frames: PressureFrames) -> Path:
    """Write frames in the layout :func:`read_pressure_frames` reads (kPa or Raw; 'B' off the sensing area)."""
    path = Path(path)
    rows, cols = frames.shape
    kpa = frames.units == "Pa"
    lines = [
        "DATA_TYPE MOVIE",
        f"SENSOR_TYPE {frames.sensor or 'unknown'}",
        f"ROWS {rows}",
        f"COLS {cols}",
        f"ROW_SPACING {frames.sensel_pitch_m[0] * 1e3:.10g} mm",
        f"COL_SPACING {frames.sensel_pitch_m[1] * 1e3:.10g} mm",
        f"SENSEL_AREA {frames.sensel_area_m2 * 1e6:.10g} mm2",
        f"SECONDS_PER_FRAME {1.0 / frames.rate_hz:.10g}",
        f"UNITS {'KPa' if kpa else 'Raw'}",
        "",
    ]
    scale = 1e-3 if kpa else 1.0
    numbers = np.rint(frames.time_s * frames.rate_hz).astype(int) + 1
    for number, frame in zip(numbers, frames.values):
        lines.append(f"Frame {number}")
        for r in range(rows):
            lines.append(",".join(
                f"{v * scale:.10g}" if frames.sensing[r, c] else _NON_SENSING for c, v in enumerate(frame[r])
            ))
        lines.append("")
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
