"""The fixed model of one subject: Pinocchio model, muscle geometry, subject data.

:class:`HkfModel` is what stays fixed across frames (Pinocchio's *model*); the
algorithms take it plus per-frame arrays. The configuration
layout (q, v, joints, the knee rollback law) is :mod:`hkf.coordinates`.
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .coordinates import (
    BODY_LINKS, COORDINATES, JOINTS, KNEE_TRANSLATION, NQ, NV, Q_INDEX, ROTATIONAL_COORDINATES, V_INDEX,
    apply_knee_rollback,
)
from .modeldata import load_donor_model
from .paths import MusclePaths, muscle_paths
from .urdf_gen.build import build_model_spec
from .urdf_gen.spec import ModelSpec, sidecar_path
from .urdf_gen.subject import Subject, SubjectError
from .urdf_gen.urdf import urdf_xml

log = logging.getLogger(__name__)

GRAVITY = np.array([0.0, -9.81, 0.0])  # m/s², lab frame Y up (docs/contract.md §1)
STANDARD_GRAVITY = 9.81


@dataclass
class HkfModel:
    """One subject's model.

    Attributes
    ----------
    pin_model : pinocchio.Model with a free-flyer root, gravity (0, −9.81, 0).
    spec : the URDF sidecar content (muscles, landmarks, patella, wrap sphere).
    urdf_path : file it was loaded from, or None when built in memory.
    body_frame_ids : body name → Pinocchio frame id (pelvis, femur, tibia, foot).
    body_joint_ids : body name → id of the joint whose frame is the body frame.
    q_index, v_index : coordinate name → index in q / v (:data:`hkf.coordinates.Q_INDEX`,
        :data:`~hkf.coordinates.V_INDEX`, checked against the Pinocchio model).
    paths : the muscle path topology (:func:`hkf.paths.muscle_paths` of ``spec``).
    """

    pin_model: pin.Model
    spec: ModelSpec
    urdf_path: Path | None
    body_frame_ids: dict
    body_joint_ids: dict
    q_index: dict
    v_index: dict
    paths: MusclePaths

    @classmethod
    def from_spec(cls, spec: ModelSpec, urdf_text: str | None = None, urdf_path: Path | None = None) -> "HkfModel":
        text = urdf_text if urdf_text is not None else urdf_xml(spec)
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
        where = urdf_path or "generated URDF"
        names = list(model.names)[2:]
        if model.nq != NQ or model.nv != NV or tuple(names) != COORDINATES:
            raise ValueError(
                f"{where}: expected nq={NQ}, nv={NV} and joints {COORDINATES}, "
                f"got nq={model.nq}, nv={model.nv}, joints {tuple(names)}"
            )
        model.gravity = pin.Motion(GRAVITY, np.zeros(3))
        frame_ids = {}
        for body in BODY_LINKS:
            if not model.existBodyName(body):
                raise ValueError(f"{where}: no link named '{body}'")
            frame_ids[body] = model.getBodyId(body)
        joint_ids = {b: model.frames[f].parentJoint for b, f in frame_ids.items()}
        q_index = {n: model.idx_qs[model.getJointId(n)] for n in COORDINATES}
        v_index = {n: model.idx_vs[model.getJointId(n)] for n in COORDINATES}
        if q_index != Q_INDEX or v_index != V_INDEX:
            raise ValueError(f"{where}: joints are not in the q/v order of hkf.coordinates")
        return cls(model, spec, urdf_path, frame_ids, joint_ids, q_index, v_index, muscle_paths(spec))

    # --- subject -------------------------------------------------------------
    @property
    def subject(self) -> Subject:
        return self.spec.subject

    @property
    def body_weight_n(self) -> float:
        """Body weight (N) used for %BW normalisation: mass × 9.81 m/s²."""
        return self.subject.mass_kg * STANDARD_GRAVITY

    @property
    def muscles(self):
        return self.spec.muscles

    # --- configurations ------------------------------------------------------
    def neutral_q(self) -> np.ndarray:
        """(20,) pelvis at the lab origin, identity orientation, all coordinates 0."""
        return pin.neutral(self.pin_model)

    def q_from_coordinates(
        self,
        coordinates: dict,
        degrees: bool = False,
        pelvis_position_m=None,
        pelvis_quaternion_xyzw=None,
        knee_translation_from_flexion: bool = True,
    ) -> np.ndarray:
        """q array (frames, 20) or (20,) from named coordinates.

        Parameters
        ----------
        coordinates : dict name → scalar or (frames,) array; names from
            :data:`COORDINATES`, missing ones are 0. Angles in degrees if
            ``degrees`` else rad; translations always in m.
        pelvis_position_m : (3,) or (frames, 3) mid-ASIS in the lab (default 0).
        pelvis_quaternion_xyzw : (4,) or (frames, 4) pelvis orientation (default identity).
        knee_translation_from_flexion : set ``knee_anterior`` from ``knee_flexion`` by the
            rollback law (:func:`hkf.coordinates.apply_knee_rollback`); passing
            ``knee_anterior`` as well is an error.
        """
        unknown = set(coordinates) - set(COORDINATES)
        if unknown:
            raise KeyError(f"unknown coordinates {sorted(unknown)}; known: {COORDINATES}")
        if knee_translation_from_flexion and KNEE_TRANSLATION in coordinates:
            raise ValueError(f"{KNEE_TRANSLATION} is set from knee_flexion; pass knee_translation_from_flexion=False "
                             "to give it")
        arrays = {k: np.asarray(v, float) for k, v in coordinates.items()}
        try:
            shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
        except ValueError:
            raise ValueError(f"coordinate arrays have incompatible shapes: { {k: a.shape for k, a in arrays.items()} }") from None
        q = np.tile(self.neutral_q(), shape + (1,)) if shape else self.neutral_q()
        for name, value in arrays.items():
            if not np.all(np.isfinite(value)):
                raise ValueError(f"coordinate '{name}' has non-finite values")
            rad = np.radians(value) if degrees and name in ROTATIONAL_COORDINATES else value
            q[..., self.q_index[name]] = rad
        if knee_translation_from_flexion:
            apply_knee_rollback(q)
        if pelvis_position_m is not None:
            q[..., 0:3] = pelvis_position_m
        if pelvis_quaternion_xyzw is not None:
            quat = np.asarray(pelvis_quaternion_xyzw, float)
            q[..., 3:7] = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
        return q

    def q_reference(self, coordinates: dict | None = None, degrees: bool = False, **kwargs) -> np.ndarray:
        """Like :meth:`q_from_coordinates`, but unspecified adduction/rotation angles
        take the source pose's values (``spec.reference_pose_rad``) instead of 0.

        Appendix F frames put e.g. the tibial torsion into ``knee_rotation`` (about
        −28° for the generic model), so a flexion-only motion of the anatomical leg
        is this reference with the flexion angles changed.
        """
        coordinates = dict(coordinates or {})
        for name, value in self.spec.reference_pose_rad.items():
            if name.endswith(("_adduction", "_rotation")) and name not in coordinates:
                coordinates[name] = np.degrees(value) if degrees else value
        return self.q_from_coordinates(coordinates, degrees=degrees, **kwargs)

    def coordinates_from_q(self, q: np.ndarray, degrees: bool = False) -> dict:
        """Named coordinates from q (frames, 20) or (20,); angles in degrees if asked."""
        q = np.asarray(q, float)
        out = {}
        for name in COORDINATES:
            value = q[..., self.q_index[name]]
            out[name] = np.degrees(value) if degrees and name in ROTATIONAL_COORDINATES else value.copy()
        return out

    def limit_violations(self, q: np.ndarray) -> dict:
        """Coordinates outside their documented limits → frame indices (validation, never clamping)."""
        q = np.atleast_2d(q)
        out = {}
        for joint in JOINTS:
            value = q[:, self.q_index[joint.name]]
            bad = np.flatnonzero((value < joint.lower - 1e-12) | (value > joint.upper + 1e-12))
            if bad.size:
                out[joint.name] = bad
        return out


def load_model(urdf_path: str | Path) -> HkfModel:
    """Load a URDF written by ``hkf urdf`` (and its ``.hkf.json`` sidecar).

    The Pinocchio model gets a free-flyer root (``root_joint``) and gravity
    (0, −9.81, 0) m/s²; ``knee_anterior`` stays its own DoF (docs/contract.md §2).
    """
    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise FileNotFoundError(f"{urdf_path}: URDF not found")
    side = sidecar_path(urdf_path)
    if not side.is_file():
        raise FileNotFoundError(f"{side}: sidecar with the muscle geometry not found next to {urdf_path.name}")
    spec = ModelSpec.from_json(side.read_text(encoding="utf-8"), source=str(side))
    return HkfModel.from_spec(spec, urdf_text=urdf_path.read_text(encoding="utf-8"), urdf_path=urdf_path)


# de Leva (1996) sample means: the "generic" subjects of each sex.
GENERIC_SUBJECTS = {"male": {"height_m": 1.741, "mass_kg": 73.0}, "female": {"height_m": 1.735, "mass_kg": 61.9}}


def build_model(subject: Subject | None = None, **subject_fields) -> HkfModel:
    """Scale the generic model to a subject and build it in memory (no files).

    ``build_model()`` is the generic male, ``build_model(sex="female")`` the
    generic female (de Leva's 1996 mean stature and mass, :data:`GENERIC_SUBJECTS`);
    other keyword arguments are :class:`~hkf.urdf_gen.subject.Subject` fields.
    """
    if subject is None:
        known = [f.name for f in dataclasses.fields(Subject)]
        for key in subject_fields:
            if key not in known:
                near = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
                raise SubjectError(f"build_model: unknown subject field {key!r}; "
                                   + (f"did you mean {near[0]!r}? " if near else "") + f"(fields: {', '.join(known)})")
        sex = subject_fields.get("sex", "male")
        fields = {"sex": sex, **GENERIC_SUBJECTS.get(sex, {}), "name": f"generic_{sex}"}
        fields.update(subject_fields)
        subject = Subject(**fields)
    elif subject_fields:
        raise TypeError("give either a Subject or its fields, not both")
    return HkfModel.from_spec(build_model_spec(subject, load_donor_model()))
