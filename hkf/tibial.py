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

import logging
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from .dynamics import InverseDynamicsResult
from .model import HkfModel
from .coordinates import as_configurations
from .muscle_forces import MuscleForces
from .muscles import GEOMETRY_CHUNK_FRAMES, Geometry, muscle_geometry

log = logging.getLogger(__name__)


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


@dataclass
class CompressionRange:
    """Least and greatest tibial compression that the muscles could produce (:func:`compression_range`).

    Attributes
    ----------
    min_n, max_n : (F,) compression −F·y of the femur on the tibia (tibia frame), N; NaN where
        ``feasible`` is False.
    min_bw, max_bw : the same in body weights.
    feasible : (F,) bool: some tensions within the bounds produce the balanced moments exactly.
    min_forces_n : (F, elements) tensions (N) that give ``min_n`` (NaN rows where infeasible).
    """

    min_n: np.ndarray
    max_n: np.ndarray
    min_bw: np.ndarray
    max_bw: np.ndarray
    feasible: np.ndarray
    min_forces_n: np.ndarray


def _pair_rows(pairs: np.ndarray, tolerance: float, max_force_n: np.ndarray):
    """A_ub, b_ub of (1 − t)·a_ref ≤ a_i ≤ (1 + t)·a_ref with a = F / UB (Eq 5.19), in tensions F."""
    k, n = len(pairs), len(max_force_n)
    if k == 0:
        return None, None
    i, ref = pairs[:, 0], pairs[:, 1]
    rows = np.repeat(np.arange(2 * k), 2)
    cols = np.column_stack([i, ref, i, ref]).reshape(-1)
    vals = np.column_stack([1.0 / max_force_n[i], -(1.0 + tolerance) / max_force_n[ref],
                            -1.0 / max_force_n[i], (1.0 - tolerance) / max_force_n[ref]]).reshape(-1)
    return sparse.csr_matrix((vals, (rows, cols)), shape=(2 * k, n)), np.zeros(2 * k)


def compression_range(
    model: HkfModel,
    knee_loads: InverseDynamicsResult,
    muscles: MuscleForces,
    geometry: Geometry,
) -> CompressionRange:
    """Per frame, the least and the greatest tibial compression of any muscle solution of the same problem.

    The static optimization picks one set of tensions by its cost (Eq 5.15); every set with
    0 ≤ F ≤ σ·PCSA, the balanced moments produced exactly (Σ r F = τ, no reserves) and the
    same activation pairs (Eq 5.19) is equally in equilibrium. Compression is linear in F
    (:func:`tibial_contact_force`: −F·y = −(RNEA knee force)·y + Σ F_i·(pull per N)_i·y), so
    its range over that set is two linear programs per frame (HiGHS, via
    :func:`scipy.optimize.linprog`). A measured force outside the range cannot be reached
    by any muscle sharing with this model's geometry and inputs; a static-optimization
    value far above the minimum is the cost function's choice (co-contraction), not
    required by the mechanics (docs/validation.md).

    Parameters
    ----------
    model : the model of ``muscles``.
    knee_loads : the internal inverse-dynamics result the static optimization balanced.
    muscles : :func:`~hkf.muscle_forces.static_optimization` result (balanced moment arms,
        τ, σ and activation pairs are taken from it).
    geometry : :func:`~hkf.muscles.muscle_geometry` of the same frames.
    """
    sol = muscles.solution
    arms, tau = muscles.moment_arms_m, sol.tau_nm  # (F, n, d), (F, d)
    F = len(tau)
    if knee_loads.knee.force.shape != (F, 3) or geometry.knee_force_per_n.shape[0] != F:
        raise ValueError(f"knee_loads, muscles and geometry must have the same frames ({F})")
    ub = model.muscles.max_force_n(muscles.specific_tension_n_per_cm2)
    a_ub, b_ub = _pair_rows(np.asarray(sol.activation_pairs, int).reshape(-1, 2), sol.pair_tolerance, ub)
    bounds = np.column_stack([np.zeros_like(ub), ub])
    rnea = -knee_loads.knee.force[:, 1]
    lo, hi = np.full(F, np.nan), np.full(F, np.nan)
    forces = np.full((F, len(ub)), np.nan)
    c = np.zeros(len(ub))  # compression per N of tension; zero for elements that do not cross the knee
    for f in range(F):
        c[geometry.knee_elements] = geometry.knee_force_per_n[f, :, 1]
        for sign, out in ((1.0, lo), (-1.0, hi)):
            res = linprog(sign * c, A_ub=a_ub, b_ub=b_ub, A_eq=arms[f].T, b_eq=tau[f], bounds=bounds,
                          method="highs")
            if res.status == 0:
                out[f] = rnea[f] + sign * res.fun
                if sign > 0:
                    forces[f] = res.x
            elif res.status != 2:  # 2: infeasible, reported through ``feasible``
                raise RuntimeError(f"compression_range: frame {f}: HiGHS stopped: {res.message}")
    feasible = np.isfinite(lo) & np.isfinite(hi)
    if not feasible.all():
        log.info("compression_range: %d of %d frames have no muscle solution without reserves",
                 int((~feasible).sum()), F)
    bw = model.body_weight_n
    return CompressionRange(lo, hi, lo / bw, hi / bw, feasible, forces)
