"""The normative contact model of thesis chapter 3: Table 3-2 norms and Table 3-4 regressions.

:func:`normative_contact` gives, per posture and sex (or a subject's
anthropometrics), the thigh–calf / heel–gluteal force (N), centre of force (m)
and their ramp with knee flexion (rad) as a :class:`NormativeContact`, whose
per-frame :class:`ThighContact` follows a trial's knee flexion. Data:
``models/contact_norms.csv``, ``models/contact_regressions.csv`` (thesis units,
converted to SI on reading).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from hkf.modeldata import ModelDataError, number, read_table

from .thigh_contact import ThighContact, contact_pairs, knee_flexion_rad

log = logging.getLogger(__name__)

#: High-flexion postures of chapter 3 (Figure 3.2).
POSTURES = ("HS", "FS", "DK", "PK", "DUK", "PUK")
#: Table 3-2 groups.
GROUPS = ("female", "male", "total")
#: Table 3-4 movement-pair model of each posture.
REGRESSION_MODELS = {"HS": "squat", "FS": "squat", "DK": "kneel", "PK": "kneel",
                     "DUK": "unilateral_kneel", "PUK": "unilateral_kneel"}

#: The polycarbonate-sheet protocol (§5.2.4, used in chapter 6) measured on
#: average 34 % more force than the thigh-mounted sensor of Table 3-2 (§5.3.2, Table 5-3).
SHEET_FORCE_FACTOR = 1.34
#: Table 3-1 sample means used as default anthropometrics (m, kg, mm).
TABLE_3_1 = {
    "female": dict(height_m=1.63, mass_kg=61.67, mid_thigh_circumference_m=0.51,
                   distal_thigh_circumference_m=0.39, thigh_skinfold_mm=32.0, shank_length_m=0.37,
                   distal_shank_circumference_m=0.20),
    "male": dict(height_m=1.77, mass_kg=77.15, mid_thigh_circumference_m=0.54,
                 distal_thigh_circumference_m=0.40, thigh_skinfold_mm=19.0, shank_length_m=0.40,
                 distal_shank_circumference_m=0.22),
}


# --- normative model: data ----------------------------------------------------------
def check_posture(name: str, valid=POSTURES) -> str:
    """Posture code in upper case, or a ``ValueError`` listing the valid ones."""
    code = str(name).strip().upper()
    if code not in valid:
        raise ValueError(f"unknown posture {name!r}; valid postures: {', '.join(valid)}")
    return code


@dataclass(frozen=True)
class ContactAnthropometrics:
    """Subject measures for the contact model: Table 3-4 predictors and Figure 3.6 circumferences.

    Definitions of Table 3-1 / §3.2.2: circumferences of the right thigh at 50 %
    (mid) and 90 % (distal) of thigh length from the greater trochanter, of the
    shank at 90 % of shank length from the lateral tibial condyle; shank length
    lateral tibial condyle to malleolus; thigh skinfold at mid-thigh.
    SI (m, kg) except the skinfold, in mm as in the thesis.
    ``defaulted`` names the fields that were not measured (see :meth:`for_subject`).
    """

    height_m: float
    mass_kg: float
    mid_thigh_circumference_m: float
    distal_thigh_circumference_m: float
    distal_shank_circumference_m: float
    shank_length_m: float
    thigh_skinfold_mm: float
    defaulted: tuple = ()

    _RANGES = {
        "height_m": (0.5, 3.0), "mass_kg": (10.0, 400.0), "mid_thigh_circumference_m": (0.2, 1.2),
        "distal_thigh_circumference_m": (0.15, 1.0), "distal_shank_circumference_m": (0.1, 0.6),
        "shank_length_m": (0.2, 0.7), "thigh_skinfold_mm": (0.0, 100.0),
    }

    def __post_init__(self):
        for key, (lo, hi) in self._RANGES.items():
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
                raise ValueError(f"contact anthropometrics: {key} = {value!r} is outside [{lo}, {hi}] (SI; skinfold in mm)")

    @property
    def bmi_kg_m2(self) -> float:
        return self.mass_kg / self.height_m**2

    @classmethod
    def for_subject(cls, subject, **measured) -> "ContactAnthropometrics":
        """From a :class:`~hkf.urdf_gen.subject.Subject` (or an ``HkfModel``) plus measured values.

        Unmeasured values default to the Table 3-1 mean of the subject's sex,
        scaled to the subject: lengths by height ratio, circumferences by
        √((mass/height) / (mass_ref/height_ref)) (cross-sectional area ∝
        mass per unit height); the skinfold is not scaled. ``shank_length_m``
        falls back to the subject's ``anthropometrics["shank_length_m"]``
        (KJC–AJC) before the default.
        """
        subject = getattr(subject, "subject", subject)
        ref = TABLE_3_1[subject.sex]
        length = subject.height_m / ref["height_m"]
        girth = math.sqrt((subject.mass_kg / subject.height_m) / (ref["mass_kg"] / ref["height_m"]))
        scale = {"shank_length_m": length, "mid_thigh_circumference_m": girth,
                 "distal_thigh_circumference_m": girth, "distal_shank_circumference_m": girth, "thigh_skinfold_mm": 1.0}
        unknown = set(measured) - set(scale)
        if unknown:
            raise TypeError(f"unknown contact anthropometrics {sorted(unknown)}; known: {sorted(scale)} "
                            "(height and mass come from the subject)")
        given = {"shank_length_m": subject.anthropometrics.get("shank_length_m"), **measured}
        values, defaulted = {}, []
        for key, factor in scale.items():
            if given.get(key) is not None:
                values[key] = float(given[key])
            else:
                values[key] = ref[key] * factor
                defaulted.append(key)
        return cls(height_m=subject.height_m, mass_kg=subject.mass_kg, defaulted=tuple(defaulted), **values)

    def predictors(self) -> dict:
        """Table 3-4 predictor names → values in the table's units (kg, kg/m², m, mm)."""
        return {
            "mass_kg": self.mass_kg,
            "bmi_kg_m2": self.bmi_kg_m2,
            "mid_thigh_circumference_m": self.mid_thigh_circumference_m,
            "distal_thigh_circumference_m": self.distal_thigh_circumference_m,
            "thigh_skinfold_mm": self.thigh_skinfold_mm,
            "shank_length_m": self.shank_length_m,
            "distal_shank_circumference_m": self.distal_shank_circumference_m,
        }


def thigh_surface_depth(anthropometrics: ContactAnthropometrics) -> float:
    """Distance (m) of the posterior thigh surface (sensor plane) from the femur's long axis (Figure 3.6).

    The sensor plane is parallel to the thigh's frontal plane and passes through
    O, the midpoint of the most posterior points of the mid-thigh (M) and
    distal-thigh (D) circumferences. With circular cross-sections centred on the
    femur axis, M and D lie C/(2π) behind it, so A = (C_mid + C_dst) / (4π).
    """
    a = anthropometrics
    return (a.mid_thigh_circumference_m + a.distal_thigh_circumference_m) / (4.0 * math.pi)


@dataclass(frozen=True)
class NormRow:
    """One row of Table 3-2, in the table's units (deg, N, mm, cm²).

    ``sd`` maps each quantity (``"onset_deg"``, ``"tc_force_n"``, ...) to its SD.
    ``n`` is the group size, ``tc_n`` / ``hg_n`` the participants with TC / HG
    contact (footnotes 1-5); the HG quantities are NaN where ``hg_n`` is 0 ("-").
    The means of TC and HG are over participants with that contact, so
    ``total_force_n`` ≈ TC + HG·hg_n/n.
    """

    posture: str
    group: str
    n: int
    onset_deg: float
    max_angle_deg: float
    total_force_n: float
    tc_n: int
    tc_force_n: float
    tc_cof_mm: float
    tc_area_cm2: float
    hg_n: int
    hg_force_n: float
    hg_cof_mm: float
    hg_area_cm2: float
    sd: dict = field(compare=False)
    source: str = ""


_NORM_COLUMNS = {  # column → (lo, hi) in table units; SD columns are "<name minus unit>_sd_<unit>"
    "onset_deg": (90, 170), "max_angle_deg": (100, 180), "total_force_n": (0, 1000), "tc_force_n": (0, 1000),
    "tc_cof_mm": (0, 300), "tc_area_cm2": (0, 1000), "hg_force_n": (0, 500), "hg_cof_mm": (100, 600),
    "hg_area_cm2": (0, 500),
}


def _sd_column(column: str) -> str:
    stem, unit = column.rsplit("_", 1)
    return f"{stem}_sd_{unit}"


def load_contact_norms(directory=None) -> dict:
    """Table 3-2 from ``models/contact_norms.csv``: (posture, group) → :class:`NormRow`."""
    out = {}
    for row in read_table("contact_norms.csv", directory):
        where = f"{row['_file']}, line {row['_row']}"
        posture, group = row.get("posture", "").strip(), row.get("group", "").strip()
        if posture not in POSTURES or group not in GROUPS:
            raise ModelDataError(f"{where}: posture {posture!r} / group {group!r} not in {POSTURES} / {GROUPS}")
        if (posture, group) in out:
            raise ModelDataError(f"{where}: {posture} {group} listed twice")
        n, tc_n, hg_n = (int(number(row, c, 0, 100)) for c in ("n", "tc_n", "hg_n"))
        if not 0 < tc_n <= n or hg_n > n:
            raise ModelDataError(f"{where}: need 0 < tc_n <= n and hg_n <= n")
        values, sd = {}, {}
        for column, (lo, hi) in _NORM_COLUMNS.items():
            if column.startswith("hg_") and hg_n == 0:
                if row[column].strip() or row[_sd_column(column)].strip():
                    raise ModelDataError(f"{where}: {column} given but hg_n is 0 (no HG contact, '-' in Table 3-2)")
                values[column] = sd[column] = math.nan
                continue
            values[column] = number(row, column, lo, hi)
            sd[column] = number(row, _sd_column(column), 0, hi)
        out[(posture, group)] = NormRow(posture=posture, group=group, n=n, tc_n=tc_n, hg_n=hg_n, sd=sd,
                                        source=row.get("source", "").strip(), **values)
    missing = [(p, g) for p in POSTURES for g in GROUPS if (p, g) not in out]
    if missing:
        raise ModelDataError(f"contact_norms.csv: missing rows {missing}")
    return out


_REGRESSION_TERMS = ("intercept", "mass_kg", "bmi_kg_m2", "mid_thigh_circumference_m", "distal_thigh_circumference_m",
                     "thigh_skinfold_mm", "shank_length_m", "distal_shank_circumference_m", "max_angle_deg")
_REGRESSION_OUTCOMES = {"max_angle_deg": (100, 180), "tc_cof_mm": (-50, 300)}


@dataclass(frozen=True)
class Regression:
    """One Table 3-4 model: outcome = intercept + Σ β·predictor (unstandardised β, table units).

    ``beta`` / ``se`` map terms (``"intercept"``, ``"mass_kg"``, ...,
    ``"max_angle_deg"``) to β and its standard error; ``r``, ``r2`` the fit.
    """

    outcome: str
    model: str
    beta: dict
    se: dict
    r: float
    r2: float
    source: str = ""

    def predict(self, predictors: dict) -> float:
        """Outcome in table units (deg or mm) from predictors in table units."""
        missing = [t for t in self.beta if t != "intercept" and t not in predictors]
        if missing:
            raise KeyError(f"{self.source}: missing predictors {missing}")
        return self.beta["intercept"] + sum(b * predictors[t] for t, b in self.beta.items() if t != "intercept")


def load_contact_regressions(directory=None) -> dict:
    """Table 3-4 from ``models/contact_regressions.csv``: (outcome, model) → :class:`Regression`."""
    rows = {}
    for row in read_table("contact_regressions.csv", directory):
        where = f"{row['_file']}, line {row['_row']}"
        key = (row.get("outcome", "").strip(), row.get("model", "").strip())
        term = row.get("term", "").strip()
        if key[0] not in _REGRESSION_OUTCOMES or key[1] not in set(REGRESSION_MODELS.values()) or term not in _REGRESSION_TERMS:
            raise ModelDataError(f"{where}: unknown outcome/model/term {key + (term,)}")
        entry = rows.setdefault(key, {"beta": {}, "se": {}, "r": number(row, "r", 0, 1), "r2": number(row, "r2", 0, 1),
                                      "source": row.get("source", "").strip()})
        if term in entry["beta"]:
            raise ModelDataError(f"{where}: term {term} listed twice for {key}")
        entry["beta"][term] = number(row, "beta", -1000, 1000)
        entry["se"][term] = number(row, "se", 0, 1000)
    out = {}
    for key, entry in rows.items():
        if "intercept" not in entry["beta"]:
            raise ModelDataError(f"contact_regressions.csv: {key} has no intercept")
        out[key] = Regression(key[0], key[1], **entry)
    missing = [(o, m) for o in _REGRESSION_OUTCOMES for m in set(REGRESSION_MODELS.values()) if (o, m) not in out]
    if missing:
        raise ModelDataError(f"contact_regressions.csv: missing models {missing}")
    return out


def contact_regression(outcome: str, posture: str, anthropometrics: ContactAnthropometrics,
                       max_angle_rad: float | None = None, regressions=None) -> float:
    """Table 3-4 estimate for a posture's movement pair (squat, kneel, unilateral kneel), SI.

    Parameters
    ----------
    outcome : "max_angle" (returns rad) or "tc_cof" (thigh–calf CoF distance from
        the KJC along the femur, returns m).
    posture : HS, FS (squat model), DK, PK (kneel), DUK, PUK (unilateral kneel).
    anthropometrics : the predictors.
    max_angle_rad : the subject's max knee angle, a predictor of the CoF model;
        by default the Table 3-4 max-angle estimate.
    """
    posture = check_posture(posture)
    regressions = load_contact_regressions() if regressions is None else regressions
    group = REGRESSION_MODELS[posture]
    predictors = anthropometrics.predictors()
    if outcome == "max_angle":
        return math.radians(regressions[("max_angle_deg", group)].predict(predictors))
    if outcome == "tc_cof":
        if max_angle_rad is None:
            max_angle_rad = contact_regression("max_angle", posture, anthropometrics, regressions=regressions)
        predictors["max_angle_deg"] = math.degrees(max_angle_rad)
        return 1e-3 * regressions[("tc_cof_mm", group)].predict(predictors)
    raise ValueError(f"unknown regression outcome {outcome!r}; valid: max_angle, tc_cof")


# --- normative model ----------------------------------------------------------------
@dataclass(frozen=True)
class NormativeContact:
    """Normative TC and HG contact of one posture for one subject (docs/contract.md §7, thesis chapter 3).

    Force of each region as a function of knee flexion θ:
    ``F(θ) = F_max · clip((θ − onset) / (max_angle − onset), 0, 1) ** ramp_exponent``,
    i.e. 0 up to the onset angle, rising (linearly by default) to the Table 3-2
    value at the max angle, held beyond it. The thesis reports one onset (TC,
    Figure 3.5); HG uses the same ramp. The centre of force is fixed in the
    thigh: on the posterior thigh surface (depth ``depth_m`` behind the femur
    axis, Figure 3.6) at ``tc_cof_m`` / ``hg_cof_m`` from the KJC along the femur
    (KJC → HJC); the force is normal to the thigh's frontal plane, posterior
    (thigh → calf/heel) on the tibia/foot.

    Attributes are SI; ``provenance`` says where each value comes from.
    """

    posture: str
    group: str
    onset_rad: float
    max_angle_rad: float
    tc_force_n: float
    tc_cof_m: float
    hg_force_n: float
    hg_cof_m: float
    depth_m: float
    total_force_n: float
    tc_area_m2: float
    hg_area_m2: float
    ramp_exponent: float = 1.0
    dataset: str = "thigh_sensor"
    provenance: dict = field(default_factory=dict, compare=False)

    @property
    def regions(self) -> tuple:
        """Regions with contact: thigh_calf, and heel_gluteal where Table 3-2 reports HG force."""
        return ("thigh_calf", "heel_gluteal") if self.hg_force_n > 0 else ("thigh_calf",)

    def ramp(self, knee_flexion_rad) -> np.ndarray:
        """Fraction of the max-angle force at each knee flexion (rad), in [0, 1]."""
        s = (np.asarray(knee_flexion_rad, float) - self.onset_rad) / (self.max_angle_rad - self.onset_rad)
        return np.clip(s, 0.0, 1.0) ** self.ramp_exponent

    def force(self, region: str, knee_flexion_rad) -> np.ndarray:
        """Contact force magnitude (N) of a region at knee flexion angles (rad)."""
        peak = {"thigh_calf": self.tc_force_n, "heel_gluteal": self.hg_force_n}
        if region not in peak:
            raise ValueError(f"unknown region {region!r}; valid: {', '.join(peak)}")
        return peak[region] * self.ramp(knee_flexion_rad)

    def normal(self, model) -> np.ndarray:
        """(3,) unit normal in the femur frame: posterior, perpendicular to the femur axis, in the sagittal plane."""
        axis = self._axis(model)
        anterior = np.array([1.0, 0.0, 0.0]) - axis[0] * axis
        return -anterior / np.linalg.norm(anterior)

    def centre(self, model, region: str) -> np.ndarray:
        """(3,) centre of force in the femur frame (m): KJC + distance·axis + depth·normal."""
        distance = {"thigh_calf": self.tc_cof_m, "heel_gluteal": self.hg_cof_m}[region]
        body, kjc = model.spec.landmarks["knee_joint_centre"]
        if body != "femur":
            raise ValueError("landmark knee_joint_centre must be on the femur")
        return np.asarray(kjc, float) + distance * self._axis(model) + self.depth_m * self.normal(model)

    @staticmethod
    def _axis(model) -> np.ndarray:
        """Unit femur long axis KJC → HJC in the femur frame (origin = HJC)."""
        kjc = np.asarray(model.spec.landmarks["knee_joint_centre"][1], float)
        return -kjc / np.linalg.norm(kjc)

    def on_trial(self, model, q) -> list:
        """:class:`ThighContact` of each region on the frames of q (N, 20)."""
        knee = knee_flexion_rad(model, q)
        n = len(knee)
        normal = np.tile(self.normal(model), (n, 1))
        source = f"normative {self.posture} {self.group} ({self.dataset})"
        return [ThighContact(region, self.force(region, knee), np.tile(self.centre(model, region), (n, 1)), normal, source)
                for region in self.regions]

    def pairs(self, model, q) -> list:
        """Intersegmental pairs (femur ↔ tibia, femur ↔ foot) for ``inverse_dynamics``."""
        return contact_pairs(model, q, self.on_trial(model, q))


def normative_contact(
    subject,
    posture: str,
    *,
    group: str | None = None,
    anthropometrics: ContactAnthropometrics | None = None,
    regression: bool = False,
    dataset: str = "thigh_sensor",
    heel_gluteal: str = "table",
    ramp_exponent: float = 1.0,
    norms=None,
) -> NormativeContact:
    """Normative intersegmental contact for a subject and posture (Table 3-2, optionally Table 3-4).

    Parameters
    ----------
    subject : :class:`~hkf.model.HkfModel` or :class:`~hkf.urdf_gen.subject.Subject`.
    posture : HS, FS, DK, PK, DUK or PUK (Figure 3.2).
    group : Table 3-2 group "female", "male" or "total"; default the subject's sex.
    anthropometrics : measured circumferences etc.; default
        :meth:`ContactAnthropometrics.for_subject` (Table 3-1 means scaled to
        the subject). They set the depth of the CoF (Figure 3.6) and, with
        ``regression``, the predictors.
    regression : take the max angle and the TC CoF distance from the Table 3-4
        movement-pair regressions instead of the Table 3-2 means (onset, forces,
        HG CoF and areas stay Table 3-2).
    dataset : "thigh_sensor" (default): Table 3-2 as published, the
        thigh-mounted Tekscan 3005E of chapter 3 (n = 58, masked); "sheet":
        forces × :data:`SHEET_FORCE_FACTOR` (1.34), the average excess of the
        polycarbonate-sheet protocol of §5.2.4 that chapter 6 used (§5.3.2,
        Table 5-3); angles and CoF are not adjusted.
    heel_gluteal : "table" (default): the Table 3-2 HG force, the mean of the
        participants who had HG contact; "expected": that mean × hg_n / n, so
        that TC + HG reproduces the Table 3-2 total force; "none": no HG.
    ramp_exponent : shape of the onset → max-angle force ramp (1 = linear in knee angle).
    norms : preloaded :func:`load_contact_norms` (default: read the file).
    """
    posture = check_posture(posture)
    subject_data = getattr(subject, "subject", subject)
    group = subject_data.sex if group is None else group
    if group not in GROUPS:
        raise ValueError(f"unknown group {group!r}; valid: {', '.join(GROUPS)}")
    if dataset not in ("thigh_sensor", "sheet"):
        raise ValueError(f"unknown dataset {dataset!r}; valid: thigh_sensor, sheet")
    if heel_gluteal not in ("table", "expected", "none"):
        raise ValueError(f"unknown heel_gluteal option {heel_gluteal!r}; valid: table, expected, none")
    if not ramp_exponent > 0:
        raise ValueError(f"ramp_exponent must be > 0, got {ramp_exponent}")
    row = (load_contact_norms() if norms is None else norms)[(posture, group)]
    anthropometrics = ContactAnthropometrics.for_subject(subject_data) if anthropometrics is None else anthropometrics
    table = f"{row.source} (thigh-mounted sensor, chapter 3)"
    provenance = {key: table for key in ("onset", "max_angle", "tc_force", "tc_cof", "hg_force", "hg_cof")}
    max_angle = math.radians(row.max_angle_deg)
    tc_cof = 1e-3 * row.tc_cof_mm
    if regression:
        max_angle = contact_regression("max_angle", posture, anthropometrics)
        tc_cof = contact_regression("tc_cof", posture, anthropometrics, max_angle)
        provenance["max_angle"] = provenance["tc_cof"] = f"Table 3-4 {REGRESSION_MODELS[posture]} regression"
    onset = math.radians(row.onset_deg)
    if max_angle <= onset:
        raise ValueError(f"{posture}: max angle {math.degrees(max_angle):.1f}° is not above the onset {row.onset_deg}°")
    factor = SHEET_FORCE_FACTOR if dataset == "sheet" else 1.0
    if dataset == "sheet":
        for key in ("tc_force", "hg_force"):
            provenance[key] += f" × {SHEET_FORCE_FACTOR} (sheet protocol, §5.3.2)"
    hg_force = 0.0 if row.hg_n == 0 or heel_gluteal == "none" else row.hg_force_n * factor
    if heel_gluteal == "expected" and row.hg_n:
        hg_force *= row.hg_n / row.n
        provenance["hg_force"] += f" × {row.hg_n}/{row.n} (share with HG contact)"
    depth = thigh_surface_depth(anthropometrics)
    provenance["depth"] = ("Figure 3.6 from circumferences"
                           + (f" (defaults: Table 3-1 {subject_data.sex} means scaled to the subject for "
                              f"{', '.join(anthropometrics.defaulted)})" if anthropometrics.defaulted else ""))
    return NormativeContact(
        posture=posture,
        group=group,
        onset_rad=onset,
        max_angle_rad=max_angle,
        tc_force_n=row.tc_force_n * factor,
        tc_cof_m=tc_cof,
        hg_force_n=hg_force,
        hg_cof_m=0.0 if math.isnan(row.hg_cof_mm) else 1e-3 * row.hg_cof_mm,
        depth_m=depth,
        total_force_n=row.total_force_n * factor,
        tc_area_m2=1e-4 * row.tc_area_cm2,
        hg_area_m2=0.0 if math.isnan(row.hg_area_cm2) else 1e-4 * row.hg_area_cm2,
        ramp_exponent=ramp_exponent,
        dataset=dataset,
        provenance=provenance,
    )
