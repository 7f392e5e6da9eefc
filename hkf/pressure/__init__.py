"""Pressure-sensor frames to measured intersegmental contact (thesis §3.2.3–3.2.4, §5.2.4; docs/contract.md §7).

Pipeline, one plain function per step:

1. :func:`read_pressure_frames` -- sensel frames exported as ASCII/CSV (Tekscan
   layout: ``KEY value [unit]`` header lines, then ``Frame N`` blocks of rows × columns).
2. :func:`counts_to_pressure` -- per-sensor power law, raw counts to pressure
   (:class:`PowerCalibration`, Table 3-6 footnote).
3. Region masks for thigh–calf and heel–gluteal contact: given by the user, or
   :func:`automatic_masks` at the max-flexion frame (§3.2.4, Figure 3.4).
4. :func:`region_loads` -- per frame force, contact area and centre of force.
5. :func:`contact_onset` -- mean + 2 SD of the force around 110° of knee flexion.
6. Sensor placement into the thigh: :func:`posterior_thigh_placement` (sensor on
   the thigh, Figure 3.6) or :func:`sheet_placement` (sensor on a tracked sheet,
   Figure 5.6); :func:`measured_contact` then gives the
   :class:`hkf.contact.MeasuredContact` of a region.

:func:`analyse_pressure_trial` runs steps 3–5 on a calibrated trial.

Modules: :mod:`.files` (step 1, reading and writing sensor exports) and
:mod:`.analysis` (steps 2–6); this package re-exports their public names
(``__all__``), its public surface.

Sensor coordinates
------------------
2-D, in m, origin at the outer corner of sensel ``[0, 0]``: ``s[..., 0]`` runs
along increasing row index (the long axis of the Tekscan 3005E: 78 rows of
5.08 mm = 39.6 cm), ``s[..., 1]`` along increasing column index (31 columns,
15.75 cm). Sensel ``(i, j)`` is centred at ``((i + ½)·row pitch, (j + ½)·column pitch)``.

Units: pressure in Pa inside the code (files in kPa, MPa, psi, mmHg or bar are
converted on reading); the calibration constants are stated as the Tekscan
software reports them (kPa). Angles in rad. Thigh frame = femur body frame
(origin at the HJC, x anterior, y proximal, z right; docs/contract.md §1).
"""

from .analysis import (
    Onset, PowerCalibration, PressureTrial, RegionLoads, SensorPlacement, analyse_pressure_trial, automatic_masks,
    contact_onset, counts_to_pressure, measured_contact, measured_contacts, posterior_depth_m,
    posterior_thigh_placement, region_loads, sensel_centres, sheet_placement,
)
from .files import PRESSURE_UNITS, PressureFrames, read_pressure_frames, write_pressure_frames

__all__ = [
    "PRESSURE_UNITS", "PressureFrames", "read_pressure_frames", "write_pressure_frames",
    "PowerCalibration", "counts_to_pressure", "sensel_centres", "RegionLoads", "region_loads", "automatic_masks",
    "Onset", "contact_onset", "PressureTrial", "analyse_pressure_trial", "posterior_depth_m", "SensorPlacement",
    "posterior_thigh_placement", "sheet_placement", "measured_contact", "measured_contacts",
]
