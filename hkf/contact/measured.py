"""Measured contact (thesis §5.2.4): pressure-sensor contact per frame or per knee angle, resampled onto a trial.

:class:`MeasuredContact` (lab or thigh frame; N, m), read from a CSV with
labelled units (:func:`read_measured_contact`), averaged in 0.25° knee-angle
bins (:func:`angle_bins`) and resampled onto a trial's frames with descent
values reused in ascent (:func:`resample_contact`) as a :class:`ThighContact`.
"""

from __future__ import annotations

import csv
import logging
from dataclasses import dataclass

import numpy as np

from hkf.errors import HkfError
from hkf.io import read_csv, split_unit_label

from .thigh_contact import REGIONS, ThighContact, femur_pose, knee_flexion_rad, unit_vectors

log = logging.getLogger(__name__)

#: Frames a measured contact may be expressed in.
FRAMES = ("lab", "thigh")

#: Knee-angle bin of angle-indexed contact data (thesis §5.2.4), degrees.
BIN_DEG = 0.25


@dataclass
class MeasuredContact:
    """Measured intersegmental contact of one region (thesis §5.2.4, docs/contract.md §7).

    Exactly one of ``time_s`` (frame-indexed data, synchronised with the
    trial's time) and ``knee_flexion_rad`` (angle-indexed data, e.g. a sensor
    trial recorded against the knee angle) is given. Samples are in recording
    order: for angle-indexed data the samples after maximal flexion are the
    ascent, which :func:`angle_bins` drops (the descent is reused, §5.2.4).

    Parameters
    ----------
    region : "thigh_calf" or "heel_gluteal".
    force_n : (N,) resultant normal force magnitude, N, ≥ 0.
    centre_m : (N, 3) centre of force (CoF), m, in ``frame``: lab coordinates,
        or thigh (femur body) coordinates with origin at the HJC.
    normal : (N, 3) unit outward normal of the thigh surface at the CoF,
        pointing from the thigh toward the calf/heel, in ``frame``. The force on
        the tibia/foot is ``+force_n · normal``, the force on the femur
        ``−force_n · normal``.
    frame : "lab" (moved into the thigh frame with the thigh pose of the trial)
        or "thigh" (already in the femur body frame; angle-indexed data must be
        in this frame, since they carry no pose).
    time_s : (N,) sample times, s, strictly increasing; or None.
    knee_flexion_rad : (N,) knee flexion angle of each sample, rad; or None.
    source : free text naming the dataset (sensor, protocol, file).
    """

    region: str
    force_n: np.ndarray
    centre_m: np.ndarray
    normal: np.ndarray
    frame: str = "thigh"
    time_s: np.ndarray | None = None
    knee_flexion_rad: np.ndarray | None = None
    source: str = ""

    def __post_init__(self):
        name = f"measured contact '{self.source or self.region}'"
        if self.region not in REGIONS:
            raise ValueError(f"{name}: region '{self.region}' unknown; valid: {', '.join(REGIONS)}")
        if self.frame not in FRAMES:
            raise ValueError(f"{name}: frame '{self.frame}' unknown; valid: {', '.join(FRAMES)}")
        self.force_n = np.asarray(self.force_n, float)
        if self.force_n.ndim != 1:
            raise ValueError(f"{name}: force_n must have shape (N,), got {self.force_n.shape}")
        n = len(self.force_n)
        if n == 0:
            raise ValueError(f"{name}: no samples")
        self.centre_m = np.asarray(self.centre_m, float)
        self.normal = np.asarray(self.normal, float)
        for what, x in (("centre_m", self.centre_m), ("normal", self.normal)):
            if x.shape != (n, 3):
                raise ValueError(f"{name}: {what} must have shape ({n}, 3), got {x.shape}")
        for what, x in (("force_n", self.force_n), ("centre_m", self.centre_m), ("normal", self.normal)):
            bad = np.flatnonzero(~np.isfinite(x.reshape(n, -1)).all(axis=1))
            if bad.size:
                raise ValueError(f"{name}: non-finite {what} in samples {bad[:10].tolist()}")
        negative = np.flatnonzero(self.force_n < 0)
        if negative.size:
            raise ValueError(f"{name}: negative force_n in samples {negative[:10].tolist()}; contact only pushes")
        length = np.linalg.norm(self.normal, axis=1)
        bad = np.flatnonzero(np.abs(length - 1.0) > 1e-3)
        if bad.size:
            raise ValueError(f"{name}: normal is not a unit vector in samples {bad[:10].tolist()}")
        self.normal = self.normal / length[:, None]
        if (self.time_s is None) == (self.knee_flexion_rad is None):
            raise ValueError(f"{name}: give exactly one of time_s (frame-indexed) and knee_flexion_rad (angle-indexed)")
        index = self.time_s if self.time_s is not None else self.knee_flexion_rad
        index = np.asarray(index, float)
        if index.shape != (n,) or not np.all(np.isfinite(index)):
            raise ValueError(f"{name}: time_s/knee_flexion_rad must be finite with shape ({n},), got {index.shape}")
        if self.time_s is not None:
            self.time_s = index
            if np.any(np.diff(index) <= 0):
                raise ValueError(f"{name}: time_s must be strictly increasing")
        else:
            self.knee_flexion_rad = index
            if self.frame != "thigh":
                raise ValueError(f"{name}: angle-indexed contact must be in the thigh frame (it carries no pose)")

    @property
    def n_samples(self) -> int:
        return len(self.force_n)

    @property
    def angle_indexed(self) -> bool:
        return self.knee_flexion_rad is not None

    @property
    def shank_body(self) -> str:
        """Body the thigh pushes: "tibia" (thigh–calf) or "foot" (heel–gluteal)."""
        return REGIONS[self.region]


#: Index columns of a measured-contact CSV and the units their label may state ("": unlabelled,
#: allowed for time only, which is then in s as everywhere in ``hkf.io.read_csv``).
CSV_INDEX_UNITS = {"time": ("s", "ms", ""), "knee_flexion": ("deg", "rad")}
#: SI unit each data column of a measured-contact CSV must have after conversion.
CSV_COLUMN_UNITS = {"force": ("N",), **{f"cof_{c}": ("m",) for c in "xyz"}, **{f"normal_{c}": ("1", "") for c in "xyz"}}


def read_measured_contact(path, *, region: str, index: str = "time", frame: str = "thigh") -> MeasuredContact:
    """One region's measured contact from a CSV with labelled units (``hkf.io.read_csv``).

    Columns: the index — ``time [s]`` (frame-indexed) or ``knee_flexion [deg]`` (or ``[rad]``;
    angle-indexed) — then ``force [N]``, ``cof_x/y/z [m]`` (or mm, cm) and ``normal_x/y/z [1]``,
    in ``frame`` ("thigh": the femur body frame, origin at the HJC; "lab": Y up).

    The index column must state its unit (an unlabelled angle is never taken as radians).
    Knee angles must lie in 0–180° and be recorded in order: rising to maximal flexion (the
    descent) and, optionally, falling after it (the ascent, which :func:`angle_bins` replaces by
    the descent), each to within half a bin (:data:`BIN_DEG`/2) of sensor noise.

    Raises
    ------
    HkfError
        Naming the file and column (or rows).
    """
    if index not in CSV_INDEX_UNITS:
        raise HkfError(f"{path}: index = {index!r}; valid: {', '.join(map(repr, CSV_INDEX_UNITS))}")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            header = [split_unit_label(label) for label in next(csv.reader(fh), [])]
    except UnicodeDecodeError:
        header = []  # read_csv below refuses the file, naming the line
    units = dict(header)
    if index in units and units[index] not in CSV_INDEX_UNITS[index]:
        stated = f"[{units[index]}]" if units[index] else "no unit"
        raise HkfError(f"{path}: column '{index}' has {stated}; label it '{index} [{CSV_INDEX_UNITS[index][0]}]' "
                       f"(units: {', '.join(CSV_INDEX_UNITS[index])}; an unlabelled angle is not taken as radians)")
    series = read_csv(path, time_column=index)  # labelled units, converted to SI (deg → rad, mm → m)
    for column, allowed in CSV_COLUMN_UNITS.items():
        if column not in series.labels:
            raise HkfError(f"{path}: no column '{column}' (needed: {index}, {', '.join(CSV_COLUMN_UNITS)})")
        unit = series.units[series.labels.index(column)]
        if unit not in allowed:
            raise HkfError(f"{path}: column '{column}' is in [{unit}]; expected {' or '.join(allowed)} (SI)")
    knee = None
    if index == "knee_flexion":
        knee = series.time_s
        deg = np.degrees(knee)
        outside = np.flatnonzero((deg < 0) | (deg > 180))
        if outside.size:
            raise HkfError(f"{path}: column 'knee_flexion' is outside 0–180° in rows {(outside + 2)[:10].tolist()} "
                           f"(e.g. {deg[outside[0]]:.2f}°)")
        top = int(np.argmax(deg))
        step = np.diff(deg)
        back = np.flatnonzero(np.r_[step[:top] < -BIN_DEG / 2, step[top:] > BIN_DEG / 2])
        if back.size:
            raise HkfError(f"{path}: column 'knee_flexion' is not in recording order (rising to its maximum "
                           f"{deg[top]:.2f}° in row {top + 2}, then falling): rows {(back + 3)[:10].tolist()} "
                           "go the other way; sort the samples as they were recorded")
    force = series.column("force")
    centre = np.column_stack([series.column(f"cof_{c}") for c in "xyz"])
    normal = np.column_stack([series.column(f"normal_{c}") for c in "xyz"])
    try:
        return MeasuredContact(region=region, force_n=force, centre_m=centre, normal=normal, frame=frame,
                               time_s=None if knee is not None else series.time_s, knee_flexion_rad=knee,
                               source=str(path))
    except HkfError:
        raise
    except ValueError as exc:
        raise HkfError(str(exc)) from None


def angle_bins(contact: MeasuredContact, bin_deg: float = BIN_DEG) -> MeasuredContact:
    """Angle-indexed contact rounded to ``bin_deg`` of knee flexion and averaged per bin (§5.2.4).

    Only the descent is kept: samples (in recording order) after the last one in
    the bin of maximal flexion belong to the ascent and are dropped, because the
    thesis reuses the descent values during ascent (sensor drift, §5.2.4).
    Force and centre are averaged per bin; the normal is the normalised mean.

    Returns
    -------
    MeasuredContact, angle-indexed, thigh frame, one sample per occupied bin in
    increasing knee flexion.
    """
    if not contact.angle_indexed:
        raise ValueError(f"{contact.source or contact.region}: angle_bins needs angle-indexed contact (knee_flexion_rad)")
    if not bin_deg > 0:
        raise ValueError(f"bin_deg must be > 0, got {bin_deg}")
    bins = np.round(np.degrees(contact.knee_flexion_rad) / bin_deg) * bin_deg
    last = int(np.flatnonzero(bins == bins.max())[-1])
    if last < contact.n_samples - 1:
        log.info("%s: %d samples after maximal flexion (ascent) dropped; descent values are reused in ascent",
                 contact.source or contact.region, contact.n_samples - 1 - last)
    bins = bins[: last + 1]
    angles, index = np.unique(bins, return_inverse=True)
    count = np.bincount(index)

    def mean(x):
        return np.stack([np.bincount(index, weights=x[: last + 1, k]) for k in range(x.shape[1])], axis=1) / count[:, None]

    force = np.bincount(index, weights=contact.force_n[: last + 1]) / count
    normal = mean(contact.normal)
    length = np.linalg.norm(normal, axis=1)
    if np.any(length < 1e-6):
        raise ValueError(f"{contact.source or contact.region}: normals cancel within a {bin_deg}° bin")
    return MeasuredContact(
        region=contact.region,
        force_n=force,
        centre_m=mean(contact.centre_m),
        normal=normal / length[:, None],
        frame="thigh",
        knee_flexion_rad=np.radians(angles),
        source=f"{contact.source or contact.region} ({bin_deg}° bins)",
    )


def _lookup(table: MeasuredContact, knee_rad: np.ndarray, max_extrapolation_deg: float, zero_force_n: float):
    """Binned contact interpolated linearly in knee angle; (force, centre, normal)."""
    grid = np.degrees(table.knee_flexion_rad)
    x = np.degrees(knee_rad)
    lo, hi = grid[0], grid[-1]
    if x.max() > hi + max_extrapolation_deg:
        raise ValueError(
            f"contact data '{table.source}' cover knee flexion {lo:.2f}° to {hi:.2f}°, but the trial reaches "
            f"{x.max():.2f}° ({max_extrapolation_deg}° of extrapolation allowed): the contact data never reach the "
            "trial's flexion range; record contact up to the trial's maximal flexion or use the normative model"
        )
    below = x < lo
    if below.any() and table.force_n[0] > zero_force_n:
        raise ValueError(
            f"contact data '{table.source}' start at {lo:.2f}° with {table.force_n[0]:.1f} N, but the trial goes down "
            f"to {x.min():.2f}°, where the contact force is unknown"
        )
    force = np.where(below, 0.0, np.interp(x, grid, table.force_n))
    centre = np.stack([np.interp(x, grid, table.centre_m[:, k]) for k in range(3)], axis=1)
    normal = unit_vectors(np.stack([np.interp(x, grid, table.normal[:, k]) for k in range(3)], axis=1))
    return force, centre, normal


def resample_contact(
    contact: MeasuredContact,
    model,
    q,
    *,
    time_s=None,
    ascent=None,
    bin_deg: float = BIN_DEG,
    max_extrapolation_deg: float = 1.0,
    zero_force_n: float = 1.0,
) -> ThighContact:
    """Measured contact on a trial's frames, in the thigh frame (thesis §5.2.4, docs/contract.md §7).

    Angle-indexed data are binned (:func:`angle_bins`: 0.25°, averaged, descent
    only) and interpolated linearly at the trial's knee flexion, so the ascent
    gets the descent values by construction. Frame-indexed data are interpolated
    linearly at the trial's ``time_s``; lab-frame data are then moved into the
    thigh frame with the trial's femur pose; in the frames flagged by
    ``ascent`` the values are replaced by the binned values of the frames
    before the ascent at the same knee angle.

    Parameters
    ----------
    contact : the measurement.
    model : :class:`~hkf.model.HkfModel` of the subject.
    q : (N, 20) trial configurations.
    time_s : (N,) trial sample times, s; required for frame-indexed contact.
    ascent : optional (N,) bool mask of the trial's ascent frames (e.g.
        ``hkf.movements.detect_phases(...).mask("ascent")``).
    bin_deg : knee-angle bin, degrees.
    max_extrapolation_deg : how far (degrees) the trial may flex beyond the
        largest angle of the contact data, the last bin being held; beyond it a
        ``ValueError`` says the data never reach the trial's flexion range.
    zero_force_n : below the smallest angle of the data the force is 0 if the
        first bin's force is at most this (contact had not begun), otherwise
        a ``ValueError``.

    Returns
    -------
    ThighContact on the trial's N frames.
    """
    q = np.atleast_2d(np.asarray(q, float))
    knee = knee_flexion_rad(model, q)
    name = contact.source or contact.region
    if contact.angle_indexed:
        table = angle_bins(contact, bin_deg)
        force, centre, normal = _lookup(table, knee, max_extrapolation_deg, zero_force_n)
        return ThighContact(contact.region, force, centre, normal, source=table.source)

    if time_s is None:
        raise ValueError(f"{name}: frame-indexed contact needs the trial's time_s")
    time_s = np.asarray(time_s, float)
    if time_s.shape != (len(q),):
        raise ValueError(f"{name}: time_s must have shape ({len(q)},), got {time_s.shape}")
    t = contact.time_s
    tolerance = 0.5 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    if time_s.min() < t[0] - tolerance or time_s.max() > t[-1] + tolerance:
        raise ValueError(
            f"{name}: contact recorded over {t[0]:.3f}-{t[-1]:.3f} s, the trial spans {time_s.min():.3f}-{time_s.max():.3f} s"
        )
    force = np.interp(time_s, t, contact.force_n)
    centre = np.stack([np.interp(time_s, t, contact.centre_m[:, k]) for k in range(3)], axis=1)
    normal = unit_vectors(np.stack([np.interp(time_s, t, contact.normal[:, k]) for k in range(3)], axis=1))
    if contact.frame == "lab":
        rotation, translation = femur_pose(model, q)
        centre = np.einsum("nji,nj->ni", rotation, centre - translation)
        normal = np.einsum("nji,nj->ni", rotation, normal)
    source = f"{name} (per frame)"
    if ascent is not None:
        ascent = np.asarray(ascent, bool)
        if ascent.shape != (len(q),):
            raise ValueError(f"{name}: ascent mask must have shape ({len(q)},), got {ascent.shape}")
        if ascent.any():
            before = np.arange(len(q)) < np.flatnonzero(ascent)[0]
            if not before.any():
                raise ValueError(f"{name}: the trial starts in its ascent; no descent values to reuse")
            descent = MeasuredContact(contact.region, force[before], centre[before], normal[before], frame="thigh",
                                      knee_flexion_rad=knee[before], source=f"{name} descent")
            table = angle_bins(descent, bin_deg)
            force, centre, normal = force.copy(), centre.copy(), normal.copy()
            force[ascent], centre[ascent], normal[ascent] = _lookup(
                table, knee[ascent], max_extrapolation_deg, zero_force_n)
            source += ", descent values in ascent"
    return ThighContact(contact.region, force, centre, normal, source=source)
