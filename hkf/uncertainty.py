"""Contact uncertainty: how much the tibial force depends on the contact it assumes (normative or measured).

The normative thigh–calf / heel–gluteal contact (:func:`hkf.contact.normative_contact`) is a mean
over participants (thesis Table 3-2); its SDs are large (e.g. HS male TC force 78.9 ± 69.1 N). This
module samples the contact inputs from those means and SDs, runs each sample through inverse
dynamics, static optimization and the tibial force, and reports per frame the 5th–95th percentile
band of compression, AP and ML shear. The muscle geometry (lengths, moment arms, knee-crossing
lines) and the contact-free loads depend on the motion only and are computed once; only the
contact wrenches change between samples.

Sampled, independently per sample (one draw per sample and trial: a participant's contact is
systematic, not frame noise):

* TC and HG force at the max angle: log-normal with the Table 3-2 mean and SD (forces are positive
  and right-skewed: SDs reach 90 % of the mean);
* TC and HG centre of force along the femur, and the onset angle: normal with the Table 3-2 mean
  and SD, truncated (by redrawing) to a positive CoF distance and an onset at least 1° below the
  max angle, where the force ramp is defined;
* for a ``dataset="sheet"`` contact the force factor applies to every draw.

The max angle and the CoF depth (Figure 3.6, from anthropometrics) are kept: the first is the
posture's plateau, the second a subject measurement.

A **measured** contact (:class:`~hkf.contact.ThighContact` from a pressure sensor) is sampled from
the sensor's stated error instead (:func:`sample_measured_contacts`): per draw and region, one force
factor (log-normal, mean 1, SD ``force_error_fraction``) and one shift of the centre of force along
the femur's long axis (normal, SD ``cof_error_m``), both systematic over the trial (a calibration
or placement error, not frame noise). Units SI (N, m, rad) and BW as named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .contact import NormativeContact, ThighContact, load_contact_norms
from .dynamics import inverse_dynamics
from .muscle_forces import DEFAULT_BALANCED, balanced_coordinates, static_optimization
from .muscles import muscle_geometry
from .tibial import SHEAR_CONVENTION, tibial_contact_force

#: Percentiles of the reported band.
BAND_PERCENTILES = (5.0, 95.0)
_MIN_ONSET_GAP_RAD = math.radians(1.0)


def _lognormal(rng, mean: float, sd: float, n: int) -> np.ndarray:
    """n draws of a log-normal with this mean and SD (mean > 0; sd = 0 gives the mean)."""
    if sd <= 0:
        return np.full(n, mean)
    s2 = math.log1p((sd / mean) ** 2)
    return rng.lognormal(math.log(mean) - s2 / 2, math.sqrt(s2), n)


def _truncated_normal(rng, mean: float, sd: float, n: int, lo: float, hi: float) -> np.ndarray:
    """n draws of N(mean, sd) restricted to (lo, hi) by redrawing; refuses a window the mean is outside."""
    if not lo < mean < hi:
        raise ValueError(f"mean {mean:g} outside the sampling window ({lo:g}, {hi:g})")
    out = rng.normal(mean, sd, n)
    bad = (out <= lo) | (out >= hi)
    while bad.any():
        out[bad] = rng.normal(mean, sd, int(bad.sum()))
        bad = (out <= lo) | (out >= hi)
    return out


def sample_normative_contacts(contact: NormativeContact, n_samples: int, *, seed: int = 0, norms=None) -> list:
    """``n_samples`` copies of a normative contact with its Table 3-2 inputs drawn from their SDs.

    The SDs are those of the contact's posture and group (:func:`hkf.contact.load_contact_norms`);
    each draw is scaled like the nominal value (e.g. the ``sheet`` factor, the HG ``expected``
    share), so the draws' means stay the nominal ones. Deterministic for a given ``seed``.
    """
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples}")
    row = (load_contact_norms() if norms is None else norms)[(contact.posture, contact.group)]
    rng = np.random.default_rng(seed)
    tc_scale = contact.tc_force_n / row.tc_force_n
    tc_force = tc_scale * _lognormal(rng, row.tc_force_n, row.sd["tc_force_n"], n_samples)
    tc_cof = 1e-3 * _truncated_normal(rng, row.tc_cof_mm, row.sd["tc_cof_mm"], n_samples, 0.0, math.inf)
    onset = np.radians(_truncated_normal(rng, row.onset_deg, row.sd["onset_deg"], n_samples, 0.0,
                                         math.degrees(contact.max_angle_rad - _MIN_ONSET_GAP_RAD)))
    if contact.hg_force_n > 0:
        hg_scale = contact.hg_force_n / row.hg_force_n
        hg_force = hg_scale * _lognormal(rng, row.hg_force_n, row.sd["hg_force_n"], n_samples)
        hg_cof = 1e-3 * _truncated_normal(rng, row.hg_cof_mm, row.sd["hg_cof_mm"], n_samples, 0.0, math.inf)
    else:
        hg_force, hg_cof = np.zeros(n_samples), np.full(n_samples, contact.hg_cof_m)
    return [replace(contact, tc_force_n=float(tc_force[i]), tc_cof_m=float(tc_cof[i]), onset_rad=float(onset[i]),
                    hg_force_n=float(hg_force[i]), hg_cof_m=float(hg_cof[i])) for i in range(n_samples)]


def sample_measured_contacts(model, contacts: list, n_samples: int, *, force_error_fraction: float,
                             cof_error_m: float, seed: int = 0) -> list:
    """``n_samples`` draws of measured contacts (:class:`~hkf.contact.ThighContact`, thigh frame) within
    the sensor's stated error: per draw and region the force times a log-normal factor (mean 1, SD
    ``force_error_fraction``) and the centre of force moved along the femur's long axis (KJC → HJC,
    the axis the thesis reports CoF along) by a normal offset (SD ``cof_error_m``, m). Returns one list
    of contacts per draw. Deterministic for a given ``seed``.
    """
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples}")
    if not (force_error_fraction >= 0 and cof_error_m >= 0):
        raise ValueError(f"sensor errors must be >= 0, got force {force_error_fraction!r}, CoF {cof_error_m!r} m")
    kjc = np.asarray(model.spec.landmarks["knee_joint_centre"][1], float)
    axis = -kjc / np.linalg.norm(kjc)  # femur frame, origin at the HJC
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n_samples):
        drawn = []
        for c in contacts:
            factor = _lognormal(rng, 1.0, force_error_fraction, 1)[0]
            shift = rng.normal(0.0, cof_error_m) if cof_error_m > 0 else 0.0
            drawn.append(replace(c, force_n=factor * c.force_n, centre_m=c.centre_m + shift * axis))
        draws.append(drawn)
    return draws


@dataclass
class ContactBands:
    """Tibial force over contact samples (hkf convention, :data:`hkf.tibial.SHEAR_CONVENTION`).

    Attributes
    ----------
    n_samples : contact draws run.
    percentiles : the band's lower and upper percentile (5, 95).
    compression_bw, ap_shear_bw, ml_shear_bw : (2, frames) lower and upper band, BW.
    samples_compression_bw, samples_ap_shear_bw, samples_ml_shear_bw : (n_samples, frames) every
        draw's tibial force, BW.
    contacts : each draw's contact: a sampled :class:`~hkf.contact.NormativeContact`, or the list of
        sampled measured :class:`~hkf.contact.ThighContact` (one per region).
    frames_with_reserve : (n_samples,) frames in which a draw needed a reserve actuator.
    sampling : how the draws were made (written to the bands' STO header).
    """

    n_samples: int
    percentiles: tuple
    compression_bw: np.ndarray
    ap_shear_bw: np.ndarray
    ml_shear_bw: np.ndarray
    samples_compression_bw: np.ndarray
    samples_ap_shear_bw: np.ndarray
    samples_ml_shear_bw: np.ndarray
    contacts: list
    frames_with_reserve: np.ndarray
    tibial_force_convention: str = SHEAR_CONVENTION
    sampling: str = "Table 3-2: forces log-normal, CoF and onset normal (hkf.uncertainty)"

    def mean_band(self, mask: np.ndarray) -> dict:
        """Band of the mean over the frames of ``mask`` (e.g. the static phase): per quantity the
        (lower, upper) percentiles over draws of each draw's mean, BW."""
        out = {}
        for name in ("compression_bw", "ap_shear_bw", "ml_shear_bw"):
            per_draw = getattr(self, f"samples_{name}")[:, mask].mean(axis=1)
            out[name] = tuple(float(x) for x in np.percentile(per_draw, self.percentiles))
        return out


def contact_uncertainty(model, motion, *, wrenches: list, contact: NormativeContact, n_samples: int, seed: int = 0,
                        specific_tension_n_per_cm2: float = 30.0, geometry=None, norms=None,
                        **optimization_options) -> ContactBands:
    """Tibial-force bands of a motion over ``n_samples`` draws of its normative contact.

    Parameters
    ----------
    model, motion : the subject's model and motion (:class:`~hkf.motion.Motion`).
    wrenches : the external loads without contact (ground, knee–floor), lab frame.
    contact : the nominal normative contact (:func:`hkf.contact.normative_contact`).
    n_samples, seed, norms : draws (:func:`sample_normative_contacts`; ``norms`` defaults to Table 3-2).
    geometry : :func:`hkf.muscles.muscle_geometry` of ``motion.q`` if already computed (with the
        moment arms of at least the balanced coordinates, e.g. ``TrialResult.geometry``).
    specific_tension_n_per_cm2, optimization_options : as for :func:`hkf.muscle_forces.static_optimization`.
    """
    contacts = sample_normative_contacts(contact, n_samples, seed=seed, norms=norms)
    knee = motion.q[:, model.q_index["knee_flexion"]]
    # frames below every draw's onset have no contact force
    touched = knee > min(c.onset_rad for c in contacts)
    return _bands(model, motion, wrenches, contacts, [c.pairs(model, motion.q) for c in contacts], touched,
                  geometry, dict(specific_tension_n_per_cm2=specific_tension_n_per_cm2, **optimization_options))


def measured_contact_uncertainty(model, motion, *, wrenches: list, contacts: list, n_samples: int,
                                 force_error_fraction: float, cof_error_m: float, seed: int = 0,
                                 specific_tension_n_per_cm2: float = 30.0, geometry=None,
                                 **optimization_options) -> ContactBands:
    """Tibial-force bands of a motion over ``n_samples`` draws of its measured contact within the
    sensor's stated error (:func:`sample_measured_contacts`).

    Parameters
    ----------
    contacts : the measured :class:`~hkf.contact.ThighContact` of each region on the motion's frames
        (e.g. :func:`hkf.contact.resample_contact`).
    force_error_fraction : SD of the sensor's force as a fraction of the reading (e.g. 0.1).
    cof_error_m : SD of its centre of force along the femur, m (e.g. 0.01).
    Others as for :func:`contact_uncertainty`.
    """
    draws = sample_measured_contacts(model, contacts, n_samples, force_error_fraction=force_error_fraction,
                                     cof_error_m=cof_error_m, seed=seed)
    touched = np.any([c.force_n > 0 for c in contacts], axis=0)
    bands = _bands(model, motion, wrenches, draws, [[c.pair(model, motion.q) for c in d] for d in draws], touched,
                   geometry, dict(specific_tension_n_per_cm2=specific_tension_n_per_cm2, **optimization_options))
    return replace(bands, sampling=f"measured contact, sensor error: force log-normal SD {force_error_fraction:g} "
                                   f"of the reading, CoF normal SD {cof_error_m:g} m along the femur (hkf.uncertainty)")


def _bands(model, motion, wrenches, contacts, pairs, touched, geometry, options) -> ContactBands:
    """Run every draw's contact ``pairs`` through inverse dynamics, static optimization (on the
    ``touched`` frames only: the others have no contact force, so their loads and muscle forces are
    the no-contact ones, computed once) and the tibial force; the 5th–95th percentile bands."""
    q, v, a = motion.q, motion.v, motion.a
    balanced = balanced_coordinates(options.get("balanced", DEFAULT_BALANCED))
    geometry = muscle_geometry(model, q, coordinates=balanced) if geometry is None else geometry
    arms = geometry.moment_arms(model, balanced)
    base_loads = inverse_dynamics(model, q, v, a, wrenches=list(wrenches))
    base = static_optimization(model, q, base_loads.tau, moment_arms_m=arms, **options)
    n_samples, n = len(pairs), len(q)
    comp, ap, ml = (np.empty((n_samples, n)) for _ in range(3))
    reserve_frames = np.zeros(n_samples, int)
    for i, drawn in enumerate(pairs):
        loads = inverse_dynamics(model, q, v, a, wrenches=list(wrenches) + list(drawn))
        forces_n, needs_reserve = base.forces_n.copy(), ~base.solution.feasible
        if touched.any():
            draw = static_optimization(model, q[touched], loads.tau[touched],
                                       moment_arms_m=arms[touched], **options)
            forces_n[touched], needs_reserve[touched] = draw.forces_n, ~draw.solution.feasible
        tibial = tibial_contact_force(model, q, loads, forces_n, geometry=geometry)
        comp[i], ap[i], ml[i] = tibial.compression_bw, tibial.ap_shear_bw, tibial.ml_shear_bw
        reserve_frames[i] = int(needs_reserve.sum())
    return ContactBands(n_samples, BAND_PERCENTILES,
                        *(np.percentile(x, BAND_PERCENTILES, axis=0) for x in (comp, ap, ml)),
                        comp, ap, ml, contacts, reserve_frames)


def write_bands(bands: ContactBands, time_s: np.ndarray, stem, *, name: str = "contact_bands") -> list:
    """Per-frame bands as ``STEM.sto`` (its header states the draws, the sampling and the tibial-force
    convention) and ``STEM.csv``: time (s), then the lower and upper percentile of compression, AP and
    ML shear (BW, hkf convention). Returns both paths."""
    from .io import TimeSeries, write_sto_csv

    lo, hi = (f"p{p:g}" for p in bands.percentiles)
    labels, cols = [], []
    for quantity in ("compression_bw", "ap_shear_bw", "ml_shear_bw"):
        for side, tag in ((0, lo), (1, hi)):
            labels.append(f"tibial_{quantity}_{tag}")
            cols.append(getattr(bands, quantity)[side])
    time_s = np.asarray(time_s, float)
    rate = 1.0 / float(np.median(np.diff(time_s))) if len(time_s) > 1 else 0.0
    header = {"hkf_contact_draws": str(bands.n_samples), "hkf_tibial_force_convention": bands.tibial_force_convention,
              "hkf_contact_sampling": bands.sampling}
    series = TimeSeries(time_s=time_s, labels=tuple(labels), data=np.column_stack(cols), rate_hz=rate,
                        units=("BW",) * len(labels), in_degrees=False, header=header, name=name, source="hkf")
    return write_sto_csv(stem, series)
