"""Lab trials described in TOML: files → model kinematics and external wrenches.

A trial file (paths relative to it)::

    name = "subject01_walk1"

    [subject]                    # a subject TOML, or the fields inline
    file = "subject01.toml"      # sex, height_m, mass_kg, [anthropometrics] ...
    geometry_from_static = true  # default: thigh, shank, pelvis width and hip centre from
                                 # the static calibration (Calibration.subject), so the
                                 # model's joints sit at the measured centres; false keeps
                                 # the subject's own (or de Leva's) proportions

    [markers]
    static = "subject01_static.trc"   # TRC, or C3D (markers only; up_axis applies)
    dynamic = "subject01_walk1.trc"
    markerset = "gait2354"       # shipped name or a TOML path
    up_axis = "y"                # vertical axis of the files; converted to Y up
    prefix = "Subject01:"        # optional: removed from the labels (Vicon C3D)
    hip = "harrington2007"       # or "bell1990", { functional = "hip_star_arc.trc" } (SCoRE),
                                 # or { osim = "subject01_scaled.osim" } (the hip centre of
                                 # an OpenSim model scaled to the static trial)
    knee = "epicondyles"         # or { functional = "knee_flexion.trc" } (SCoRE, moved along
                                 # its flexion axis to the epicondyle midpoint)

    [[force_plates]]             # OpenSim .mot or CSV columns, or a C3D platform
    file = "subject01_walk1_grf.mot"
    force = ["ground_force_vx", "ground_force_vy", "ground_force_vz"]
    cop = ["ground_force_px", "ground_force_py", "ground_force_pz"]
    moment = ["ground_torque_x", "ground_torque_y", "ground_torque_z"]
    reaction = true              # columns are the reaction on the subject (OpenSim);
                                 # false: the load on the plate (C3D), negated here
    body = "foot"                # "foot", "tibia" or "auto" (CoP distance)
    threshold_n = 20.0

    [contact]
    source = "none"              # "none", "normative" or "measured"
    posture = "FS"               # normative: HS FS DK PK DUK PUK
    dataset = "thigh_sensor"     # normative: or "sheet" (Table 5-3 factor)

    [[contact.measured]]         # measured: one CSV per region, labelled units
    file = "tc.csv"              # columns: time [s] (or knee_flexion [deg]),
    index = "time"               # force [N], cof_x/y/z [m], normal_x/y/z [1]
    region = "thigh_calf"        # or "heel_gluteal"
    frame = "thigh"              # "thigh" (femur frame) or "lab"

Force-plate signals are low-passed like the markers (2nd-order 6 Hz, zero lag,
SPEC §5) at their own rate, then linearly resampled at the marker times; their
time range must cover the marker trial.
"""

from __future__ import annotations

import logging
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .contact import MeasuredContact, check_posture, normative_contact, resample_contact
from .dynamics import ForcePlate
from .io import MarkerData, read_c3d, read_csv, read_mot, read_trc
from .kinematics import (
    Calibration, ModelKinematics, butterworth, calibrate, functional_joint_centre, load_markerset, model_kinematics,
    osim_hip_centre, segment_poses,
)
from .model import HkfModel, build_model
from .urdf_gen.subject import Subject

log = logging.getLogger(__name__)

CONTACT_SOURCES = ("none", "normative", "measured")


class TrialError(ValueError):
    """An invalid trial description; the message names the file and key."""


@dataclass
class TrialInputs:
    """A trial read from its files, ready for inverse dynamics.

    Attributes
    ----------
    name : trial name.
    model : subject-scaled model.
    kinematics : q, v, a (and segment poses) of the dynamic trial.
    plates : ground reactions on the subject (lab frame, at the marker times).
    contact : the ``[contact]`` table of the trial file (source, posture, ...).
    options : the ``[options]`` table.
    source : the trial file.
    """

    name: str
    model: HkfModel
    kinematics: ModelKinematics
    plates: list
    contact: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    source: str = ""


def _require(table: dict, key: str, where: str):
    if key not in table:
        raise TrialError(f"{where}: missing '{key}'")
    return table[key]


def _path(base: Path, value: str, where: str) -> Path:
    p = (base / value).resolve()
    if not p.is_file():
        raise TrialError(f"{where}: file not found: {p}")
    return p


def read_trial_file(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise TrialError(f"{path}: trial file not found")
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise TrialError(f"{path}: not valid TOML: {exc}") from None
    known = {"name", "subject", "markers", "force_plates", "contact", "options"}
    unknown = set(doc) - known
    if unknown:
        raise TrialError(f"{path}: unknown tables/keys {sorted(unknown)} (known: {sorted(known)})")
    contact = doc.get("contact", {"source": "none"})
    source = contact.get("source", "none")
    if source not in CONTACT_SOURCES:
        raise TrialError(f"{path}: [contact] source = {source!r}; valid: {CONTACT_SOURCES}")
    return doc


def _subject(doc: dict, base: Path, where: str, calibration: Calibration) -> Subject:
    table = dict(_require(doc, "subject", where))
    use_static = table.pop("geometry_from_static", None)
    if "file" in table:
        subject = Subject.from_toml(_path(base, table.pop("file"), f"{where} [subject] file"))
        if table:
            raise TrialError(f"{where}: [subject] has 'file' and also {sorted(table)}; put them in the file")
    else:
        try:
            subject = Subject(**table)
        except TypeError as exc:
            raise TrialError(f"{where}: [subject]: {exc}") from None
    if use_static is None:  # default: on, unless the subject is scaled by its own landmarks
        use_static = not subject.landmarks
        if not use_static:
            log.info("%s: subject scaled by its landmarks; the static calibration's geometry is not used", where)
    if not use_static:
        return subject
    try:
        return calibration.subject(subject)
    except ValueError as exc:
        raise TrialError(f"{where}: [subject] geometry_from_static: {exc}") from None


def _plate(table: dict, base: Path, where: str, time: np.ndarray, up_axis: str, cutoff: float) -> ForcePlate:
    file = _path(base, _require(table, "file", where), f"{where} file")
    if file.suffix.lower() == ".c3d":
        index = int(table.get("platform", 0))
        c3d = read_c3d(file, up_axis=up_axis)
        if not 0 <= index < len(c3d.platforms):
            raise TrialError(f"{where}: {file} has {len(c3d.platforms)} platforms, no index {index}")
        fp = c3d.platforms[index]
        t, force, cop, moment = fp.time, fp.force, fp.cop, fp.free_moment
        reaction = bool(table.get("reaction", False))
    else:
        series = read_mot(file)
        t = series.time
        cols = {}
        for key in ("force", "cop", "moment"):
            names = _require(table, key, where)
            if len(names) != 3:
                raise TrialError(f"{where}: '{key}' needs 3 column names, got {names}")
            cols[key] = np.column_stack([series.column(n) for n in names])
        force, cop, moment = cols["force"], cols["cop"], cols["moment"]
        reaction = bool(table.get("reaction", True))
    if t[0] > time[0] + 1e-6 or t[-1] < time[-1] - 1e-6:
        raise TrialError(
            f"{where}: {file.name} covers {t[0]:.3f}–{t[-1]:.3f} s, the marker trial {time[0]:.3f}–{time[-1]:.3f} s"
        )
    rate = 1.0 / float(np.median(np.diff(t)))
    marker_rate = 1.0 / float(np.median(np.diff(time)))
    if rate < marker_rate * (1 - 1e-6):
        raise TrialError(
            f"{where}: {file.name} is sampled at {rate:.4g} Hz, below the markers' {marker_rate:.4g} Hz; "
            "force plates must be sampled at least as fast as the markers (they are resampled at the marker times)"
        )
    sign = 1.0 if reaction else -1.0
    # CoP is meaningless while unloaded: filter force and moment, resample the CoP as is.
    force_f = butterworth(force, rate, cutoff)
    moment_f = butterworth(moment, rate, cutoff)
    resample = lambda x: np.column_stack([np.interp(time, t, x[:, i]) for i in range(x.shape[1])])
    body = table.get("body", "foot")
    return ForcePlate(
        sign * resample(force_f),
        resample(np.nan_to_num(cop)),
        sign * resample(moment_f),
        body=None if body == "auto" else body,
        threshold_n=float(table.get("threshold_n", 20.0)),
        name=f"{file.name}:{table.get('name', 'plate')}",
    )


def _markers(path: Path, markers: dict) -> MarkerData:
    """Markers of a TRC or C3D file (by suffix), in m, Y up, without the table's label ``prefix``."""
    up_axis = markers.get("up_axis", "y")
    data = read_c3d(path, up_axis=up_axis).markers if path.suffix.lower() == ".c3d" else read_trc(path, up_axis=up_axis)
    prefix = markers.get("prefix")
    if not prefix:
        return data
    if not any(lab.startswith(prefix) for lab in data.labels):
        log.info("%s: no marker label starts with the prefix %r; labels kept as they are", path, prefix)
    return data.without_prefix(prefix)


def _joint_centre(markers: dict, joint: str, static: MarkerData, markerset, base: Path, where: str, cutoff: float):
    """``hip`` / ``knee`` of ``[markers]``: a method name, or a table naming a functional trial
    (filtered at the trial's ``cutoff``, Hz) or an OpenSim model."""
    default = "harrington2007" if joint == "hip" else "epicondyles"
    spec = markers.get(joint, default)
    if isinstance(spec, str):
        return spec
    where = f"{where} [markers] {joint}"
    tables = {"functional": "a functional trial for SCoRE", "osim": "an OpenSim model scaled to the static trial"}
    if joint == "knee":
        tables.pop("osim")  # OpenSim knees translate with flexion: no fixed centre to take
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in tables:
        options = ", ".join(f'{{ {k} = "FILE" }} ({v})' for k, v in tables.items())
        raise TrialError(f"{where}: expected a method name or one of {options}; got {spec!r}")
    kind, file = next(iter(spec.items()))
    file = _path(base, file, f"{where} {kind}")
    if kind == "osim":
        return osim_hip_centre(file, static, markerset)
    return functional_joint_centre(_markers(file, markers), static, markerset, joint, cutoff=cutoff)


def load_trial(path: str | Path) -> TrialInputs:
    """Read a trial TOML and everything it names; errors name the file and key."""
    path = Path(path).resolve()
    doc = read_trial_file(path)
    base, where = path.parent, str(path)
    markers = _require(doc, "markers", where)
    up = markers.get("up_axis", "y")
    static = _markers(_path(base, _require(markers, "static", f"{where} [markers]"), f"{where} [markers] static"),
                      markers)
    dynamic = _markers(_path(base, _require(markers, "dynamic", f"{where} [markers]"), f"{where} [markers] dynamic"),
                       markers)
    if abs(static.rate - dynamic.rate) > 1e-6 * dynamic.rate:
        log.info("static %.6g Hz and dynamic %.6g Hz differ (only the static mean is used)", static.rate, dynamic.rate)
    markerset = load_markerset(markers.get("markerset", "gait2354"))
    options = doc.get("options", {})
    cutoff = float(options.get("cutoff_hz", 6.0))
    hip = _joint_centre(markers, "hip", static, markerset, base, where, cutoff)
    knee = _joint_centre(markers, "knee", static, markerset, base, where, cutoff)
    cal = calibrate(static, markerset, hip=hip, knee=knee)
    model = build_model(_subject(doc, base, where, cal))
    kin = model_kinematics(segment_poses(dynamic, cal, cutoff=cutoff), model)
    plates = [
        _plate(t, base, f"{where} [[force_plates]] #{i + 1}", kin.time, up, cutoff)
        for i, t in enumerate(doc.get("force_plates", []))
    ]
    return TrialInputs(doc.get("name", path.stem), model, kin, plates, doc.get("contact", {"source": "none"}),
                       options, str(path))


def _measured(table: dict, base: Path, where: str) -> MeasuredContact:
    file = _path(base, _require(table, "file", where), f"{where} file")
    index = table.get("index", "time")
    if index not in ("time", "knee_flexion"):
        raise TrialError(f"{where}: index = {index!r}; valid: 'time' or 'knee_flexion'")
    series = read_csv(file, time_column=index)  # labelled units, converted to SI (deg → rad)
    angle_indexed = index == "knee_flexion"
    force = series.column("force")
    centre = np.column_stack([series.column(f"cof_{c}") for c in "xyz"])
    normal = np.column_stack([series.column(f"normal_{c}") for c in "xyz"])
    return MeasuredContact(
        region=_require(table, "region", where), force_n=force, centre_m=centre, normal=normal,
        frame=table.get("frame", "thigh"),
        time_s=None if angle_indexed else series.time,
        knee_flexion_rad=series.time if angle_indexed else None,
        source=str(file),
    )


def trial_contact_pairs(trial: TrialInputs, ascent: np.ndarray | None = None) -> list:
    """Intersegmental pairs of the trial's ``[contact]`` source (empty for "none")."""
    c, where = trial.contact, f"{trial.source} [contact]"
    source = c.get("source", "none")
    q = trial.kinematics.q
    if source == "none":
        return []
    if source == "normative":
        try:
            posture = check_posture(_require(c, "posture", where))
        except ValueError as exc:
            raise TrialError(f"{where}: {exc}") from None
        return normative_contact(trial.model, posture, dataset=c.get("dataset", "thigh_sensor")).pairs(trial.model, q)
    entries = _require(c, "measured", where)
    base = Path(trial.source).parent
    pairs = []
    for i, entry in enumerate(entries):
        measured = _measured(entry, base, f"{where} measured #{i + 1}")
        try:
            resampled = resample_contact(measured, trial.model, q, time_s=trial.kinematics.time, ascent=ascent)
        except ValueError as exc:
            raise TrialError(f"{where} measured #{i + 1} ({measured.source}): {exc}") from None
        pairs.append(resampled.pair(trial.model, q))
    return pairs
