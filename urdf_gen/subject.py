"""Subject description: sex, stature, mass, optional anthropometrics or landmarks.

All values are SI (m, kg). A TOML file may give lengths in metres only; a
height above 3 m is rejected as a likely centimetre value instead of being
converted silently.

TOML layout::

    name = "S01"
    sex = "female"          # "male" or "female"
    height_m = 1.65
    mass_kg = 60.0

    [anthropometrics]       # optional, metres (thesis Table 3-1)
    thigh_length_m = 0.40   # HJC–KJC
    shank_length_m = 0.39   # KJC–AJC
    pelvis_width_m = 0.24   # inter-ASIS distance
    foot_length_m = 0.24    # heel–toe

    [landmarks]             # optional, metres, one common frame (e.g. a static trial)
    right_asis = [0.1, 0.9, 0.12]
    ...

    hip_centre_m = [-0.06, -0.09, 0.09]   # optional: right HJC in the pelvis frame (m)
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import HkfError

SEXES = ("male", "female")
#: Top-level keys of a subject TOML (docs/trial_files.md).
SUBJECT_KEYS = ("name", "sex", "height_m", "mass_kg", "anthropometrics", "landmarks", "hip_centre_m")
ANTHROPOMETRIC_KEYS = ("thigh_length_m", "shank_length_m", "pelvis_width_m", "foot_length_m")
_ANTHRO_RANGE_M = {
    "thigh_length_m": (0.25, 0.65),
    "shank_length_m": (0.25, 0.65),
    "pelvis_width_m": (0.15, 0.45),
    "foot_length_m": (0.15, 0.40),
}


class SubjectError(HkfError):
    """Invalid subject input; the message names the field (and file)."""


def _nearest(key: str, valid) -> str:
    """"did you mean 'X'? " for the closest valid key (difflib), or ""."""
    near = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
    return f"did you mean '{near[0]}'? " if near else ""


@dataclass
class Subject:
    """One participant.

    Attributes
    ----------
    sex : "male" or "female" (selects de Leva 1996 parameters).
    height_m, mass_kg : stature (m) and body mass (kg).
    anthropometrics : dict of the optional lengths in :data:`ANTHROPOMETRIC_KEYS` (m).
    landmarks : dict name → (3,) position (m) in one common frame with Y up,
        names as in ``models/landmarks.csv``; when given, scaling is by
        per-segment similarity (Umeyama 1991) instead of by lengths.
    name : used for the URDF robot name and file names.
    hip_centre_m : optional (3,) right hip joint centre in the pelvis frame
        (x anterior, y superior, z right, origin mid-ASIS; docs/contract.md §1), m, e.g.
        from a static-trial calibration (:meth:`hkf.kinematics.Calibration.subject`).
        With anthropometric scaling the pelvis geometry is scaled about this
        point, so the hip joint sits where it was measured and keeps its
        donor relation to the pelvic muscle attachments. Not combined with
        ``landmarks``, which carry their own ``hip_joint_centre``.
    """

    sex: str
    height_m: float
    mass_kg: float
    anthropometrics: dict = field(default_factory=dict)
    landmarks: dict = field(default_factory=dict)
    name: str = "hkf_subject"
    hip_centre_m: np.ndarray | None = None

    def __post_init__(self):
        self.validate()

    def validate(self, source: str = "subject") -> None:
        """Raise :class:`SubjectError` naming the bad field."""
        if self.sex not in SEXES:
            raise SubjectError(f"{source}: sex must be one of {SEXES}, got {self.sex!r}")
        for key, value, lo, hi, hint in (
            ("height_m", self.height_m, 0.5, 3.0, "height is in metres (e.g. 1.75, not 175)"),
            ("mass_kg", self.mass_kg, 10.0, 400.0, "mass is in kg"),
        ):
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
                raise SubjectError(f"{source}: {key} = {value!r} is outside [{lo}, {hi}]; {hint}")
        for key, value in self.anthropometrics.items():
            if key not in _ANTHRO_RANGE_M:
                raise SubjectError(f"{source}: unknown anthropometric '{key}'; {_nearest(key, ANTHROPOMETRIC_KEYS)}"
                                   f"(known: {', '.join(ANTHROPOMETRIC_KEYS)})")
            lo, hi = _ANTHRO_RANGE_M[key]
            if not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise SubjectError(f"{source}: {key} = {value!r} is outside [{lo}, {hi}] m (metres expected)")
        for key, value in self.landmarks.items():
            p = np.asarray(value, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise SubjectError(f"{source}: landmark '{key}' must be 3 finite numbers (m), got {value!r}")
            if np.max(np.abs(p)) > 10.0:
                raise SubjectError(f"{source}: landmark '{key}' = {value!r} is > 10 m from the origin; metres expected")
        self.landmarks = {k: np.asarray(v, dtype=float) for k, v in self.landmarks.items()}
        if self.hip_centre_m is not None:
            p = np.asarray(self.hip_centre_m, dtype=float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise SubjectError(f"{source}: hip_centre_m must be 3 finite numbers (m), got {self.hip_centre_m!r}")
            if not (np.linalg.norm(p) < 0.3 and p[1] < 0.0 and p[2] > 0.0):
                raise SubjectError(
                    f"{source}: hip_centre_m = {p.tolist()} is not a right hip centre in the pelvis frame "
                    "(expected below (y < 0) and right of (z > 0) mid-ASIS, within 0.3 m; metres)"
                )
            if self.landmarks:
                raise SubjectError(f"{source}: give hip_centre_m or landmarks (with hip_joint_centre), not both")
            self.hip_centre_m = p
        if not self.name.replace("_", "").replace("-", "").isalnum():
            raise SubjectError(f"{source}: name {self.name!r} must be letters, digits, '_' or '-'")

    @classmethod
    def from_toml(cls, path: str | Path) -> "Subject":
        path = Path(path)
        try:
            with open(path, "rb") as f:
                doc = tomllib.load(f)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise SubjectError(f"{path}: cannot read subject file: {exc}") from None
        for key in doc:
            if key not in SUBJECT_KEYS:
                raise SubjectError(f"{path}: unknown key '{key}'; {_nearest(key, SUBJECT_KEYS)}"
                                   f"(known: {', '.join(sorted(SUBJECT_KEYS))})")
        for key in ("sex", "height_m", "mass_kg"):
            if key not in doc:
                raise SubjectError(f"{path}: missing '{key}'")
        try:
            return cls(
                sex=doc["sex"],
                height_m=doc["height_m"],
                mass_kg=doc["mass_kg"],
                anthropometrics=dict(doc.get("anthropometrics", {})),
                landmarks=dict(doc.get("landmarks", {})),
                name=doc.get("name", path.stem),
                hip_centre_m=doc.get("hip_centre_m"),
            )
        except SubjectError as exc:
            raise SubjectError(str(exc).replace("subject:", f"{path}:", 1)) from None

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "sex": self.sex,
            "height_m": self.height_m,
            "mass_kg": self.mass_kg,
            "anthropometrics": dict(self.anthropometrics),
            "landmarks": {k: [float(x) for x in v] for k, v in self.landmarks.items()},
            "hip_centre_m": None if self.hip_centre_m is None else [float(x) for x in self.hip_centre_m],
        }
