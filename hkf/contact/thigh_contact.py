"""Per-frame contact of one region in the thigh frame, the result both contact sources give.

:class:`ThighContact` (force N, centre of force m, unit normal, femur body
frame: origin HJC, x anterior, y proximal, z right) and its
:class:`~hkf.dynamics.IntersegmentalPair` in the lab frame; signs as in
:mod:`hkf.contact`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hkf.dynamics import IntersegmentalPair, joint_placements

#: Contact regions and the body the thigh pushes in each (docs/contract.md §6).
REGIONS = {"thigh_calf": "tibia", "heel_gluteal": "foot"}


def unit_vectors(v: np.ndarray) -> np.ndarray:
    """v (..., 3) scaled to unit length along the last axis."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def femur_pose(model, q):
    """Femur body frame in the lab per frame of q (N, 20): rotation (N, 3, 3) and origin (HJC, m) (N, 3)."""
    q = np.atleast_2d(np.asarray(q, float))
    rotation, translation = joint_placements(model.pin_model, q, [model.body_joint_ids["femur"]])
    return rotation[:, 0], translation[:, 0]


def knee_flexion_rad(model, q) -> np.ndarray:
    """Knee flexion (N,) in rad of q (N, 20) or (20,)."""
    return np.atleast_2d(np.asarray(q, float))[:, model.q_index["knee_flexion"]]


@dataclass
class ThighContact:
    """Contact of one region on every frame of a trial, in the thigh (femur) frame.

    Parameters
    ----------
    region : "thigh_calf" or "heel_gluteal".
    force_n : (N,) normal force magnitude, N, ≥ 0.
    centre_m : (N, 3) centre of force in the femur frame (origin HJC), m.
    normal : (N, 3) unit normal in the femur frame, from the thigh toward the
        calf/heel: the force on the tibia/foot is ``force_n · normal``.
    source : dataset and processing, for messages and reports.
    """

    region: str
    force_n: np.ndarray
    centre_m: np.ndarray
    normal: np.ndarray
    source: str = ""

    @property
    def n_frames(self) -> int:
        return len(self.force_n)

    @property
    def shank_body(self) -> str:
        return REGIONS[self.region]

    def pair(self, model, q) -> IntersegmentalPair:
        """The :class:`~hkf.dynamics.IntersegmentalPair` (lab frame) for a trial's q (N, 20).

        The thigh-frame centre and normal move with the femur pose of each frame;
        +force on the tibia/foot, −force on the femur.
        """
        q = np.atleast_2d(np.asarray(q, float))
        if len(q) != self.n_frames:
            raise ValueError(f"{self.region} contact ({self.source}): {self.n_frames} frames, but q has {len(q)}")
        rotation, translation = femur_pose(model, q)
        point = translation + np.einsum("nij,nj->ni", rotation, self.centre_m)
        force = self.force_n[:, None] * np.einsum("nij,nj->ni", rotation, self.normal)
        make = IntersegmentalPair.thigh_calf if self.region == "thigh_calf" else IntersegmentalPair.heel_gluteal
        pair = make(force, point)
        return replace(pair, name=f"{pair.name} ({self.source})" if self.source else pair.name)


def contact_pairs(model, q, contacts) -> list:
    """Intersegmental pairs of several :class:`ThighContact` for ``inverse_dynamics``."""
    return [c.pair(model, q) for c in contacts]
