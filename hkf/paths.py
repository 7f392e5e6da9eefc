"""Muscle path topology of a model: which points, on which bodies, form which segments (docs/contract.md §8).

Fixed per model (Pinocchio's *model* side): :func:`muscle_paths` flattens the
spec's per-element paths, the femoral wrap sphere, the wrap cylinders and the
patella table into index arrays for vectorised evaluation over frames
(:mod:`hkf.muscles`). Points in body frames (patella points in the patella
frame), m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

BODY_INDEX = {"pelvis": 0, "femur": 1, "tibia": 2, "foot": 3, "patella": 4}
_PROXIMAL_OF_KNEE = {0, 1}  # pelvis, femur


@dataclass(frozen=True)
class MusclePaths:
    """Fixed path topology of a model, flattened for vectorised evaluation.

    Points are numbered 0..P−1 (all elements' path points, then one wrap-sphere
    centre per sphere-wrapping element, then two femur-fixed points per
    cylinder-wrapping element: the centre C and C + radius·axis, which carry
    the cylinder's reaction); segments join consecutive points of an element.
    """

    point_body: np.ndarray  # (P,) index into BODY_INDEX order
    point_local: np.ndarray  # (P, 3) m, body frame (patella frame for patella points)
    seg_a: np.ndarray  # (S,) first point of each segment
    seg_b: np.ndarray  # (S,) second point
    seg_element: np.ndarray  # (S,) element of each segment
    wrap_seg: np.ndarray  # (W,) segment indices that may wrap the femoral sphere
    wrap_centre_point: np.ndarray  # (W,) point index of the sphere centre for each
    wrap_radius_m: float
    n_elements: int
    to_elements: sp.csr_matrix  # (n, P) sums point quantities per element
    seg_to_elements: sp.csr_matrix  # (n, S) sums segment quantities per element
    knee_cross_seg: np.ndarray  # (n,) segment that crosses the knee, −1 if none
    patella_table: tuple  # (angles, distal (n,3), tilt (n,))
    tuberosity_m: np.ndarray  # (3,) tibia frame
    # Wrap cylinders (docs/contract.md §8, models/wrap_surfaces.csv), one row per wrapping element:
    cyl_seg: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (K,) segment that may wrap
    cyl_centre_point: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (K,) point C on the axis
    cyl_axis_point: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (K,) point C + radius·axis
    cyl_radius_m: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,)
    cyl_sense: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) ±1 about the axis


def muscle_paths(spec) -> MusclePaths:
    """The :class:`MusclePaths` of a model spec (:class:`hkf.urdf_gen.spec.ModelSpec`: muscles, wraps, patella).

    Built once per model (:attr:`hkf.model.HkfModel.paths`); raises ``ValueError``
    for a path that crosses the knee twice or a wrap surface without its segment.
    """
    m = spec.muscles
    body, local, elem_of_point = [], [], []
    seg_a, seg_b, seg_el, wrap_seg, knee_cross, hip_cross = [], [], [], [], [], []
    for e, path in enumerate(m.paths):
        start = len(body)
        for b, p in path:
            body.append(BODY_INDEX[b])
            local.append(p)
            elem_of_point.append(e)
        cross = hip = -1
        for k in range(len(path) - 1):
            seg_a.append(start + k)
            seg_b.append(start + k + 1)
            seg_el.append(e)
            if path[k][0] == "pelvis" and path[k + 1][0] != "pelvis":
                hip = len(seg_a) - 1
            prox_a = BODY_INDEX[path[k][0]] in _PROXIMAL_OF_KNEE
            prox_b = BODY_INDEX[path[k + 1][0]] in _PROXIMAL_OF_KNEE
            if prox_a != prox_b:
                if cross >= 0:
                    raise ValueError(f"muscle element '{m.names[e]}' crosses the knee twice")
                cross = len(seg_a) - 1
        knee_cross.append(cross)
        hip_cross.append(hip)
        if m.wraps_femoral_sphere[e]:
            wrap_seg.append(cross)  # the segment into the patella
    centres = []
    for s in wrap_seg:
        centres.append(len(body))
        body.append(BODY_INDEX["femur"])
        local.append(spec.wrap_centre_m)
        elem_of_point.append(seg_el[s])
    cyl_seg, cyl_c, cyl_a, cyl_r, cyl_s = [], [], [], [], []
    for cyl in spec.wrap_cylinders:
        # A pelvis cylinder takes the segment that leaves the pelvis (crosses the
        # hip), a femur one the segment that crosses the knee.
        crossing, joint = (hip_cross, "hip") if cyl.body == "pelvis" else (knee_cross, "knee")
        for e in cyl.elements:
            s = crossing[e]
            if s < 0 or s in wrap_seg or s in cyl_seg:
                raise ValueError(f"'{m.names[e]}' cannot wrap cylinder '{cyl.name}': its {joint}-crossing "
                                 "segment is missing or already wraps a surface")
            cyl_seg.append(s)
            for store, p in ((cyl_c, cyl.centre_m), (cyl_a, cyl.centre_m + cyl.radius_m * cyl.axis)):
                store.append(len(body))
                body.append(BODY_INDEX[cyl.body])
                local.append(p)
                elem_of_point.append(e)
            cyl_r.append(cyl.radius_m)
            cyl_s.append(cyl.sense)
    P = len(body)
    to_elements = sp.csr_matrix((np.ones(P), (np.array(elem_of_point), np.arange(P))), shape=(m.n_elements, P))
    pat = spec.patella
    paths = MusclePaths(
        point_body=np.array(body),
        point_local=np.array(local, dtype=float),
        seg_a=np.array(seg_a),
        seg_b=np.array(seg_b),
        seg_element=np.array(seg_el),
        wrap_seg=np.array(wrap_seg, dtype=int),
        wrap_centre_point=np.array(centres, dtype=int),
        wrap_radius_m=float(spec.wrap_radius_m),
        n_elements=m.n_elements,
        to_elements=to_elements,
        seg_to_elements=sp.csr_matrix(
            (np.ones(len(seg_el)), (np.array(seg_el), np.arange(len(seg_el)))), shape=(m.n_elements, len(seg_el))
        ),
        knee_cross_seg=np.array(knee_cross),
        patella_table=(pat.knee_flexion_rad, pat.distal_m, pat.tilt_rad),
        tuberosity_m=np.asarray(pat.tuberosity_m, float),
        cyl_seg=np.array(cyl_seg, dtype=int),
        cyl_centre_point=np.array(cyl_c, dtype=int),
        cyl_axis_point=np.array(cyl_a, dtype=int),
        cyl_radius_m=np.array(cyl_r, dtype=float),
        cyl_sense=np.array(cyl_s, dtype=float),
    )
    return paths
