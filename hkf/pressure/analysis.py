"""Pressure frames to measured intersegmental contact: calibration, regions, onset, placement (docs/contract.md §7).

Steps 2–6 of :mod:`hkf.pressure` on :class:`~hkf.pressure.files.PressureFrames`
(Pa, m, s); sensor coordinates and the thigh frame as described there.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hkf.contact import REGIONS, MeasuredContact
from hkf.frames import Pose
from hkf.kinematics.clusters import rigid_fit

from .files import PressureFrames

log = logging.getLogger(__name__)


# ------------------------------------------------------------- calibration


@dataclass(frozen=True)
class PowerCalibration:
    """Power-law calibration of one sensor: P = scale · raw^exponent, P in kPa (Tekscan power method).

    Table 3-6 footnote (3005E, two-point power calibration): exponent 0.87–1.27
    and scaling factor 0.502–0.84 across sensors. With exponent ≈ 1 and scale
    ≈ 0.6 kPa the 8-bit maximum (255) maps to ≈ 154 kPa, the sensitivity range
    of Table 3-6, which is why the scale is read as kPa per count^exponent.

    Attributes
    ----------
    exponent : float
        > 0.
    scale_kpa : float
        Pressure at raw = 1, kPa, > 0.
    sensor : str
        The sensor the calibration belongs to (checked against the frames' sensor
        when both are set).
    saturation_raw : float
        Raw value at which the sensor saturates (255 for an 8-bit sensor);
        saturated sensels are reported, their pressure is a lower bound.
    """

    exponent: float
    scale_kpa: float
    sensor: str = ""
    saturation_raw: float = 255.0

    def __post_init__(self):
        if not (np.isfinite(self.exponent) and self.exponent > 0):
            raise ValueError(f"calibration exponent must be > 0, got {self.exponent}")
        if not (np.isfinite(self.scale_kpa) and self.scale_kpa > 0):
            raise ValueError(f"calibration scale must be > 0 kPa, got {self.scale_kpa}")

    def pressure_pa(self, raw) -> np.ndarray:
        """Pressure (Pa) of raw counts (≥ 0)."""
        raw = np.asarray(raw, dtype=float)
        if np.any(raw < 0):
            raise ValueError("raw sensor counts must be ≥ 0")
        return 1e3 * self.scale_kpa * raw**self.exponent

    def raw(self, pressure_pa) -> np.ndarray:
        """Raw counts of a pressure (Pa, ≥ 0): the exact inverse of :meth:`pressure_pa`."""
        p = np.asarray(pressure_pa, dtype=float)
        if np.any(p < 0):
            raise ValueError("pressure must be ≥ 0 Pa")
        return (p / (1e3 * self.scale_kpa)) ** (1.0 / self.exponent)


def counts_to_pressure(frames: PressureFrames, calibration: PowerCalibration) -> PressureFrames:
    """Raw-count frames to pressure (Pa) with the sensor's power law (§3.2.3)."""
    if frames.units != "raw":
        raise ValueError(
            f"{frames.source or 'frames'}: frames are already in {frames.units}; calibrate raw counts only"
        )
    if calibration.sensor and frames.sensor and calibration.sensor != frames.sensor:
        raise ValueError(
            f"{frames.source or 'frames'}: calibration is for sensor {calibration.sensor!r}, "
            f"frames from {frames.sensor!r}"
        )
    saturated = int(np.count_nonzero(frames.values >= calibration.saturation_raw))
    if saturated:
        log.warning("%s: %d sensel samples at saturation (raw >= %g); their pressure is a lower bound",
                    frames.source or "frames", saturated, calibration.saturation_raw)
    return PressureFrames(
        calibration.pressure_pa(frames.values), frames.rate_hz, frames.sensel_pitch_m, "Pa", frames.sensing,
        frames.time_s, frames.sensor, frames.source, frames.header,
    )


# ---------------------------------------------------------- regional loads


def sensel_centres(shape: tuple[int, int], sensel_pitch_m: tuple[float, float]) -> np.ndarray:
    """Sensel centres (R, C, 2) in sensor coordinates, m (see the module docstring)."""
    rows, cols = shape
    r = (np.arange(rows) + 0.5) * sensel_pitch_m[0]
    c = (np.arange(cols) + 0.5) * sensel_pitch_m[1]
    return np.stack(np.meshgrid(r, c, indexing="ij"), axis=-1)


def _mask(mask, frames: PressureFrames, name: str) -> np.ndarray:
    m = np.asarray(mask)
    if m.shape != frames.shape:
        raise ValueError(
            f"mask {name!r} has shape {m.shape}; the frames of {frames.source or 'the sensor'} are "
            f"{frames.shape[0]} × {frames.shape[1]} sensels"
        )
    if m.dtype != bool:
        if not np.isin(m, (0, 1)).all():
            raise ValueError(f"mask {name!r} must be boolean (or 0/1)")
        m = m.astype(bool)
    return m


@dataclass(frozen=True)
class RegionLoads:
    """Per-frame load on one region of the sensor (§3.2.4).

    Attributes
    ----------
    region : str
        "thigh_calf", "heel_gluteal", or "sensor" (whole sensor, before masking).
    force_n : ndarray, shape (F,)
        Σ pressure · sensel area over the region, N.
    area_m2 : ndarray, shape (F,)
        Contact area: sensel area × number of region sensels with pressure > 0, m².
    cof_m : ndarray, shape (F, 2)
        Centre of force (pressure-weighted centroid of the sensel centres,
        Verkerke et al. 2005) in sensor coordinates, m; NaN where the force is 0.
    mask : ndarray of bool, shape (R, C)
        The region's sensels.
    time_s : ndarray, shape (F,)
        Frame times, s.
    sensel_pitch_m : tuple of float
        (row pitch, column pitch) of the sensor, m.
    """

    region: str
    force_n: np.ndarray
    area_m2: np.ndarray
    cof_m: np.ndarray
    mask: np.ndarray
    time_s: np.ndarray
    sensel_pitch_m: tuple[float, float]


def region_loads(frames: PressureFrames, mask=None, region: str = "sensor") -> RegionLoads:
    """Force, contact area and centre of force per frame over a region (whole sensor without a mask).

    Parameters
    ----------
    frames : PressureFrames
        Calibrated frames (Pa).
    mask : array_like of bool, shape (R, C), optional
        The region's sensels (multiplied with the frames, §3.2.4); default all.
    region : str
        Name carried by the result.
    """
    if frames.units != "Pa":
        raise ValueError(f"{frames.source or 'frames'}: frames are raw counts; counts_to_pressure() them first")
    m = np.ones(frames.shape, bool) if mask is None else _mask(mask, frames, region)
    p = frames.values * m
    total = p.sum(axis=(1, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        cof = np.einsum("frc,rck->fk", p, sensel_centres(frames.shape, frames.sensel_pitch_m)) / total[:, None]
    cof[total <= 0] = np.nan
    area = np.count_nonzero(p > 0, axis=(1, 2)) * frames.sensel_area_m2
    return RegionLoads(region, total * frames.sensel_area_m2, area, cof, m, frames.time_s, frames.sensel_pitch_m)


def automatic_masks(
    frames: PressureFrames,
    frame: int,
    *,
    threshold_pa: float = 0.0,
    min_sensels: int = 4,
    knee_end: str = "first_row",
    connectivity: int = 8,
) -> dict[str, np.ndarray]:
    """Thigh–calf and heel–gluteal masks from the connected loaded regions of one frame.

    The thesis selected the regions by hand on the frame at max angle
    (§3.2.4, Figure 3.4). The automatic rule, for that frame:

    1. loaded sensels: pressure > ``threshold_pa``;
    2. connected regions of loaded sensels (``scipy.ndimage.label``; with
       ``connectivity=8`` sensels touching at an edge or a corner belong
       together, with 4 only at an edge);
    3. regions of fewer than ``min_sensels`` sensels are noise and dropped;
    4. the two regions carrying the most force are the contact patches; any
       others are artefacts (e.g. sensor deformation round the calcaneus) and
       belong to neither mask;
    5. the patch whose centre of force lies nearer the knee end of the sensor
       (along the row axis) is thigh–calf, the other heel–gluteal (TC CoF
       5–8 cm and HG CoF 31–34 cm from the KJC, Table 3-2). A single patch is
       thigh–calf and the heel–gluteal mask is empty.

    Parameters
    ----------
    frames : PressureFrames
        Calibrated frames (Pa).
    frame : int
        Frame index, normally the frame of maximum knee flexion.
    threshold_pa : float
        Pressure above which a sensel is loaded, Pa.
    min_sensels : int
        Smallest region kept.
    knee_end : {"first_row", "last_row"}
        The sensor end nearest the knee (the edge placed in the popliteal fossa).
    connectivity : {4, 8}

    Returns
    -------
    dict
        ``{"thigh_calf": (R, C) bool, "heel_gluteal": (R, C) bool}``.

    Raises
    ------
    ValueError
        No region survives the rule (no contact at that frame), bad options.
    """
    if frames.units != "Pa":
        raise ValueError(f"{frames.source or 'frames'}: frames are raw counts; counts_to_pressure() them first")
    if knee_end not in ("first_row", "last_row"):
        raise ValueError(f"knee_end must be 'first_row' or 'last_row', got {knee_end!r}")
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    if not -frames.n_frames <= frame < frames.n_frames:
        raise ValueError(f"frame {frame} is outside the {frames.n_frames} frames")
    p = frames.values[frame]
    structure = ndimage.generate_binary_structure(2, 1 if connectivity == 4 else 2)
    labels, n = ndimage.label(p > threshold_pa, structure=structure)
    index = np.arange(1, n + 1)
    size = ndimage.sum_labels(np.ones_like(p), labels, index)
    force = ndimage.sum_labels(p, labels, index)
    keep = index[size >= min_sensels]
    if keep.size == 0:
        raise ValueError(
            f"{frames.source or 'frames'}: frame {frame} has no loaded region of ≥ {min_sensels} sensels "
            f"above {threshold_pa} Pa"
        )
    patches = keep[np.argsort(-force[keep - 1], kind="stable")[:2]]
    row = np.array([ndimage.center_of_mass(p, labels, k)[0] for k in patches])
    distance = row if knee_end == "first_row" else frames.shape[0] - 1 - row
    order = patches[np.argsort(distance, kind="stable")]
    masks = {"thigh_calf": labels == order[0], "heel_gluteal": np.zeros(frames.shape, bool)}
    if len(order) > 1:
        masks["heel_gluteal"] = labels == order[1]
    dropped = n - len(patches)
    if dropped:
        log.info("%s: automatic masks at frame %d dropped %d small or artefact regions",
                 frames.source or "frames", frame, dropped)
    return masks


# -------------------------------------------------------------------- onset


@dataclass(frozen=True)
class Onset:
    """Contact onset by the criterion of §3.2.4 (Figure 3.5; Hodges and Bui 1996).

    Attributes
    ----------
    frame : int or None
        First frame after the baseline window whose force exceeds the
        threshold; None when the force never does.
    knee_flexion_rad : float or None
        Knee flexion at that frame, rad.
    threshold_n : float
        Baseline mean + n_sd · SD, N.
    baseline_mean_n, baseline_sd_n : float
        Mean and sample SD (ddof = 1, as Matlab's ``std``) of the force in the window, N.
    reference_frame : int
        First frame at which knee flexion reaches the reference angle (110°).
    window : tuple of int
        Baseline frames [start, stop).
    """

    frame: int | None
    knee_flexion_rad: float | None
    threshold_n: float
    baseline_mean_n: float
    baseline_sd_n: float
    reference_frame: int
    window: tuple[int, int]

    @property
    def detected(self) -> bool:
        return self.frame is not None


def contact_onset(
    force_n,
    knee_flexion_rad,
    *,
    reference_rad: float = np.deg2rad(110.0),
    window: int = 10,
    n_sd: float = 2.0,
) -> Onset:
    """Contact onset: first frame whose force exceeds the mean + 2 SD of a baseline window (§3.2.4).

    "Mean and standard deviation were calculated from force data in a 10-frame
    window surrounding the frame when the knee flexion angle reached 110°. The
    onset threshold was defined as the mean plus two standard deviations.
    Onset was defined as the flexion angle at the frame where force data
    exceeded this threshold." Here the reference frame k is the first frame
    with knee flexion ≥ 110°, the window is frames [k − 5, k + 5) (clipped to
    the trial, with a warning), and the search starts after the window (a
    baseline sample may exceed its own mean + 2 SD by chance). Onset angles in
    the thesis (Table 3-2, 119–128°) lie beyond the window; contact that starts
    before 110° raises the baseline and is missed, a limit of the criterion.

    Parameters
    ----------
    force_n : array_like, shape (F,)
        Total contact force after masking, N.
    knee_flexion_rad : array_like, shape (F,)
        Knee flexion at the same frames, rad.
    reference_rad, window, n_sd
        110°, 10 frames and 2 SD in the thesis.
    """
    force = np.asarray(force_n, float)
    angle = np.asarray(knee_flexion_rad, float)
    if force.ndim != 1 or angle.shape != force.shape:
        raise ValueError(f"force_n {force.shape} and knee_flexion_rad {angle.shape} must be (F,) of equal length")
    reached = np.flatnonzero(angle >= reference_rad)
    if reached.size == 0:
        raise ValueError(
            f"knee flexion never reaches {np.rad2deg(reference_rad):.1f}° (max {np.rad2deg(np.nanmax(angle)):.1f}°); "
            "no onset baseline"
        )
    k = int(reached[0])
    start, stop = max(0, k - window // 2), min(len(force), k + window - window // 2)
    if stop - start < window:
        log.warning("onset baseline window clipped to frames %d–%d (%d of %d frames)", start, stop - 1,
                    stop - start, window)
    if stop - start < 2:
        raise ValueError(f"onset baseline window has {stop - start} frame; need at least 2")
    base = force[start:stop]
    mean, sd = float(base.mean()), float(base.std(ddof=1))
    threshold = mean + n_sd * sd
    above = np.flatnonzero(force[stop:] > threshold)
    if above.size == 0:
        return Onset(None, None, threshold, mean, sd, k, (start, stop))
    j = int(stop + above[0])
    return Onset(j, float(angle[j]), threshold, mean, sd, k, (start, stop))


# -------------------------------------------------------------------- trial


@dataclass(frozen=True)
class PressureTrial:
    """Pressure outcomes of one trial (the parameters of Table 3-2, per frame).

    Attributes
    ----------
    sensor : RegionLoads
        Whole sensor, before masking.
    regions : dict of str to RegionLoads
        "thigh_calf" and "heel_gluteal", after masking.
    total_force_n : ndarray, shape (F,)
        Sum of the regional forces (masked total), N.
    onset : Onset
        From the masked total force.
    max_frame : int
        Frame of maximum knee flexion.
    max_angle_rad : float
        Maximum knee flexion, rad (the thesis picked the plateau by hand).
    knee_flexion_rad : ndarray, shape (F,)
    """

    sensor: RegionLoads
    regions: dict
    total_force_n: np.ndarray
    onset: Onset
    max_frame: int
    max_angle_rad: float
    knee_flexion_rad: np.ndarray


def analyse_pressure_trial(
    frames: PressureFrames,
    knee_flexion_rad,
    masks: dict | None = None,
    **mask_options,
) -> PressureTrial:
    """Masks, regional loads, onset and max angle of a calibrated trial (§3.2.4).

    Parameters
    ----------
    frames : PressureFrames
        Calibrated frames (Pa), one per knee-flexion sample.
    knee_flexion_rad : array_like, shape (F,)
        Knee flexion at each pressure frame, rad (interpolate it onto the
        pressure frame times first if the systems ran at different rates).
    masks : dict, optional
        ``{"thigh_calf": (R, C) bool, "heel_gluteal": (R, C) bool}`` chosen by
        the user (a missing region is empty); default :func:`automatic_masks`
        at the max-flexion frame, with ``mask_options`` passed to it.
    """
    angle = np.asarray(knee_flexion_rad, float)
    if angle.shape != (frames.n_frames,) or not np.isfinite(angle).all():
        raise ValueError(
            f"knee_flexion_rad must be finite with shape ({frames.n_frames},) (one per pressure frame), "
            f"got {angle.shape}"
        )
    max_frame = int(np.argmax(angle))
    if masks is None:
        masks = automatic_masks(frames, max_frame, **mask_options)
    elif mask_options:
        raise ValueError(f"mask options {sorted(mask_options)} apply to automatic masks only")
    unknown = set(masks) - set(REGIONS)
    if unknown:
        raise ValueError(f"unknown mask regions {sorted(unknown)}; valid: {', '.join(REGIONS)}")
    checked = {r: _mask(masks[r], frames, r) if r in masks else np.zeros(frames.shape, bool) for r in REGIONS}
    overlap = int(np.count_nonzero(checked["thigh_calf"] & checked["heel_gluteal"]))
    if overlap:
        raise ValueError(f"thigh_calf and heel_gluteal masks share {overlap} sensels")
    regions = {r: region_loads(frames, m, r) for r, m in checked.items()}
    total = regions["thigh_calf"].force_n + regions["heel_gluteal"].force_n
    return PressureTrial(
        sensor=region_loads(frames), regions=regions, total_force_n=total,
        onset=contact_onset(total, angle), max_frame=max_frame, max_angle_rad=float(angle[max_frame]),
        knee_flexion_rad=angle,
    )


# ---------------------------------------------------------------- placement


def posterior_depth_m(mid_thigh_circumference_m: float, distal_thigh_circumference_m: float) -> float:
    """Distance A of the sensor plane behind the femur long axis (Figure 3.6), m.

    M and D are the most posterior points of the mid-thigh (50 % of thigh
    length) and distal-thigh (90 %) circumferences, taken as circles centred on
    the femur long axis (radius = circumference / 2π); O is their midpoint and
    A its perpendicular distance from the axis: (C_mid + C_dist) / (4π).
    """
    for name, c in (("mid", mid_thigh_circumference_m), ("distal", distal_thigh_circumference_m)):
        if not (np.isfinite(c) and 0 < c < 2.0):
            raise ValueError(f"{name}-thigh circumference must be in m (0–2), got {c}")
    return (mid_thigh_circumference_m + distal_thigh_circumference_m) / (4.0 * np.pi)


@dataclass(frozen=True)
class SensorPlacement:
    """Sensor coordinates mapped into a body frame: p = origin + s[0]·axes[:, 0] + s[1]·axes[:, 1].

    Attributes
    ----------
    origin_m : ndarray, shape (3,)
        Sensor origin in ``frame``, m.
    axes : ndarray, shape (3, 2)
        Unit directions of the sensor row and column axes in ``frame``.
    normal : ndarray, shape (3,)
        Unit normal of the sensor plane in ``frame``. For "thigh" it points from
        the thigh toward the calf/heel (-x); for "sheet" its sign is fixed per
        frame by :func:`measured_contact` from the thigh pose.
    frame : {"thigh", "sheet"}
        "thigh": the femur body frame (sensor on the thigh, Figure 3.6);
        "sheet": the frame of the sheet's marker cluster (Figure 5.6).
    rms_residual_m : float
        RMS distance between the digitised reference points and their fitted positions, m.
    method : str
    """

    origin_m: np.ndarray
    axes: np.ndarray
    normal: np.ndarray
    frame: str
    rms_residual_m: float
    method: str

    def points(self, s) -> np.ndarray:
        """Positions (..., 3) in ``frame`` of sensor coordinates s (..., 2), m."""
        return self.origin_m + np.asarray(s, float) @ self.axes.T


def _fit_plane(sensor_points_m, points_m, what: str):
    s = np.asarray(sensor_points_m, float)
    p = np.asarray(points_m, float)
    if s.ndim != 2 or s.shape[1] != 2 or p.shape != (len(s), 3) or len(s) < 3:
        raise ValueError(
            f"{what}: need ≥ 3 reference points, sensor (n, 2) and digitised (n, 3); got {s.shape}, {p.shape}"
        )
    if np.linalg.matrix_rank(s - s.mean(0), tol=1e-6) < 2:
        raise ValueError(f"{what}: the reference points are collinear on the sensor")
    fit = rigid_fit(np.column_stack([s, np.zeros(len(s))]), p[None])
    return fit.rotation[0], fit.translation[0], float(fit.rms[0])


def posterior_thigh_placement(
    sensor_points_m,
    digitised_lab_m,
    thigh: Pose,
    depth_m: float,
    *,
    frame: int = 0,
) -> SensorPlacement:
    """Sensor fixed on the posterior thigh (§3.2.4, Figure 3.6).

    Points on the sensor, of known sensor coordinates, were digitised in the
    lab while the participant stood. Their least-squares fit gives the sensor's
    row and column directions and origin in the thigh frame. As in the thesis,
    the sensor is then taken as flat and parallel to the thigh's frontal plane
    (the y–z plane), at a distance ``depth_m`` behind the femur long axis:
    the row (long) axis is the fitted one projected into that plane, so that
    its angle to the thigh long axis is the thesis' dot-product angle; the
    column axis is the in-plane perpendicular on the side of the fitted column
    axis; the origin is the fitted origin moved onto the plane (x = −depth).

    Parameters
    ----------
    sensor_points_m : array_like, shape (n, 2)
        Reference points in sensor coordinates, m (n ≥ 3, not collinear).
    digitised_lab_m : array_like, shape (n, 3)
        The same points digitised in the lab, m.
    thigh : Pose
        Thigh (femur) pose of the standing trial; ``frame`` selects its frame.
    depth_m : float
        Distance A of Figure 3.6, m (:func:`posterior_depth_m`).
    """
    if not (np.isfinite(depth_m) and 0 < depth_m < 0.5):
        raise ValueError(f"depth_m must be a distance in m (0–0.5), got {depth_m}")
    rot, origin = thigh.rotation[frame], thigh.origin[frame]
    local = (np.asarray(digitised_lab_m, float) - origin) @ rot  # thigh coordinates
    fitted, fitted_origin, rms = _fit_plane(sensor_points_m, local, "posterior-thigh placement")
    in_plane = fitted[:, 0] * np.array([0.0, 1.0, 1.0])
    if np.linalg.norm(in_plane) < 0.5:
        raise ValueError(
            "posterior-thigh placement: the sensor's row axis is more than 60° out of the thigh's frontal plane"
        )
    e_row = in_plane / np.linalg.norm(in_plane)
    e_col = np.cross([1.0, 0.0, 0.0], e_row)
    if e_col @ fitted[:, 1] < 0:
        e_col = -e_col
    angle = np.degrees(np.arccos(min(1.0, abs(e_row[1]))))
    log.info("posterior-thigh placement: sensor long axis %.1f° from the thigh long axis, fit RMS %.1f mm",
             angle, 1e3 * rms)
    return SensorPlacement(
        origin_m=np.array([-depth_m, fitted_origin[1], fitted_origin[2]]), axes=np.column_stack([e_row, e_col]),
        normal=np.array([-1.0, 0.0, 0.0]), frame="thigh", rms_residual_m=rms,
        method=f"posterior thigh (Figure 3.6): plane {1e3 * depth_m:.1f} mm behind the femur axis, "
               f"long axis {angle:.1f}° from the thigh axis",
    )


def sheet_placement(sensor_points_m, sheet_points_m) -> SensorPlacement:
    """Sensor on a tracked polycarbonate sheet (§5.2.4, Figure 5.6).

    A probe tip activated a few sensels at four reference points, giving their
    sensor coordinates (the centre of force of those frames, :func:`region_loads`);
    the same points are known in the frame of the marker cluster on the sheet
    (from its digitised corners). A least-squares rigid fit of the planar
    sensor coordinates to them maps the sensor into the cluster frame; the
    thesis' LCS at point 3 is the same map when the points are exact.

    Parameters
    ----------
    sensor_points_m : array_like, shape (n, 2)
        Reference points in sensor coordinates, m (n ≥ 3; four in the thesis).
    sheet_points_m : array_like, shape (n, 3)
        The same points in the sheet cluster frame, m.
    """
    fitted, origin, rms = _fit_plane(sensor_points_m, sheet_points_m, "sheet placement")
    if rms > 0.005:
        log.warning("sheet placement: reference points fit with RMS %.1f mm (> 5 mm); check the digitisation",
                    1e3 * rms)
    return SensorPlacement(
        origin_m=origin, axes=fitted[:, :2], normal=fitted[:, 2], frame="sheet", rms_residual_m=rms,
        method=f"tracked sheet (Figure 5.6), {len(np.asarray(sensor_points_m))} reference points",
    )


def _check_pose(pose: Pose | None, n: int, what: str) -> Pose:
    if pose is None:
        raise ValueError(f"measured_contact: {what} pose is needed for this placement/frame")
    if pose.rotation.shape != (n, 3, 3) or pose.origin.shape != (n, 3):
        raise ValueError(f"measured_contact: {what} pose has {len(pose.origin)} frames, the loads {n}")
    return pose


def measured_contact(
    loads: RegionLoads,
    placement: SensorPlacement,
    *,
    frame: str = "thigh",
    thigh: Pose | None = None,
    sheet: Pose | None = None,
    knee_flexion_rad=None,
    source: str = "",
) -> MeasuredContact:
    """The :class:`~hkf.contact.MeasuredContact` of one region (§5.2.4, docs/contract.md §7).

    The centre of force is placed with ``placement``; frames without force
    (CoF undefined) take the centroid of the region's mask, which carries no
    load. The normal points from the thigh toward the calf/heel: −x of the
    thigh for a thigh-mounted sensor; for a sheet, the sheet normal with the
    sign that points to the thigh's posterior side in each frame.

    Parameters
    ----------
    loads : RegionLoads
        "thigh_calf" or "heel_gluteal" loads.
    placement : SensorPlacement
    frame : {"thigh", "lab"}
        Frame of the output.
    thigh : Pose, optional
        Thigh (femur) pose at each pressure frame; needed for a sheet and for
        output in the lab frame.
    sheet : Pose, optional
        Pose of the sheet cluster at each pressure frame (a sheet placement).
    knee_flexion_rad : array_like, shape (F,), optional
        Index the samples by knee flexion instead of time (angle-indexed data,
        thigh frame only, as the sheet protocol of §5.2.4).
    source : str
        Dataset name for the MeasuredContact.
    """
    if loads.region not in REGIONS:
        raise ValueError(f"measured_contact: loads of region {loads.region!r}; need one of {', '.join(REGIONS)}")
    if not loads.mask.any():
        raise ValueError(f"measured_contact: the {loads.region} mask is empty (no such contact in this trial)")
    if frame not in ("thigh", "lab"):
        raise ValueError(f"measured_contact: frame must be 'thigh' or 'lab', got {frame!r}")
    n = len(loads.force_n)
    centres = sensel_centres(loads.mask.shape, loads.sensel_pitch_m)
    s = np.where(np.isnan(loads.cof_m), centres[loads.mask].mean(axis=0), loads.cof_m)
    points = placement.points(s)
    if placement.frame == "thigh":
        centre, normal = points, np.broadcast_to(placement.normal, (n, 3))
        if frame == "lab":
            thigh = _check_pose(thigh, n, "thigh")
            centre, normal = thigh.to_lab(centre), np.einsum("fij,fj->fi", thigh.rotation, normal)
    else:
        sheet, thigh = _check_pose(sheet, n, "sheet"), _check_pose(thigh, n, "thigh")
        centre = sheet.to_lab(points)
        normal = np.einsum("fij,j->fi", sheet.rotation, placement.normal)
        normal *= np.where(np.einsum("fi,fi->f", normal, thigh.rotation[:, :, 0]) > 0, -1.0, 1.0)[:, None]
        if frame == "thigh":
            centre, normal = thigh.to_body(centre), np.einsum("fji,fj->fi", thigh.rotation, normal)
    index = {"time_s": loads.time_s} if knee_flexion_rad is None else {"knee_flexion_rad": knee_flexion_rad}
    return MeasuredContact(
        region=loads.region, force_n=loads.force_n, centre_m=centre, normal=normal, frame=frame,
        source=source or placement.method, **index,
    )


def measured_contacts(trial: PressureTrial, placement: SensorPlacement, **options) -> dict[str, MeasuredContact]:
    """:func:`measured_contact` of every region of a trial whose mask is not empty."""
    out = {}
    for region, loads in trial.regions.items():
        if loads.mask.any():
            out[region] = measured_contact(loads, placement, **options)
        else:
            log.info("no %s contact in this trial (empty mask)", region)
    return out
