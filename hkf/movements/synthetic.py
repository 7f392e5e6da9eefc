"""SYNTHETIC high-flexion trials and level walking (docs/contract.md §11).

* :func:`synthetic_movement` makes a **synthetic** trial — not lab data — of
  one of the postures of Figure 3.2 (HS, FS, DK, PK, DUK, PUK) or level walking
  (WK) for any subject: q, v, a for :func:`~hkf.dynamics.inverse_dynamics`,
  ground and knee-floor reactions, and the normative contact of
  :func:`hkf.contact.normative_contact`, so that examples and tests run
  without a motion lab. Every result carries ``synthetic=True``.

Frames, signs, units: lab frame Y up, floor at y = 0, the subject faces +x
(docs/contract.md §1); SI (s, rad, N, m). Reactions are loads *on the subject*.

How the synthetic postures are built
------------------------------------
The leg moves in its own flexion plane: knee and ankle adduction and rotation
are 0, so the tibia and foot frames turn about the femur's z axis (the knee
flexion axis) only, and the supporting body is placed with that axis along
the lab z axis (horizontal, perpendicular to the direction the subject faces).
The cadaver's reference rotations (:meth:`~hkf.model.HkfModel.q_reference`:
hip rotation −12.9°, knee rotation −27.9° in the Appendix F frames, mostly
tibial torsion) are *not* inherited: with them the kneeling shank lay on the
floor rolled ~40° about its long axis, ~65 % of the knee-floor reaction acted
along tibia z and the external knee rotation moment reached 0.9–1.8 %BW·HT,
where Pollard et al. (2011; thesis §6.4) measured 0.25–0.4 %BW·HT. Knee
rotation 0 is the cadaver's tibia turned ~28° internally on the femur, within
the internal tibial rotation of deep flexion (~20–30° beyond 130°, e.g.
Nakagawa et al. 2000, Johal et al. 2005). So in the kneels the shin (tibia
frame x) points down onto the floor with tibia z horizontal, and in the squats
the feet are flat with the knee flexion axis horizontal. The supporting
body is placed on the floor (the foot for squats, the shank for kneels), the
knee and ankle flexions are prescribed, the femur pose follows from the chain,
the pelvis gets a prescribed sagittal tilt (no roll or yaw), and the hip angles
are the Z-X-Y decomposition of the pelvis → femur rotation (Eq 5.9) — flexion
only, since every frame then turns about the lab z axis. Every posture
variable moves as ``x0 + (x1 − x0)·s(t)`` with s a quintic (minimum-jerk)
0 → 1 → 0 profile: quiet, descent, static plateau, ascent, quiet.

* HS, FS start and end standing. Kneels start and end in tall kneeling (shank
  and foot already on the floor, thigh vertical): the step down onto the knee
  happens below every contact onset (≥ 118°, Table 3-2) and is not synthesised
  (the sheet protocol of §5.2.4 also started DK/PK kneeling).
* Right-leg share of body weight: 50 % in the bilateral postures, 70 % in the
  unilateral kneels ("the majority", §3.2.2); the left leg and the rest of the
  body are not modelled (their load is the pelvis residual of
  :func:`~hkf.dynamics.inverse_dynamics`). The reaction is
  ``share · m · (g + a_pelvis)`` (vertical and the small inertial horizontal part).
* Squats: one foot plate; the CoP stays under the midfoot (FS; halfway between
  heel and metatarsal heads) or moves from the midfoot to under the metatarsal
  heads as the heels rise (HS). The trunk (not modelled) is assumed to lean so
  that the whole-body centre of mass lies over that CoP (static equilibrium).
* Kneels: a knee-floor reaction on the tibia at the tibial tuberosity (1 cm of
  soft tissue in front of it) and a foot reaction under the metatarsal heads
  (toes tucked, DK/DUK) or under the dorsum (PK/PUK). Their split is the lever
  rule that puts the resultant under an estimated centre of mass of the load:
  the model (pelvis + right leg), the left leg mirrored (bilateral kneels
  only) and the head-arms-trunk mass 0.2 × height above mid-ASIS (upright,
  or leaning 30° forward over the left thigh in the unilateral kneels),
  clipped to 10-90 % on the knee. The ankle is held at +5° (toes tucked) or
  −60° (dorsum on the floor). The foot is one rigid body with the toes, so
  the toe tip dips below the floor in HS and DK/DUK (the real toes extend at
  the metatarsophalangeal joints); the reactions act at the metatarsal heads.
* Foot reactions act on the foot's long axis (the vertical plane of the foot
  through heel and toe tip, i.e. under the second ray, where the pressure of
  a loaded forefoot concentrates): "metatarsal heads" is the midpoint of the
  first and fifth heads moved medio-laterally onto that axis (≈ 3 cm medial),
  and the midfoot lies halfway from the heel to it. The CoP is then in the
  leg's flexion plane, and the external knee adduction and rotation moments
  come only from the small off-axis offsets of the tibial tuberosity and of
  the segments' centres of mass.
* WK: one gait cycle repeated, joint angles from textbook sagittal curves
  (Winter 2009 shapes), a double-hump vertical reaction in stance (0-60 % of
  the cycle, 1.1 BW peaks, 0.8 BW valley), braking/propulsion ±0.2 BW, CoP from
  heel to metatarsal heads; the pelvis keeps the stance midfoot still and its
  lowest point on the floor, and in swing follows the mirrored left stance.
  No intersegmental contact (knee flexion stays far below the onsets). Unlike
  the postures, walking keeps the reference adduction/rotation angles of
  :meth:`~hkf.model.HkfModel.q_reference` (the standing anatomy, toe-out
  included): no shank lies on the floor.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from ..contact import POSTURES as CONTACT_POSTURES
from ..contact import NormativeContact, check_posture, normative_contact
from ..coordinates import BODY_LINKS
from ..dynamics import ForcePlate, joint_placements
from ..frames import cardan_zxy
from ..kinematics import tangent_derivatives
from ..model import GRAVITY
from ..motion import Motion
from .phases import Phases

log = logging.getLogger(__name__)

#: Movement codes: the six postures of Figure 3.2 and level walking.
MOVEMENTS = CONTACT_POSTURES + ("WK",)
_KNEE_TISSUE_M = 0.01  # soft tissue in front of the tibial tuberosity (knee-floor contact)
_DORSUM_TISSUE_M = 0.015  # soft tissue over the dorsum of the foot
_UPPER_BODY_COM_HEIGHT = 0.2  # × stature above mid-ASIS, upright trunk (lever-rule estimate)
_KNEE_SHARE_LIMITS = (0.1, 0.9)


# --- posture definitions -----------------------------------------------------------------
@dataclass(frozen=True)
class PostureSpec:
    """Documented choices of one synthetic posture (static-phase values).

    support : "flat_foot", "forefoot" (squats), "kneel_toes" (toes tucked,
        metatarsal heads on the floor) or "kneel_dorsum" (dorsum on the floor).
    right_leg_share : fraction of body weight on the right leg (knee + foot).
    ankle_flexion_deg : static ankle flexion (+ dorsiflexion); for kneels it is
        held through the trial.
    heel_raise_deg : forefoot squat: rotation of the foot about the metatarsal heads.
    pelvis_tilt_deg : static sagittal pelvis tilt in the lab, + anterior
        (deep squats tilt it posteriorly, the unilateral kneels lean forward).
    trunk_lean_deg : forward lean of the (unmodelled) head-arms-trunk in the
        kneels' centre-of-mass estimate (the unilateral kneels lean over the
        forward left thigh, as in the military kneeling position).
    """

    support: str
    right_leg_share: float
    ankle_flexion_deg: float
    heel_raise_deg: float
    pelvis_tilt_deg: float
    trunk_lean_deg: float
    description: str


POSTURE_SPECS = {
    "HS": PostureSpec("forefoot", 0.5, 10.0, 35.0, -10.0, 0.0,
                      "heels-up squat on the forefoot, heels raised 35° about the metatarsal heads"),
    "FS": PostureSpec("flat_foot", 0.5, 35.0, 0.0, -15.0, 0.0, "flatfoot squat, soles flat, 35° ankle dorsiflexion"),
    "DK": PostureSpec("kneel_toes", 0.5, 5.0, 0.0, 0.0, 0.0,
                      "kneeling on both knees, toes tucked (ankle dorsiflexed 5°), sitting back on the heels"),
    "PK": PostureSpec("kneel_dorsum", 0.5, -60.0, 0.0, 0.0, 0.0,
                      "kneeling on both knees, ankles plantarflexed 60° with the dorsum of the foot on the floor"),
    "DUK": PostureSpec("kneel_toes", 0.7, 5.0, 0.0, 10.0, 30.0,
                       "unilateral kneel on the right knee, right toes tucked, left foot forward"),
    "PUK": PostureSpec("kneel_dorsum", 0.7, -60.0, 0.0, 10.0, 30.0,
                       "unilateral kneel on the right knee, right dorsum on the floor, left foot forward"),
}


@dataclass(frozen=True)
class SyntheticMovement(Motion):
    """A SYNTHETIC trial (not measured): a :class:`~hkf.motion.Motion` with its loads.

    Attributes
    ----------
    time_s, rate_hz, q, v, a, source : the :class:`~hkf.motion.Motion` (v, a by
        :func:`~hkf.kinematics.tangent_derivatives`; source "synthetic <posture>").
    name : e.g. "synthetic_DK_female".
    posture : movement code (:data:`MOVEMENTS`).
    sex : the subject's sex.
    wrenches_without_contact : ground (and knee-floor) reactions:
        :class:`~hkf.dynamics.ForcePlate` objects with their body set.
    contact_pairs : intersegmental pairs of the normative contact (empty for WK).
    phases : designed :class:`Phases` (None for WK).
    right_leg_share : fraction of body weight on the right leg (static).
    contact : the :class:`~hkf.contact.NormativeContact` used (None for WK).
    synthetic : always True.
    notes : the modelling choices, in words.
    """

    name: str
    posture: str
    sex: str
    wrenches_without_contact: list
    contact_pairs: list
    phases: Phases | None
    right_leg_share: float
    contact: NormativeContact | None = None
    synthetic: bool = True
    notes: tuple = field(default_factory=tuple)

    @property
    def wrenches_with_contact(self) -> list:
        return list(self.wrenches_without_contact) + list(self.contact_pairs)


# --- geometry helpers ----------------------------------------------------------------
def _rot_z(angle) -> np.ndarray:
    """(..., 3, 3) rotations about the lab z axis."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


def _profile(n_quiet: int, n_descent: int, n_static: int, n_ascent: int) -> np.ndarray:
    """Quintic 0 → 1 → 0 profile over quiet, descent, static, ascent, quiet frames."""
    def rise(n):
        u = np.arange(n) / n
        return 10 * u**3 - 15 * u**4 + 6 * u**5
    return np.concatenate([np.zeros(n_quiet), rise(n_descent), np.ones(n_static), 1.0 - rise(n_ascent),
                           np.zeros(n_quiet)])


class _Chain:
    """Body poses of the leg for given knee/ankle flexion, pelvis at the origin, every other coordinate 0."""

    BODIES = BODY_LINKS[1:]  # the distal bodies of hip, knee, ankle

    def __init__(self, model):
        self.model = model
        self.ids = [model.body_joint_ids[b] for b in self.BODIES]
        self.hjc = model.pin_model.jointPlacements[model.pin_model.getJointId("hip_flexion")].translation.copy()

    def q(self, knee, ankle) -> np.ndarray:
        return self.model.q_from_coordinates({"knee_flexion": np.atleast_1d(knee), "ankle_flexion": np.atleast_1d(ankle)})

    def poses(self, knee, ankle):
        """rotation (N, 3, 3, 3), translation (N, 3, 3) of femur, tibia, foot."""
        return joint_placements(self.model.pin_model, self.q(knee, ankle), self.ids)

    def femur_from(self, body: str, rotation_lab, origin_lab, knee, ankle):
        """Femur lab pose given the lab pose (N, 3, 3), (N, 3) of ``body`` (tibia or foot)."""
        rot, trans = self.poses(knee, ankle)
        i = self.BODIES.index(body)
        rel_rot = np.einsum("nji,njk->nik", rot[:, i], rot[:, 0])  # body → femur
        rel_pos = np.einsum("nji,nj->ni", rot[:, i], trans[:, 0] - trans[:, i])
        return rotation_lab @ rel_rot, origin_lab + np.einsum("nij,nj->ni", rotation_lab, rel_pos)

    def assemble(self, femur_rotation, femur_origin, pelvis_tilt, knee, ankle) -> np.ndarray:
        """q (N, 20): pelvis tilted about lab z, hip angles from the pelvis → femur rotation (Z-X-Y)."""
        q = self.q(knee, ankle)
        pelvis = _rot_z(-np.asarray(pelvis_tilt, float))  # + anterior tilt turns x toward −y
        hip = cardan_zxy(np.einsum("nji,njk->nik", pelvis, femur_rotation))
        idx = self.model.q_index
        q[:, [idx["hip_flexion"], idx["hip_adduction"], idx["hip_rotation"]]] = hip
        q[:, 0:3] = femur_origin - pelvis @ self.hjc
        q[:, 3:7] = Rotation.from_matrix(pelvis).as_quat()  # x, y, z, w
        return q


def _landmark(model, name: str):
    body, point = model.spec.landmarks[name]
    return body, np.asarray(point, float)


def _foot_points(model) -> dict:
    """Foot-frame points on the foot's long axis: heel, metatarsal heads, midfoot, dorsum contact."""
    heel = _landmark(model, "heel")[1]
    toe = _landmark(model, "toe")[1]
    mth = 0.5 * (_landmark(model, "first_metatarsal_head")[1] + _landmark(model, "fifth_metatarsal_head")[1])
    normal = np.cross(toe - heel, [0.0, 1.0, 0.0])  # of the foot's vertical plane through heel and toe
    normal /= np.linalg.norm(normal)
    mth = mth - ((mth - heel) @ normal) * normal
    # Dorsum: 60 % along AJC → toe tip, lifted by the soft tissue perpendicular to it (foot x-y plane).
    along = toe / np.linalg.norm(toe)
    up = np.array([-along[1], along[0], 0.0])
    return {"heel": heel, "mth": mth, "midfoot": 0.5 * (heel + mth), "dorsum": 0.6 * toe + _DORSUM_TISSUE_M * up,
            "dorsum_axis": along}


def _knee_point(model) -> np.ndarray:
    """Tibia-frame knee-floor contact: the tibial tuberosity plus soft tissue along tibia x."""
    body, tub = _landmark(model, "tibial_tuberosity")
    if body != "tibia":
        raise ValueError("landmark tibial_tuberosity must be on the tibia")
    return tub + np.array([_KNEE_TISSUE_M, 0.0, 0.0])


def _standing(model, chain: _Chain):
    """Standing poses (every segment frame aligned with the lab), shifted so that the heel is on the floor (y = 0)."""
    rot, trans = chain.poses(0.0, 0.0)
    heel = trans[0, 2] + rot[0, 2] @ _foot_points(model)["heel"]
    shift = np.array([0.0, -heel[1], 0.0])
    return rot[0], trans[0] + shift  # (3 bodies, 3, 3), (3 bodies, 3)


# --- posture builders ------------------------------------------------------------------
def _squat(model, spec: PostureSpec, s: np.ndarray, max_knee: float):
    chain = _Chain(model)
    rot0, pos0 = _standing(model, chain)
    pts = _foot_points(model)
    n = len(s)
    knee, ankle = max_knee * s, np.radians(spec.ankle_flexion_deg) * s
    # Heel raise: rotation of the standing foot about its horizontal transverse axis through the metatarsal heads.
    lateral = rot0[2][:, 2] * np.array([1.0, 0.0, 1.0])
    lateral /= np.linalg.norm(lateral)
    raise_ = Rotation.from_rotvec(-np.radians(spec.heel_raise_deg) * s[:, None] * lateral).as_matrix()
    pivot = pos0[2] + rot0[2] @ pts["mth"]
    foot_rot = raise_ @ rot0[2]
    foot_pos = pivot + np.einsum("nij,j->ni", raise_, pos0[2] - pivot)
    femur_rot, femur_pos = chain.femur_from("foot", foot_rot, foot_pos, knee, ankle)
    q = chain.assemble(femur_rot, femur_pos, np.radians(spec.pelvis_tilt_deg) * s, knee, ankle)
    midfoot = pos0[2] + rot0[2] @ pts["midfoot"]
    cop = np.tile(midfoot, (n, 1))
    if spec.support == "forefoot":
        cop = midfoot + s[:, None] * (pivot - midfoot)
    cop[:, 1] = 0.0
    where = "metatarsal heads" if spec.support == "forefoot" else "midfoot"
    return q, {"foot": cop}, [f"foot fixed on the floor; CoP under the {where}, trunk assumed to balance the "
                               "centre of mass over it"]


def _kneel_leg(model, chain: _Chain, spec: PostureSpec):
    """Tibia lab rotation with the knee contact and the foot contact at the same height.

    The lower leg (tibia and foot at the posture's ankle flexion) is the
    standing one rotated about the lab z axis by ψ (≈ −90°: shank forward along
    the floor); ψ is solved so that the foot contact (metatarsal heads or dorsum)
    lies at the height of the knee contact. Returns the rotation and the lab
    offset of the foot contact from the knee contact.
    """
    rot0, _ = _standing(model, chain)
    foot_point = _foot_points(model)["mth" if spec.support == "kneel_toes" else "dorsum"]
    rot, trans = chain.poses(0.0, math.radians(spec.ankle_flexion_deg))
    to_foot = rot[0, 1].T @ (trans[0, 2] - trans[0, 1] + rot[0, 2] @ foot_point) - _knee_point(model)  # tibia frame

    def offset(psi):
        return _rot_z(psi) @ rot0[1] @ to_foot

    psi = brentq(lambda p: offset(p)[1], math.radians(-150), math.radians(-60))
    return _rot_z(psi) @ rot0[1], offset(psi)


def _kneel(model, spec: PostureSpec, s: np.ndarray, max_knee: float):
    chain = _Chain(model)
    tib, foot_offset = _kneel_leg(model, chain, spec)
    ankle = math.radians(spec.ankle_flexion_deg)
    knee_pt = _knee_point(model)
    n = len(s)
    knee_contact = np.array([0.0, 0.0, 0.0])  # the knee-floor contact defines the lab origin
    tib_pos = knee_contact - tib @ knee_pt
    foot_contact = knee_contact + foot_offset * np.array([1.0, 0.0, 1.0])  # on the floor (brentq residual ~1e-13 m)

    def femur_y_forward(knee):  # thigh vertical: femur long axis has no lab-x component
        rot, _ = chain.femur_from("tibia", tib[None], tib_pos[None], knee, ankle)
        return rot[0][0, 1]

    start = brentq(femur_y_forward, math.radians(20), math.radians(140))
    knee = start + (max_knee - start) * s
    ankles = np.full(n, ankle)
    femur_rot, femur_pos = chain.femur_from("tibia", np.tile(tib, (n, 1, 1)), np.tile(tib_pos, (n, 1)), knee, ankles)
    q = chain.assemble(femur_rot, femur_pos, np.radians(spec.pelvis_tilt_deg) * s, knee, ankles)
    where = "metatarsal heads (toes tucked)" if spec.support == "kneel_toes" else "dorsum of the foot"
    notes = [f"tall kneel (thigh vertical, knee flexion {math.degrees(start):.1f}°) → sitting back; right knee and "
             f"foot fixed on the floor, foot reaction under the {where}, ankle flexion {math.degrees(ankle):.1f}°"]
    return q, {"tibia": np.tile(knee_contact, (n, 1)), "foot": np.tile(foot_contact, (n, 1))}, notes


def _knee_fraction(model, q, knee_contact, foot_contact, unilateral: bool, trunk_lean_deg: float) -> np.ndarray:
    """Lever-rule share of the right-leg load on the knee, from an estimated centre of mass."""
    pm = model.pin_model
    data = pm.createData()
    pelvis_joint = model.body_joint_ids["pelvis"]
    total = model.subject.mass_kg
    m_model = sum(pm.inertias[i].mass for i in range(pm.njoints))
    m_pelvis = pm.inertias[pelvis_joint].mass
    m_leg = m_model - m_pelvis
    m_upper = total - m_model - m_leg  # head, arms, trunk above the pelvis
    m_left = 0.0 if unilateral else m_leg  # the left leg, mirrored (same sagittal position), bilateral only
    lean = math.radians(trunk_lean_deg)
    up = _UPPER_BODY_COM_HEIGHT * model.subject.height_m * np.array([math.sin(lean), math.cos(lean), 0.0])
    com = np.empty((len(q), 3))
    for k, qk in enumerate(q):
        c_model = pin.centerOfMass(pm, data, qk)
        c_pelvis = data.oMi[pelvis_joint].act(pm.inertias[pelvis_joint].lever)
        c_leg = (m_model * c_model - m_pelvis * c_pelvis) / m_leg
        com[k] = (m_model * c_model + m_left * c_leg + m_upper * (qk[0:3] + up)) / (m_model + m_left + m_upper)
    axis = (knee_contact - foot_contact) * np.array([1.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    frac = np.einsum("ni,ni->n", com - foot_contact, axis) / np.einsum("ni,ni->n", knee_contact - foot_contact, axis)
    return np.clip(frac, *_KNEE_SHARE_LIMITS)


def _support_load(model, q, rate_hz: float, share: float) -> np.ndarray:
    """(N, 3) lab reaction on the right leg: share · m · (g_up + pelvis acceleration)."""
    accel = np.gradient(np.gradient(q[:, 0:3], axis=0), axis=0) * rate_hz**2
    return share * model.subject.mass_kg * (accel - GRAVITY)


# --- walking -------------------------------------------------------------------------------
_GAIT_CYCLE_S = 1.1
_STANCE = 0.6


def _gait_angles(p: np.ndarray) -> dict:
    """Sagittal gait curves (deg) over the cycle fraction p (heel strike at 0), Winter-like shapes."""
    def bump(centre, width):
        d = (p - centre + 0.5) % 1.0 - 0.5  # periodic
        return np.exp(-((d / width) ** 2))
    return {
        "hip_flexion": 10.0 + 20.0 * np.cos(2 * np.pi * p),
        "knee_flexion": 5.0 + 13.0 * bump(0.15, 0.08) + 55.0 * bump(0.72, 0.12),
        "ankle_flexion": -7.0 * bump(0.07, 0.05) + 10.0 * bump(0.42, 0.12) - 20.0 * bump(0.63, 0.06),
    }


def _gait_spline(p_stance, values, step: float, swing=(0.65, 0.85)) -> CubicSpline:
    """Periodic spline (cycle fraction → value) from the right-stance samples.

    The right swing borrows the left stance, which by symmetry is the right
    stance half a cycle earlier, advanced by half a step; the spline bridges
    the gaps left around toe-off and heel strike. Each cycle adds ``step``.
    """
    p_swing = p_stance[(p_stance >= swing[0] - 0.5) & (p_stance <= swing[1] - 0.5)] + 0.5
    p = np.concatenate([p_stance, p_swing])
    y = np.concatenate([values, np.interp(p_swing - 0.5, p_stance, values) + 0.5 * step])
    order = np.argsort(p)
    p, y = p[order], y[order]
    return CubicSpline(np.concatenate([p - 1, p, p + 1]), np.concatenate([y - step, y, y + step]))


def _walk(model, rate_hz: float, cycles: int):
    n = int(round(_GAIT_CYCLE_S * rate_hz))
    t = np.arange(n) / rate_hz
    p = t / _GAIT_CYCLE_S
    q = model.q_reference(_gait_angles(p), degrees=True)
    pts = _foot_points(model)
    rot, trans = joint_placements(model.pin_model, q, [model.body_joint_ids["foot"]])
    heel = trans[:, 0] + rot[:, 0] @ pts["heel"]
    mth = trans[:, 0] + rot[:, 0] @ pts["mth"]
    stance = p < _STANCE
    # Stance: midfoot still, lowest of heel / metatarsal heads on the floor (smooth minimum, 5 mm);
    # swing: the mirrored left stance (periodic splines), the pelvis advancing one stride per cycle.
    midfoot_x = 0.5 * (heel[:, 0] + mth[:, 0])
    low = -0.005 * np.logaddexp(-heel[:, 1] / 0.005, -mth[:, 1] / 0.005)
    last = np.flatnonzero(stance)[-1]
    stride = (midfoot_x[0] - midfoot_x[last]) / (t[last] / _GAIT_CYCLE_S)
    forward = _gait_spline(p[stance], -midfoot_x[stance], stride)
    height = _gait_spline(p[stance], -low[stance], 0.0)
    q = np.tile(q, (cycles, 1))
    time = np.arange(len(q)) / rate_hz
    q[:, 0] = forward(time / _GAIT_CYCLE_S)
    q[:, 1] = height(time / _GAIT_CYCLE_S)
    shift = q[:, 0:3]  # pelvis orientation is the identity: body points move with its translation
    heel, mth, stance = np.tile(heel, (cycles, 1)) + shift, np.tile(mth, (cycles, 1)) + shift, np.tile(stance, cycles)
    s = np.where(stance, np.tile(p, cycles) / _STANCE, 0.0)
    bw = model.body_weight_n
    force = np.zeros((len(q), 3))
    force[:, 1] = np.where(stance, bw * (1.178 * np.sin(np.pi * s) + 0.378 * np.sin(3 * np.pi * s)), 0.0)
    force[:, 0] = np.where(stance, -0.2 * bw * np.sin(2 * np.pi * s), 0.0)
    cop = heel + s[:, None] * (mth - heel)
    cop[:, 1] = 0.0
    speed = stride / _GAIT_CYCLE_S
    notes = [f"SYNTHETIC level walking, {cycles} cycle(s) of {_GAIT_CYCLE_S} s, stride {stride:.2f} m "
             f"({speed:.2f} m/s); textbook sagittal joint curves; right stance 0-60 % of the cycle with a 1.1 BW "
             "double-hump vertical and ±0.2 BW AP reaction, CoP heel → metatarsal heads; midfoot still in stance"]
    plate = ForcePlate(force, cop, body="foot", name="right foot reaction (synthetic)")
    return time, q, [plate], notes


# --- generator -------------------------------------------------------------------------------
def synthetic_movement(
    model,
    posture: str,
    *,
    rate_hz: float = 100.0,
    quiet_s: float = 0.5,
    descent_s: float = 2.0,
    static_s: float = 2.0,
    ascent_s: float = 2.0,
    contact: NormativeContact | None = None,
    max_knee_flexion_deg: float | None = None,
    right_leg_share: float | None = None,
    cycles: int = 2,
) -> SyntheticMovement:
    """A SYNTHETIC trial of one movement for a subject (docs/contract.md §11); see the module docstring.

    Parameters
    ----------
    model : the subject's :class:`~hkf.model.HkfModel`.
    posture : HS, FS, DK, PK, DUK, PUK or WK (case-insensitive).
    rate_hz : sampling rate.
    quiet_s, descent_s, static_s, ascent_s : phase durations, s (postures).
    contact : normative contact to apply; default
        ``normative_contact(model, posture)`` (Table 3-2 for the subject's sex).
    max_knee_flexion_deg : static knee flexion; default the contact model's max angle.
    right_leg_share : fraction of body weight on the right leg; default
        :data:`POSTURE_SPECS` (0.5 bilateral, 0.7 unilateral).
    cycles : gait cycles (WK only).
    """
    posture = check_posture(posture, MOVEMENTS)
    sex = model.subject.sex
    name = f"synthetic_{posture}_{sex}"
    if posture == "WK":
        time, q, plates, notes = _walk(model, rate_hz, cycles)
        v, a = tangent_derivatives(model, q, rate_hz)
        return SyntheticMovement(time, rate_hz, q, v, a, f"synthetic {posture}", name, posture, sex, plates, [], None, 1.0,
                                 notes=tuple(notes))

    spec = POSTURE_SPECS[posture]
    contact = normative_contact(model, posture) if contact is None else contact
    if contact.posture != posture:
        raise ValueError(f"contact model is for {contact.posture}, the movement is {posture}")
    share = spec.right_leg_share if right_leg_share is None else float(right_leg_share)
    if not 0 < share <= 1:
        raise ValueError(f"right_leg_share must be in (0, 1], got {share}")
    max_knee = contact.max_angle_rad if max_knee_flexion_deg is None else math.radians(max_knee_flexion_deg)
    counts = [int(round(d * rate_hz)) for d in (quiet_s, descent_s, static_s, ascent_s)]
    if min(counts[1:]) < 3:
        raise ValueError("descent, static and ascent need at least 3 frames each")
    s = _profile(*counts)
    unilateral = posture in ("DUK", "PUK")
    load_notes = []
    if spec.support in ("flat_foot", "forefoot"):
        q, points, notes = _squat(model, spec, s, max_knee)
        v, a = tangent_derivatives(model, q, rate_hz)
        load = _support_load(model, q, rate_hz, share)
        plates = [ForcePlate(load, points["foot"], body="foot", name="right foot reaction (synthetic)")]
    else:
        q, points, notes = _kneel(model, spec, s, max_knee)
        v, a = tangent_derivatives(model, q, rate_hz)
        load = _support_load(model, q, rate_hz, share)
        frac = _knee_fraction(model, q, points["tibia"], points["foot"], unilateral, spec.trunk_lean_deg)
        plates = [
            ForcePlate(frac[:, None] * load, points["tibia"], body="tibia", name="right knee-floor reaction (synthetic)"),
            ForcePlate((1 - frac[:, None]) * load, points["foot"], body="foot", name="right foot reaction (synthetic)"),
        ]
        load_notes.append(f"knee carries {100 * frac[0]:.0f} % of the right-leg load at the start and "
                          f"{100 * frac[counts[0] + counts[1]]:.0f} % in the static phase (lever rule on the "
                          "estimated centre of mass" + (f", left leg excluded, trunk leaning {spec.trunk_lean_deg:.0f}° forward)"
                                          if unilateral else ")"))
    n0, nd, ns, na = counts
    phases = Phases(n0, n0 + nd, n0 + nd + ns, n0 + nd + ns + na, len(s))
    time = np.arange(len(s)) / rate_hz
    notes = [f"SYNTHETIC {spec.description}; {100 * share:.0f} % of body weight on the right leg",
             *notes, *load_notes,
             f"knee flexion to {math.degrees(max_knee):.1f}°; normative contact {contact.group} "
             f"({contact.dataset}): TC {contact.tc_force_n:.1f} N at {1e3 * contact.tc_cof_m:.0f} mm"
             + (f", HG {contact.hg_force_n:.1f} N at {1e3 * contact.hg_cof_m:.0f} mm" if contact.hg_force_n else "")]
    return SyntheticMovement(time, rate_hz, q, v, a, f"synthetic {posture}", name, posture, sex, plates,
                             contact.pairs(model, q), phases,
                             share, contact=contact, notes=tuple(notes))
