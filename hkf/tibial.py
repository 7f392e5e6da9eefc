"""Tibial contact force: what the knee joint carries besides the muscles (docs/contract.md §10).

Free body of the shank subtree (tibia + foot): the RNEA knee load (femur side
onto the shank, tibia frame at the tibia origin) equals the articular contact
force plus the forces of all muscles that cross the knee — each along its path
segment that crosses the joint, the knee extensors through the patellar tendon
(tuberosity → distal patella) with the tendon tension that the patella's
virtual work gives (:func:`hkf.muscles.patellar_tendon_ratio`; the
patellofemoral contact carries the rest). So the femur-on-tibia contact force
is the RNEA knee force minus those muscle forces; the optimiser and this free
body share that one mechanism.

Reported in the tibia frame (thesis Table 6-2 conventions): compression
= −F·y (positive when the femur presses the tibia distally), AP shear = F·x
(anterior +), ML shear = F·z (lateral + for the right leg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import InverseDynamicsResult
from .model import HkfModel
from .coordinates import as_configurations
from .muscles import GEOMETRY_CHUNK_FRAMES, Geometry, muscle_geometry


#: Sign convention of every reported tibial force (headers, summaries, docs/validation.md).
SHEAR_CONVENTION = (
    "femur-on-tibia force in the tibia frame: compression = -F.y (+ compressive), AP = F.x (+ anterior), "
    "ML = F.z (+ lateral); thesis Table 6-2 reports AP and ML of the force on the femur (= -AP, -ML here)"
)


@dataclass
class TibialContactForce:
    """Femur-on-tibia contact force per frame.

    Attributes
    ----------
    force_n : (F, 3) contact force on the tibia, tibia frame (x anterior, y
        proximal, z lateral), N.
    compression_n, ap_shear_n, ml_shear_n : (F,) −F·y, F·x, F·z (N).
    compression_bw, ap_shear_bw, ml_shear_bw : the same in body weights.
    residual_moment_nm : (F, 3) moment about the tibia origin (tibia frame) that
        the contact must carry: RNEA knee moment minus the muscles' moments. Its
        generalized forces on the balanced knee rotations are the static
        optimization's reserves (the extensors' moments are the same in both);
        on unbalanced ones it is the joint's own moment (ligaments, condyles).
    muscle_force_on_tibia_n : (F, 3) summed muscle force on the shank, tibia frame.
    """

    force_n: np.ndarray
    compression_n: np.ndarray
    ap_shear_n: np.ndarray
    ml_shear_n: np.ndarray
    compression_bw: np.ndarray
    ap_shear_bw: np.ndarray
    ml_shear_bw: np.ndarray
    residual_moment_nm: np.ndarray
    muscle_force_on_tibia_n: np.ndarray


def tibial_contact_force(
    model: HkfModel,
    q: np.ndarray,
    knee_loads: InverseDynamicsResult,
    muscle_forces_n: np.ndarray,
    geometry: Geometry | None = None,
) -> TibialContactForce:
    """Tibial contact force from the RNEA knee load and the muscle forces.

    Parameters
    ----------
    model : HkfModel
    q : (F, 20) configurations of the frames.
    knee_loads : internal inverse-dynamics result of the same frames (its
        ``knee.force`` / ``knee.moment`` in the tibia frame at the tibia origin).
    muscle_forces_n : (F, elements) tensions (N, ≥ 0).
    geometry : :func:`~hkf.muscles.muscle_geometry` of q if already computed
        (its knee-crossing lines depend on the geometry only, e.g. shared by two
        contact conditions).
    """
    q = as_configurations(q)
    F = len(q)
    if not isinstance(knee_loads, InverseDynamicsResult) or knee_loads.external:
        raise ValueError("tibial_contact_force needs the internal, SI inverse-dynamics result")
    if knee_loads.knee.force.shape != (F, 3):
        raise ValueError(f"inverse-dynamics result has {len(knee_loads.knee.force)} frames, q has {F}")
    forces = np.asarray(muscle_forces_n, float)
    if forces.shape != (F, model.muscles.n_elements):
        raise ValueError(f"muscle_forces_n must have shape ({F}, {model.muscles.n_elements}), got {forces.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(forces), axis=1))
    if bad.size:
        raise ValueError(f"muscle_forces_n has non-finite values in frame(s) {bad[:10].tolist()}")

    geometry = muscle_geometry(model, q, coordinates=()) if geometry is None else geometry
    point, force_per_n = geometry.knee_point_m, geometry.knee_force_per_n  # tibia frame, knee-crossing elements
    crossing = forces[:, geometry.knee_elements]  # the other elements do not pull the shank
    muscle_force, muscle_moment = np.empty((F, 3)), np.empty((F, 3))
    for i in range(0, F, GEOMETRY_CHUNK_FRAMES):  # bounded (chunk, k, 3) intermediates
        part = slice(i, i + GEOMETRY_CHUNK_FRAMES)
        per_muscle = crossing[part, :, None] * force_per_n[part]  # force of each muscle on the shank
        muscle_force[part] = per_muscle.sum(1)
        muscle_moment[part] = np.cross(point[part], per_muscle).sum(1)
    contact = knee_loads.knee.force - muscle_force
    residual = knee_loads.knee.moment - muscle_moment
    bw = model.body_weight_n
    comp, ap, ml = -contact[:, 1], contact[:, 0], contact[:, 2]
    return TibialContactForce(
        force_n=contact,
        compression_n=comp,
        ap_shear_n=ap,
        ml_shear_n=ml,
        compression_bw=comp / bw,
        ap_shear_bw=ap / bw,
        ml_shear_bw=ml / bw,
        residual_moment_nm=residual,
        muscle_force_on_tibia_n=muscle_force,
    )
