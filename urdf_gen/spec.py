"""The subject-scaled model description written as URDF + JSON sidecar.

:class:`ModelSpec` holds what a URDF cannot: muscle paths in body frames and
per-element parameters, landmarks, the patella table, the wrap sphere, the
wrap cylinders and the scaling report. Units SI, points in body frames (x anterior, y superior,
z right; origins at the proximal joint centre).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .inertia import BodyInertia
from .subject import Subject

SIDECAR_SUFFIX = ".hkf.json"
SIDECAR_VERSION = 1


@dataclass
class MuscleGeometry:
    """Muscle elements in body frames.

    Attributes
    ----------
    names, partition_names, muscle_names : element / partition / muscle names.
    partition_index, muscle_index : (n,) int, element → partition / muscle.
    paths : per element, the list of (body, (3,) point m) from origin through
        the via points to the insertion; body in pelvis, femur, tibia, foot,
        patella (patella points are in the patella frame, see ``PatellaSpec``).
    wraps_femoral_sphere : (n,) bool, knee extensors that wrap the femoral sphere.
    pcsa_m2, fibre_length_m, pennation_rad, tendon_pcsa_m2 : (n,) element parameters
        (element PCSA = partition PCSA / elements in partition).
    """

    names: list
    partition_names: list
    muscle_names: list
    partition_index: np.ndarray
    muscle_index: np.ndarray
    paths: list
    wraps_femoral_sphere: np.ndarray
    pcsa_m2: np.ndarray
    fibre_length_m: np.ndarray
    pennation_rad: np.ndarray
    tendon_pcsa_m2: np.ndarray

    @property
    def n_elements(self) -> int:
        return len(self.names)

    def max_force_n(self, specific_tension_n_per_cm2: float = 30.0) -> np.ndarray:
        """(n,) maximal element force σ·PCSA (N), σ in N/cm² (default 30, Table 5-4)."""
        if not specific_tension_n_per_cm2 > 0:
            raise ValueError(f"specific tension must be > 0 N/cm², got {specific_tension_n_per_cm2}")
        return specific_tension_n_per_cm2 * 1e4 * self.pcsa_m2


@dataclass
class PatellaSpec:
    """Patella pose in the tibia frame vs knee flexion (table rows, cubic spline between, docs/contract.md §8).

    The patella frame has its origin at the distal pole ``distal_m(θ)`` and is
    the tibia frame rotated by ``tilt_rad(θ)`` about z; ``tuberosity_m`` is the
    tibial tuberosity in the tibia frame (patellar tendon insertion).
    """

    knee_flexion_rad: np.ndarray
    distal_m: np.ndarray
    tilt_rad: np.ndarray
    tuberosity_m: np.ndarray


@dataclass
class WrapCylinder:
    """A muscle-wrapping cylinder fixed in a body (docs/contract.md §8, ``models/wrap_surfaces.csv``).

    ``centre_m`` (a point on the axis) and the unit ``axis`` are in the body
    frame (m); ``sense`` (+1/−1) is the rotational sense about ``axis`` (right
    hand) in which the wrapped path goes from origin to insertion, the side the
    cylinder constrains; ``elements`` are the indices of the elements that wrap
    it (on their knee-crossing segment, or hip-crossing for a pelvis cylinder).
    """

    name: str
    body: str
    centre_m: np.ndarray
    axis: np.ndarray
    radius_m: float
    sense: int
    elements: list


@dataclass
class ModelSpec:
    """Everything needed to write and reload one subject's model."""

    subject: Subject
    scaling_method: str
    scale_factors: dict  # body → (3,) axis factors or similarity scale
    fit_residuals_m: dict  # body → RMS landmark residual (landmark method)
    joint_origins_m: dict  # hkf.coordinates.JOINT_CENTRE_COORDINATES → centre (3,) m in the proximal body
    inertias: dict  # body → BodyInertia
    landmarks: dict  # name → (body, (3,) m)
    muscles: MuscleGeometry
    patella: PatellaSpec
    wrap_centre_m: np.ndarray  # femur frame
    wrap_radius_m: float
    reference_pose_rad: dict = field(default_factory=dict)  # coordinate → value in the source/static pose
    notes: list = field(default_factory=list)
    wrap_cylinders: list = field(default_factory=list)  # WrapCylinder, flexor paths over the condyles
    # Rotation (3, 3) of the ankle rotations' frame in the tibia frame: the subject's malleolar
    # (ankle-side) tibia frame relative to the knee-aligned one, i.e. the difference of tibial
    # torsion and alignment from the donor's (:func:`~hkf.urdf_gen.build.with_tibial_torsion`);
    # identity for a model not aligned to a static trial.
    ankle_frame_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def to_json(self) -> str:
        def arr(a):
            return np.asarray(a, float).tolist()

        m = self.muscles
        doc = {
            "hkf_sidecar_version": SIDECAR_VERSION,
            "units": "SI (m, kg, rad); points in body frames: x anterior, y superior, z right",
            "subject": self.subject.to_dict(),
            "scaling": {
                "method": self.scaling_method,
                "scale_factors": {k: arr(v) for k, v in self.scale_factors.items()},
                "fit_residuals_m": self.fit_residuals_m,
            },
            "joint_origins_m": {k: arr(v) for k, v in self.joint_origins_m.items()},
            "inertias": {
                k: {"mass_kg": v.mass_kg, "com_m": arr(v.com_m), "inertia_kgm2": arr(v.inertia_kgm2)}
                for k, v in self.inertias.items()
            },
            "landmarks": {k: {"body": b, "point_m": arr(p)} for k, (b, p) in self.landmarks.items()},
            "muscles": {
                "partition_names": m.partition_names,
                "muscle_names": m.muscle_names,
                "elements": [
                    {
                        "name": m.names[i],
                        "partition": int(m.partition_index[i]),
                        "muscle": int(m.muscle_index[i]),
                        "path": [{"body": b, "point_m": arr(p)} for b, p in m.paths[i]],
                        "wraps_femoral_sphere": bool(m.wraps_femoral_sphere[i]),
                        "pcsa_m2": float(m.pcsa_m2[i]),
                        "fibre_length_m": float(m.fibre_length_m[i]),
                        "pennation_rad": float(m.pennation_rad[i]),
                        "tendon_pcsa_m2": float(m.tendon_pcsa_m2[i]),
                    }
                    for i in range(m.n_elements)
                ],
            },
            "patella": {
                "knee_flexion_rad": arr(self.patella.knee_flexion_rad),
                "distal_m": arr(self.patella.distal_m),
                "tilt_rad": arr(self.patella.tilt_rad),
                "tuberosity_m": arr(self.patella.tuberosity_m),
            },
            "wrap_sphere": {"body": "femur", "centre_m": arr(self.wrap_centre_m), "radius_m": self.wrap_radius_m},
            "reference_pose_rad": {k: float(v) for k, v in self.reference_pose_rad.items()},
            "notes": self.notes,
            "wrap_cylinders": [
                {"name": c.name, "body": c.body, "centre_m": arr(c.centre_m), "axis": arr(c.axis),
                 "radius_m": float(c.radius_m), "sense": int(c.sense), "elements": [int(i) for i in c.elements]}
                for c in self.wrap_cylinders
            ],
            "ankle_frame_rotation": arr(self.ankle_frame_rotation),
        }
        return json.dumps(doc, indent=1)

    @classmethod
    def from_json(cls, text: str, source: str = "sidecar") -> "ModelSpec":
        doc = json.loads(text)
        if doc.get("hkf_sidecar_version") != SIDECAR_VERSION:
            raise ValueError(f"{source}: unsupported sidecar version {doc.get('hkf_sidecar_version')!r}")
        el = doc["muscles"]["elements"]
        muscles = MuscleGeometry(
            names=[e["name"] for e in el],
            partition_names=doc["muscles"]["partition_names"],
            muscle_names=doc["muscles"]["muscle_names"],
            partition_index=np.array([e["partition"] for e in el]),
            muscle_index=np.array([e["muscle"] for e in el]),
            paths=[[(p["body"], np.array(p["point_m"])) for p in e["path"]] for e in el],
            wraps_femoral_sphere=np.array([e["wraps_femoral_sphere"] for e in el]),
            pcsa_m2=np.array([e["pcsa_m2"] for e in el]),
            fibre_length_m=np.array([e["fibre_length_m"] for e in el]),
            pennation_rad=np.array([e["pennation_rad"] for e in el]),
            tendon_pcsa_m2=np.array([e["tendon_pcsa_m2"] for e in el]),
        )
        pat = doc["patella"]
        sc = doc["scaling"]
        return cls(
            subject=Subject(**doc["subject"]),
            scaling_method=sc["method"],
            scale_factors={k: np.array(v) for k, v in sc["scale_factors"].items()},
            fit_residuals_m=sc["fit_residuals_m"],
            joint_origins_m={k: np.array(v) for k, v in doc["joint_origins_m"].items()},
            inertias={
                k: BodyInertia(v["mass_kg"], np.array(v["com_m"]), np.array(v["inertia_kgm2"]))
                for k, v in doc["inertias"].items()
            },
            landmarks={k: (v["body"], np.array(v["point_m"])) for k, v in doc["landmarks"].items()},
            muscles=muscles,
            patella=PatellaSpec(
                np.array(pat["knee_flexion_rad"]), np.array(pat["distal_m"]),
                np.array(pat["tilt_rad"]), np.array(pat["tuberosity_m"]),
            ),
            wrap_centre_m=np.array(doc["wrap_sphere"]["centre_m"]),
            wrap_radius_m=float(doc["wrap_sphere"]["radius_m"]),
            reference_pose_rad=dict(doc.get("reference_pose_rad", {})),
            notes=list(doc.get("notes", [])),
            wrap_cylinders=[
                WrapCylinder(c["name"], c["body"], np.array(c["centre_m"]), np.array(c["axis"]),
                             float(c["radius_m"]), int(c["sense"]), list(c["elements"]))
                for c in doc.get("wrap_cylinders", [])
            ],
            ankle_frame_rotation=np.array(doc.get("ankle_frame_rotation", np.eye(3).tolist()), float),
        )


def sidecar_path(urdf_path: str | Path) -> Path:
    """``DIR/NAME.urdf`` → ``DIR/NAME.hkf.json``."""
    p = Path(urdf_path)
    return p.with_name(p.stem + SIDECAR_SUFFIX)
