"""Intersegmental contact: measured and normative thigh–calf / heel–gluteal contact (docs/contract.md §7).

Two sources give the same per-frame result, :class:`ThighContact` (force,
centre of force and normal of one region in the thigh frame on a trial's
frames), from which :meth:`ThighContact.pair` makes the
:class:`~hkf.dynamics.IntersegmentalPair` that :func:`~hkf.dynamics.inverse_dynamics`
takes:

* measured contact (thesis §5.2.4): :class:`MeasuredContact` from a pressure
  sensor, per frame or per knee angle, resampled onto a trial by
  :func:`resample_contact` (0.25° bins averaged, :func:`angle_bins`; descent
  values reused in ascent);
* the normative model of chapter 3 (:func:`normative_contact`): Table 3-2 by
  posture and sex (``models/contact_norms.csv``), optionally with the Table 3-4
  regressions for max angle and TC CoF from anthropometrics
  (:func:`contact_regression`, ``models/contact_regressions.csv``).

Modules: :mod:`.thigh_contact` (the per-frame result and its pair),
:mod:`.measured` and :mod:`.normative` (the two sources); this package
re-exports their public names (``__all__``), its public surface.

Frames, signs, units
--------------------
* Lab frame: right-handed, Y up (docs/contract.md §1).
* Thigh frame: the model's femur body frame — origin at the hip joint centre
  (HJC), x anterior, y proximal (along KJC → HJC), z right (lateral for the
  right leg).
* Contact acts between the thigh (femur) and the calf (tibia, thigh–calf "TC")
  or the heel (foot, heel–gluteal "HG"). The pressure sensor lies on the
  posterior thigh, so every input describes the load the calf/heel exerts on
  the thigh surface:

  - ``normal``: unit outward normal of the thigh surface at the centre of
    force, pointing *out of the thigh toward the calf/heel* (roughly −x of the
    thigh frame, i.e. posterior);
  - force on the tibia/foot = ``+force_n · normal`` (the thigh pushes the calf
    away from itself), force on the femur = ``−force_n · normal`` (the calf
    presses into the thigh). In :class:`~hkf.dynamics.IntersegmentalPair`
    terms, ``body_a = "femur"``, ``body_b = "tibia"`` or ``"foot"`` and
    ``force_on_b_n = force_n · normal`` in the lab frame.

  The pair lowers the external knee flexion moment by the moment of the
  shank-side force about the KJC (≈ force × CoF distance along the femur) and
  leaves the hip moment unchanged (docs/contract.md §6).

SI inside (N, m, rad); the data files keep the thesis units (N, mm, cm², deg).
"""

from .measured import (
    BIN_DEG, FRAMES, MeasuredContact, angle_bins, read_measured_contact,
    resample_contact,
)
from .normative import (
    GROUPS, POSTURES, REGRESSION_MODELS, SHEET_FORCE_FACTOR, TABLE_3_1, ContactAnthropometrics, NormativeContact,
    NormRow, Regression, check_posture, contact_regression, load_contact_norms, load_contact_regressions,
    normative_contact, thigh_surface_depth,
)
from .thigh_contact import REGIONS, ThighContact, contact_pairs

__all__ = [
    "REGIONS",
    "FRAMES",
    "POSTURES",
    "GROUPS",
    "REGRESSION_MODELS",
    "BIN_DEG",
    "SHEET_FORCE_FACTOR",
    "TABLE_3_1",
    "MeasuredContact",
    "read_measured_contact",
    "ThighContact",
    "angle_bins",
    "resample_contact",
    "contact_pairs",
    "check_posture",
    "ContactAnthropometrics",
    "NormRow",
    "load_contact_norms",
    "Regression",
    "load_contact_regressions",
    "contact_regression",
    "thigh_surface_depth",
    "NormativeContact",
    "normative_contact",
]
