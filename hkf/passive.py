"""Passive joint moments: what stretched hip tissue carries without muscle activation.

The static optimization (docs/contract.md §9) asks the muscles for the whole
inverse-dynamics moment. In the extended hip of late stance part of the
flexion moment is carried passively: the anterior capsule (iliofemoral
ligament) tightens and the one-joint hip flexors are stretched. Without it the
muscles must produce that part actively; on the Grand Challenge 4 walk the
optimiser then takes rectus femoris to its upper bound while its EMG is
silent, and the gastrocnemii cancel its knee extension (docs/validation.md).

Only the hip flexion term is offered. Its structures (capsule, iliopsoas) do
not cross the knee, so taking their moment off the muscles leaves the tibial
free body (§10) exact. The knee and ankle terms of the same law come from
structures that cross the knee (hamstrings, gastrocnemii, capsule, ligaments):
subtracting their moments would need their forces' lines of action in the
tibial contact force, which hkf does not model, so they are not offered.
"""

from __future__ import annotations

import logging

import numpy as np

from .coordinates import Q_INDEX, V_INDEX, as_configurations, NV

log = logging.getLogger(__name__)

#: Named passive-moment laws accepted by ``static_optimization(passive=...)``.
PASSIVE_LAWS = ("riener_edrich_1999",)
#: Hip and knee flexion (deg) beyond which the law's constant term dominates and it flexes the hip
#: (+4.4 N·m at hip 110°, knee 150°), where stretched hip extensors would resist flexion.
WALKING_RANGE_DEG = {"hip_flexion": 90.0, "knee_flexion": 110.0}


def riener_edrich_1999_hip_nm(hip_flexion_rad: np.ndarray, knee_flexion_rad: np.ndarray) -> np.ndarray:
    """Passive hip flexion moment, N·m (+ flexing), of Riener & Edrich (1999).

    Riener R, Edrich T (1999) Identification of passive elastic joint
    moment–angle relationships in the lower extremity. J Biomech 32:539–544:
    M = exp(1.4655 − 0.0034 θk − 0.0750 θh) − exp(1.3403 − 0.0226 θk + 0.0305 θh) + 8.072,
    θh hip flexion and θk knee flexion in degrees (flexion +), fitted to
    relaxed healthy adults moved passively. The first term resists hip
    extension, the second (knee-dependent: the hamstrings) resists flexion.
    It is a walking-range law: in deep flexion its constant makes it flex the
    hip (+4.4 N·m at hip 110°, knee 150°), the wrong sense
    (:data:`WALKING_RANGE_DEG`; :func:`passive_moments` logs a warning there).

    Parameters
    ----------
    hip_flexion_rad, knee_flexion_rad : array_like, same shape; hkf's
        ``hip_flexion`` and ``knee_flexion`` coordinates, rad (flexion +).
    """
    h = np.degrees(np.asarray(hip_flexion_rad, float))
    k = np.degrees(np.asarray(knee_flexion_rad, float))
    return np.exp(1.4655 - 0.0034 * k - 0.0750 * h) - np.exp(1.3403 - 0.0226 * k + 0.0305 * h) + 8.072


def passive_moments(law: str, q: np.ndarray) -> np.ndarray:
    """(F, nv) passive generalized forces of ``law`` (:data:`PASSIVE_LAWS`) at configurations q, N·m.

    Same sign convention as the inverse-dynamics τ (the generalized force on
    each coordinate); only the hip_flexion column is non-zero (module docstring).
    """
    if law not in PASSIVE_LAWS:
        raise ValueError(f"unknown passive-moment law {law!r}; known: {', '.join(PASSIVE_LAWS)}")
    q = as_configurations(q)
    beyond = np.zeros(len(q), bool)
    for name, limit in WALKING_RANGE_DEG.items():
        beyond |= np.degrees(q[:, Q_INDEX[name]]) > limit
    if beyond.any():
        log.warning("passive %s: %d of %d frames are beyond hip %g° or knee %g° of flexion, where the law "
                    "flexes the hip instead of resisting flexion (hkf.passive)", law, int(beyond.sum()), len(q),
                    WALKING_RANGE_DEG["hip_flexion"], WALKING_RANGE_DEG["knee_flexion"])
    out = np.zeros((len(q), NV))
    out[:, V_INDEX["hip_flexion"]] = riener_edrich_1999_hip_nm(q[:, Q_INDEX["hip_flexion"]],
                                                              q[:, Q_INDEX["knee_flexion"]])
    return out
