"""Load and validate the generic model data shipped in ``models/`` (package ``hkf.models``).

The files are plain CSV in the units of the thesis (cm, cm², degrees); this
module is the boundary where they become SI (m, m², rad). Every check failure
raises :class:`ModelDataError` naming the file and the row.
:func:`load_donor_model` gathers what :func:`hkf.urdf_gen.build.build_model_spec`
scales (urdf_gen is given the data; it does not read it).

Coordinates are in the Horsman et al. (2007) cadaver frame: origin at the right
hip joint centre, X anterior, Y superior, Z lateral (right).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import HkfError

SEGMENT_CODES = {1: "foot", 2: "tibia", 3: "patella", 4: "femur", 5: "pelvis"}
N_ELEMENTS = 161
N_PARTITIONS = 56
N_MUSCLES = 38
CM = 0.01

# Plausible magnitudes in thesis units; outside them a value is a unit mistake
# (e.g. mm or m typed in a cm column), not a measurement.
_COORD_LIMIT_CM = 120.0
_RANGES = {
    "fibre_length_cm": (0.5, 60.0),
    "sarcomere_length_um": (1.5, 4.5),
    "pennation_deg": (0.0, 80.0),
    "muscle_pcsa_cm2": (0.1, 200.0),
    "tendon_pcsa_cm2": (0.0, 20.0),
}


class ModelDataError(HkfError):
    """A model data file is malformed; the message names the file and row."""


@dataclass(frozen=True)
class MuscleSet:
    """The generic muscle set of Appendix A, in SI units and the cadaver frame.

    Element arrays have length 161 (``n_elements``), partition arrays 56.

    Attributes
    ----------
    element_names : list of str
        ``"<partition> <k>"``, k the element number within its partition.
    partition_of_element, muscle_of_element : (161,) int
        Index into ``partition_names`` / ``muscle_names``.
    origin_m, insertion_m : (161, 3) float
        Attachment points in the cadaver frame (m).
    origin_segment, insertion_segment : (161,) int
        Segment codes 1 foot, 2 tibia, 3 patella, 4 femur, 5 pelvis (after the
        documented corrections; ``insertion_segment_raw`` keeps the thesis value).
    partition_names, muscle_names : list of str
    muscle_of_partition : (56,) int
    fibre_length_m, sarcomere_length_m, pennation_rad : (56,) float
    muscle_pcsa_m2, tendon_pcsa_m2 : (56,) float
        Partition PCSA; the element PCSA is partition PCSA / elements in partition
        (TLEM convention, docs/contract.md §3), see :attr:`element_pcsa_m2`.
    via_points : list of list of (segment code, (3,) point in m)
        Per partition, in path order (origin → vias → insertion).
    """

    element_names: list
    partition_of_element: np.ndarray
    muscle_of_element: np.ndarray
    origin_m: np.ndarray
    insertion_m: np.ndarray
    origin_segment: np.ndarray
    insertion_segment: np.ndarray
    insertion_segment_raw: np.ndarray
    partition_names: list
    muscle_names: list
    muscle_of_partition: np.ndarray
    elements_per_partition: np.ndarray
    fibre_length_m: np.ndarray
    sarcomere_length_m: np.ndarray
    pennation_rad: np.ndarray
    muscle_pcsa_m2: np.ndarray
    tendon_pcsa_m2: np.ndarray
    via_points: list

    @property
    def n_elements(self) -> int:
        return len(self.element_names)

    @property
    def element_pcsa_m2(self) -> np.ndarray:
        """(161,) PCSA of each element (m²): partition PCSA / elements in partition."""
        p = self.partition_of_element
        return self.muscle_pcsa_m2[p] / self.elements_per_partition[p]

    def max_force_n(self, specific_tension_n_per_cm2: float = 30.0) -> np.ndarray:
        """(161,) maximal element force UB = σ·PCSA (N), σ in N/cm² (Table 5-4)."""
        if not specific_tension_n_per_cm2 > 0:
            raise ValueError(f"specific tension must be > 0 N/cm², got {specific_tension_n_per_cm2}")
        return specific_tension_n_per_cm2 * 1e4 * self.element_pcsa_m2


def data_path(name: str, directory: str | Path | None = None) -> Path:
    """Path of a data file: from ``directory`` if given, else from the installed package."""
    if directory is not None:
        return Path(directory) / name
    return Path(str(resources.files("hkf.models") / name))


def read_table(name: str, directory: str | Path | None = None) -> list[dict]:
    """Rows of a CSV data file as dicts, with ``_row`` = its 1-based line number."""
    path = data_path(name, directory)
    if not path.is_file():
        raise ModelDataError(f"{path}: model data file not found")
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    for i, row in enumerate(rows):
        row["_row"] = i + 2  # line 1 is the header
        row["_file"] = str(path)
    return rows


def _where(row: dict) -> str:
    return f"{row['_file']}, line {row['_row']}"


def number(row: dict, column: str, lo: float | None = None, hi: float | None = None) -> float:
    """A finite float from ``row[column]``, optionally within [lo, hi] (thesis units)."""
    text = row.get(column)
    if text is None:
        raise ModelDataError(f"{_where(row)}: missing column '{column}'")
    try:
        value = float(text)
    except ValueError:
        raise ModelDataError(f"{_where(row)}: column '{column}' is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise ModelDataError(f"{_where(row)}: column '{column}' is not finite: {text!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ModelDataError(
            f"{_where(row)}: column '{column}' = {value} is outside [{lo}, {hi}]; "
            "check the unit (the file is in cm, cm², µm, degrees)"
        )
    return value


def point_cm(row: dict, prefix: str) -> np.ndarray:
    """A 3-D point from columns ``{prefix}x_cm``, ``y_cm``, ``z_cm``, returned in m."""
    cols = [f"{prefix}{a}_cm" for a in "xyz"]
    return CM * np.array([number(row, c, -_COORD_LIMIT_CM, _COORD_LIMIT_CM) for c in cols])


def segment_code(row: dict, column: str) -> int:
    text = row.get(column, "")
    try:
        code = int(text)
    except ValueError:
        code = -1
    if code not in SEGMENT_CODES:
        raise ModelDataError(
            f"{_where(row)}: column '{column}' = {text!r} is not a segment code "
            f"({', '.join(f'{k} {v}' for k, v in SEGMENT_CODES.items())})"
        )
    return code


def load_muscle_set(directory: str | Path | None = None) -> MuscleSet:
    """Load and validate the 161-element muscle set (docs/contract.md §3).

    Parameters
    ----------
    directory : path, optional
        Folder holding ``muscle_partitions.csv``, ``muscle_elements.csv`` and
        ``via_points.csv``; default: the files shipped with hkf.

    Raises
    ------
    ModelDataError
        Wrong counts, unknown segment codes, missing or non-finite numbers, or
        values outside plausible ranges (unit mistakes), naming file and row.
    """
    prow = read_table("muscle_partitions.csv", directory)
    erow = read_table("muscle_elements.csv", directory)
    vrow = read_table("via_points.csv", directory)

    partition_names, muscle_names, muscle_of_partition = [], [], []
    declared_counts, params = [], {k: [] for k in _RANGES}
    for i, row in enumerate(prow):
        if int(number(row, "partition_id")) != i + 1:
            raise ModelDataError(f"{_where(row)}: partition_id must be {i + 1} (rows in order)")
        partition_names.append(row["partition"].strip())
        muscle = row["muscle"].strip()
        if muscle not in muscle_names:
            muscle_names.append(muscle)
        muscle_of_partition.append(muscle_names.index(muscle))
        declared_counts.append(int(number(row, "n_elements", 1, 20)))
        for key, (lo, hi) in _RANGES.items():
            params[key].append(number(row, key, lo, hi))
    if len(partition_names) != N_PARTITIONS:
        raise ModelDataError(f"{prow[0]['_file']}: {len(partition_names)} partitions, expected {N_PARTITIONS}")
    if len(muscle_names) != N_MUSCLES:
        raise ModelDataError(f"{prow[0]['_file']}: {len(muscle_names)} muscles, expected {N_MUSCLES}")

    names, part_idx, origins, insertions = [], [], [], []
    oseg, iseg, iseg_raw = [], [], []
    for row in erow:
        pid = int(number(row, "partition_id", 1, N_PARTITIONS)) - 1
        k = int(number(row, "element", 1, 20))
        names.append(f"{partition_names[pid]} {k}")
        part_idx.append(pid)
        origins.append(point_cm(row, "origin_"))
        insertions.append(point_cm(row, "insertion_"))
        oseg.append(segment_code(row, "origin_segment"))
        iseg.append(segment_code(row, "insertion_segment"))
        iseg_raw.append(segment_code(row, "insertion_segment_raw"))
        if oseg[-1] == iseg[-1]:
            raise ModelDataError(f"{_where(row)}: origin and insertion on the same segment")
    if len(names) != N_ELEMENTS:
        raise ModelDataError(f"{erow[0]['_file']}: {len(names)} elements, expected {N_ELEMENTS}")
    part_idx = np.array(part_idx)
    counts = np.bincount(part_idx, minlength=N_PARTITIONS)
    for p, (n, declared) in enumerate(zip(counts, declared_counts)):
        if n != declared:
            raise ModelDataError(
                f"{prow[p]['_file']}, line {prow[p]['_row']}: partition '{partition_names[p]}' "
                f"declares {declared} elements but muscle_elements.csv has {n}"
            )

    via_points = [[] for _ in range(N_PARTITIONS)]
    for row in vrow:
        pid = int(number(row, "partition_id", 1, N_PARTITIONS)) - 1
        order = int(number(row, "order", 1, 50))
        if order != len(via_points[pid]) + 1:
            raise ModelDataError(f"{_where(row)}: via point order {order} out of sequence for partition {pid + 1}")
        via_points[pid].append((segment_code(row, "segment"), point_cm(row, "")))

    return MuscleSet(
        element_names=names,
        partition_of_element=part_idx,
        muscle_of_element=np.array(muscle_of_partition)[part_idx],
        origin_m=np.array(origins),
        insertion_m=np.array(insertions),
        origin_segment=np.array(oseg),
        insertion_segment=np.array(iseg),
        insertion_segment_raw=np.array(iseg_raw),
        partition_names=partition_names,
        muscle_names=muscle_names,
        muscle_of_partition=np.array(muscle_of_partition),
        elements_per_partition=counts,
        fibre_length_m=CM * np.array(params["fibre_length_cm"]),
        sarcomere_length_m=1e-6 * np.array(params["sarcomere_length_um"]),
        pennation_rad=np.radians(params["pennation_deg"]),
        muscle_pcsa_m2=1e-4 * np.array(params["muscle_pcsa_cm2"]),
        tendon_pcsa_m2=1e-4 * np.array(params["tendon_pcsa_cm2"]),
        via_points=via_points,
    )


REQUIRED_LANDMARKS = (
    "hip_joint_centre", "right_asis", "left_asis", "right_psis", "left_psis", "greater_trochanter",
    "lateral_epicondyle", "medial_epicondyle", "knee_joint_centre", "wrap_sphere_centre", "trochlear_groove", "distal_patella",
    "tibial_tuberosity", "lateral_malleolus", "medial_malleolus", "ankle_joint_centre",
    "heel", "toe", "first_metatarsal_head", "fifth_metatarsal_head",
)


def load_landmarks(directory: str | Path | None = None) -> dict[str, tuple[int, np.ndarray]]:
    """Source landmarks: name → (segment code, (3,) point in the cadaver frame, m)."""
    out = {}
    for row in read_table("landmarks.csv", directory):
        name = row["landmark"].strip()
        if name in out:
            raise ModelDataError(f"{_where(row)}: landmark '{name}' listed twice")
        out[name] = (segment_code(row, "segment"), point_cm(row, ""))
    missing = [n for n in REQUIRED_LANDMARKS if n not in out]
    if missing:
        raise ModelDataError(f"{data_path('landmarks.csv', directory)}: missing landmarks {missing}")
    return out


@dataclass(frozen=True)
class PatellaTable:
    """Patella kinematics versus knee flexion (docs/contract.md §8, thesis §5.2.3).

    Attributes
    ----------
    knee_flexion_rad : (n,) increasing knee flexion angles, the first 0.
    tendon_angle_rad : (n,) patellar tendon angle from the tibial y axis in the
        tibia's sagittal plane, + = tilted posteriorly going up; NaN in the first
        row, where the distal pole is the ``distal_patella`` landmark.
    tilt_rad : (n,) patella rotation about the tibia z axis (0 in the first row).
    """

    knee_flexion_rad: np.ndarray
    tendon_angle_rad: np.ndarray
    tilt_rad: np.ndarray


def load_patella_table(directory: str | Path | None = None) -> PatellaTable:
    rows = read_table("patella.csv", directory)
    angle = np.radians([number(r, "knee_flexion_deg", -10, 180) for r in rows])
    if len(rows) < 3 or angle[0] != 0.0 or np.any(np.diff(angle) <= 0):
        raise ModelDataError(f"{rows[0]['_file']}: need ≥ 3 rows with increasing knee_flexion_deg starting at 0")
    if rows[0]["patellar_tendon_angle_deg"].strip():
        raise ModelDataError(f"{_where(rows[0])}: the 0° tendon angle follows from the distal_patella landmark; leave it empty")
    tendon = [np.nan] + [np.radians(number(r, "patellar_tendon_angle_deg", -45, 45)) for r in rows[1:]]
    tilt = np.radians([number(r, "patella_tilt_deg", -90, 90) for r in rows])
    if tilt[0] != 0.0:
        raise ModelDataError(f"{_where(rows[0])}: the 0° row is the reference, its tilt must be 0")
    return PatellaTable(knee_flexion_rad=angle, tendon_angle_rad=np.array(tendon), tilt_rad=tilt)


@dataclass(frozen=True)
class DeLevaSegment:
    """de Leva (1996) Table 4 parameters of one segment for one sex."""

    mass_fraction: float
    com_fraction: float  # from the proximal (first) endpoint
    r_sagittal: float  # radii of gyration / segment length
    r_transverse: float
    r_longitudinal: float
    length_m: float  # mean segment length of de Leva's sample
    stature_m: float


def load_de_leva(directory: str | Path | None = None) -> dict[tuple[str, str], DeLevaSegment]:
    """(sex, segment) → :class:`DeLevaSegment`; segments pelvis, thigh, shank, foot."""
    out = {}
    for r in read_table("de_leva_1996.csv", directory):
        out[(r["sex"].strip(), r["segment"].strip())] = DeLevaSegment(
            mass_fraction=number(r, "mass_fraction", 0, 0.5),
            com_fraction=number(r, "com_fraction", 0, 1),
            r_sagittal=number(r, "r_sagittal", 0, 1),
            r_transverse=number(r, "r_transverse", 0, 1),
            r_longitudinal=number(r, "r_longitudinal", 0, 1),
            length_m=1e-3 * number(r, "length_mm", 50, 1000),
            stature_m=1e-3 * number(r, "stature_mm", 1000, 2500),
        )
    return out


@dataclass(frozen=True)
class WrapCylinderSource:
    """One wrapping cylinder of ``wrap_surfaces.csv`` (docs/contract.md §8), placed from source landmarks.

    Attributes
    ----------
    name : surface name.
    segment : segment code of the body that carries it (4 femur, ...; not the patella).
    centre_landmark : landmark on the cylinder axis, on ``segment``.
    axis_from, axis_to : landmarks on ``segment`` whose difference is the axis direction.
    radius_m : donor radius (m); scaled with the segment when the model is built.
    sense : +1 or −1, the rotational sense (right hand about ``axis_from`` →
        ``axis_to``) in which a path goes round the cylinder from origin to
        insertion: the constrained side.
    muscles : element-name prefixes of the elements that wrap this cylinder on
        one segment: the one that crosses the knee (femur cylinder) or leaves
        the pelvis (pelvis cylinder), see ``hkf.paths.muscle_paths``.
    replaces_vias : () or (partition name, first, last): Appendix A via points
        first..last (1-based, path order) of that partition that the surface
        replaces (they sample the same course at the cadaver's pose); the
        partition's elements must be among ``muscles``.
    """

    name: str
    segment: int
    centre_landmark: str
    axis_from: str
    axis_to: str
    radius_m: float
    sense: int
    muscles: tuple
    replaces_vias: tuple = ()


def load_wrap_surfaces(directory: str | Path | None = None) -> list[WrapCylinderSource]:
    """Wrapping cylinders of ``wrap_surfaces.csv``, checked against ``landmarks.csv``."""
    landmarks = load_landmarks(directory)
    out, claimed = [], {}
    for row in read_table("wrap_surfaces.csv", directory):
        name = row["surface"].strip()
        segment = segment_code(row, "segment")
        if segment == 3:
            raise ModelDataError(f"{_where(row)}: a wrap surface must be on a rigid body, not the patella")
        names = {c: row[c].strip() for c in ("centre_landmark", "axis_from", "axis_to")}
        for column, lm in names.items():
            if lm not in landmarks:
                raise ModelDataError(f"{_where(row)}: {column} '{lm}' is not in landmarks.csv")
            if landmarks[lm][0] != segment:
                raise ModelDataError(f"{_where(row)}: {column} '{lm}' is not on segment {segment}")
        if np.linalg.norm(landmarks[names["axis_to"]][1] - landmarks[names["axis_from"]][1]) < 1e-3:
            raise ModelDataError(f"{_where(row)}: axis_from and axis_to are less than 1 mm apart")
        sense = number(row, "sense")
        if sense not in (-1.0, 1.0):
            raise ModelDataError(f"{_where(row)}: column 'sense' must be +1 or -1, got {row['sense']!r}")
        muscles = tuple(m.strip() for m in row["muscles"].split(";") if m.strip())
        if not muscles:
            raise ModelDataError(f"{_where(row)}: no muscles listed")
        for m in muscles:
            if m in claimed:
                raise ModelDataError(f"{_where(row)}: '{m}' already wraps surface '{claimed[m]}'")
            claimed[m] = name
        out.append(WrapCylinderSource(
            name=name, segment=segment, radius_m=CM * number(row, "radius_cm", 0.5, 10.0), sense=int(sense),
            muscles=muscles, replaces_vias=_replaced_vias(row, muscles, directory), **names,
        ))
    return out


def _replaced_vias(row: dict, muscles: tuple, directory) -> tuple:
    """Column ``replaces_vias`` = '' or 'PARTITION:FIRST-LAST' (1-based via points), checked against the muscle set."""
    text = row.get("replaces_vias", "").strip()
    if not text:
        return ()
    try:
        partition, rng = text.rsplit(":", 1)
        first, last = (int(v) for v in rng.split("-"))
    except ValueError:
        raise ModelDataError(f"{_where(row)}: replaces_vias {text!r} is not 'PARTITION:FIRST-LAST'") from None
    ms = load_muscle_set(directory)
    if partition not in ms.partition_names:
        raise ModelDataError(f"{_where(row)}: replaces_vias names no partition: {partition!r}")
    n = len(ms.via_points[ms.partition_names.index(partition)])
    if not 1 <= first <= last <= n:
        raise ModelDataError(f"{_where(row)}: replaces_vias {first}-{last} outside the {n} via points of {partition!r}")
    if not partition.startswith(muscles):
        raise ModelDataError(f"{_where(row)}: replaces_vias partition {partition!r} does not wrap this surface")
    return (partition, first, last)


@dataclass(frozen=True)
class DonorModel:
    """The generic source model that :func:`hkf.urdf_gen.build.build_model_spec` scales to a subject.

    Points are in the cadaver frame (m); ``segment_names`` maps the files'
    segment codes to body names (:data:`SEGMENT_CODES`).
    """

    muscles: MuscleSet
    landmarks: dict  # name → (segment code, (3,) m)
    patella: PatellaTable
    wrap_surfaces: list  # WrapCylinderSource
    de_leva: dict  # (sex, segment) → DeLevaSegment
    segment_names: dict


def load_donor_model(directory: str | Path | None = None) -> DonorModel:
    """Every table of the donor model, from ``directory`` or the installed ``hkf.models``."""
    return DonorModel(
        muscles=load_muscle_set(directory),
        landmarks=load_landmarks(directory),
        patella=load_patella_table(directory),
        wrap_surfaces=load_wrap_surfaces(directory),
        de_leva=load_de_leva(directory),
        segment_names=dict(SEGMENT_CODES),
    )
