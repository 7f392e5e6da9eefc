"""Segment inertia from de Leva (1996) Table 4 (docs/contract.md §4).

Axes: de Leva's radii of gyration are about the segment's sagittal (rotation in
the sagittal plane, i.e. about the medio-lateral z axis), transverse (about the
antero-posterior x axis) and longitudinal axes, as fractions of segment length.
For pelvis, thigh and shank the longitudinal axis is body y; for the foot it is
body x (heel→toe) and the transverse radius is about body y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyInertia:
    """Mass (kg), centre of mass (m, body frame) and inertia about it (kg·m², body axes)."""

    mass_kg: float
    com_m: np.ndarray
    inertia_kgm2: np.ndarray


def de_leva_inertia(sex: str, mass_kg: float, height_m: float, ends_m: dict, de_leva: dict) -> dict[str, BodyInertia]:
    """Inertia of pelvis (lower trunk), thigh, shank and foot.

    Parameters
    ----------
    sex, mass_kg, height_m : the subject.
    ends_m : dict segment → (proximal, distal) endpoints in the body frame (m):
        pelvis (MIDH, MIDH) — the lower trunk runs from the omphalion to the
        hip-centre midpoint; its length comes from de Leva's length/stature
        ratio, pointing up (+y) from MIDH — thigh (HJC, KJC), shank (KJC, AJC),
        foot (heel, toe).
    de_leva : table from :func:`hkf.modeldata.load_de_leva`.
    """
    out = {}
    for segment, body in (("pelvis", "pelvis"), ("thigh", "femur"), ("shank", "tibia"), ("foot", "foot")):
        p = de_leva[(sex, segment)]
        prox, dist = (np.asarray(e, float) for e in ends_m[segment])
        if segment == "pelvis":
            length = p.length_m / p.stature_m * height_m
            prox = dist + np.array([0.0, length, 0.0])  # omphalion above MIDH
        else:
            length = float(np.linalg.norm(dist - prox))
        m = p.mass_fraction * mass_kg
        com = prox + p.com_fraction * (dist - prox)
        r_sag, r_tr, r_long = (m * (r * length) ** 2 for r in (p.r_sagittal, p.r_transverse, p.r_longitudinal))
        diag = (r_long, r_tr, r_sag) if segment == "foot" else (r_tr, r_long, r_sag)
        out[body] = BodyInertia(mass_kg=m, com_m=com, inertia_kgm2=np.diag(diag))
    return out
