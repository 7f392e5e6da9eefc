"""Inverse dynamics: external wrenches from lab-frame inputs and RNEA (docs/contract.md §6).

Two layers, as in Pinocchio (a *model* that stays fixed, per-frame arrays):

* generic, for any Pinocchio model with named bodies: the wrench types
  (:class:`ForcePlate`, :class:`PointForce`, :class:`IntersegmentalPair`), their
  conversion to Pinocchio's ``fext`` in each joint's local frame
  (:func:`lab_to_local`) and :func:`rnea_with_wrenches`;
* hkf-specific: :func:`inverse_dynamics` on an :class:`~hkf.model.HkfModel`,
  automatic force-plate assignment (:func:`assign_force_plate`) and the joint
  loads of hip, knee, ankle and the pelvis residual
  (:class:`InverseDynamicsResult`).

Frames, signs, units
--------------------
Every wrench input is in the lab frame (right-handed, Y up; docs/contract.md §1), SI: N, m,
N·m, one row per motion frame. A wrench is the load *on the body* it names
(for a force plate: the ground reaction on the subject, vertical component
positive up).

Pinocchio's RNEA gives ``data.f[i]``: the spatial force that the parent of
joint i exerts on the subtree of joint i, expressed in joint i's frame at its
origin. In the hkf model the last joint of each group has the distal body
frame as its frame (``docs/design.md``), so ``data.f[i]`` is the net joint load
at the joint centre, in the distal body frame: the *internal* load that
muscles and joint structures supply (thesis §5.2.5 reports the *external*
load, its negative). Generalized forces are ``tau_i = S_i^T f_i``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from .coordinates import COORDINATES, JOINT_COORDINATES, JOINT_SEGMENTS, PELVIS_COORDINATES, TRANSLATIONAL_COORDINATES
from .io import TimeSeries
from .model import HkfModel

__all__ = [
    "ForcePlate",
    "PointForce",
    "IntersegmentalPair",
    "JointLoads",
    "InverseDynamicsResult",
    "JointLoadsPercent",
    "InverseDynamicsPercent",
    "JOINT_GROUPS",
    "COP_TOLERANCE_M",
    "body_joint_map",
    "joint_placements",
    "lab_to_local",
    "rnea_with_wrenches",
    "assign_force_plate",
    "assign_force_plates",
    "inverse_dynamics",
]

log = logging.getLogger(__name__)

#: Joint group → (distal body, its coordinates in q/v order), from :mod:`hkf.coordinates`.
JOINT_GROUPS = {group: (bodies[1], JOINT_COORDINATES[group]) for group, bodies in JOINT_SEGMENTS.items()}
#: A CoP may lie this far outside a plate's corners (noise near an edge) before it is an error.
COP_TOLERANCE_M = 0.01
_LINEAR_DOFS = frozenset(PELVIS_COORDINATES[:3]) | frozenset(TRANSLATIONAL_COORDINATES)


def _frames_by_3(x, what: str) -> np.ndarray:
    x = np.asarray(x, float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{what}: expected shape (frames, 3), got {x.shape}")
    return x


# --- wrench types (lab frame) -------------------------------------------------
@dataclass
class ForcePlate:
    """Ground reaction measured by a force plate, applied to one body.

    Parameters
    ----------
    force_n : (N, 3) force on the subject (ground reaction), lab frame, N.
        A C3D platform (``hkf.io.ForcePlatform``) gives whatever its file
        stores, the reaction on the subject or the load on the plate (the
        trial file's ``reaction`` key says which; a wrong one is refused by the
        vertical force's sign): pass the reaction.
    cop_m : (N, 3) centre of pressure, lab frame, m. Ignored (may be NaN) in
        unloaded frames.
    free_moment_nm : (N,) free moment about the vertical lab Y axis through the
        CoP, or (N, 3) free moment vector, N·m; None for none.
    body : body the reaction acts on ("foot", or "tibia" for a kneeling
        knee/shin); None lets :func:`inverse_dynamics` assign it per frame by
        the CoP's distance to each segment (:func:`assign_force_plate`).
    threshold_n : frames whose vertical force ``force_n[:, 1]`` is below this
        (default 20 N) are unloaded: force, CoP and moment are zeroed there
        (docs/contract.md §6), because the CoP of a lightly loaded plate is noise. A vertical
        force at or below −threshold is an error (a load on the plate passed
        instead of the reaction on the subject).
    corners_m : optional (4, 3) plate corners in the lab, in order around the
        plate; a loaded-frame CoP farther than :data:`COP_TOLERANCE_M` outside
        them is an error.
    name : used in messages.
    """

    force_n: np.ndarray
    cop_m: np.ndarray
    free_moment_nm: np.ndarray | None = None
    body: str | None = None
    threshold_n: float = 20.0
    corners_m: np.ndarray | None = None
    name: str = "force plate"

    def __post_init__(self):
        self.force_n = _frames_by_3(self.force_n, f"{self.name} force_n")
        self.cop_m = _frames_by_3(self.cop_m, f"{self.name} cop_m")
        n = len(self.force_n)
        if len(self.cop_m) != n:
            raise ValueError(f"{self.name}: force_n has {n} frames, cop_m {len(self.cop_m)}")
        if not np.all(np.isfinite(self.force_n)):
            raise ValueError(f"{self.name}: force_n has non-finite values")
        pulling = np.flatnonzero(self.force_n[:, 1] <= -self.threshold_n)
        if pulling.size:
            raise ValueError(
                f"{self.name}: vertical force at or below -{self.threshold_n} N in frames {pulling[:10].tolist()}; "
                "a plate only pushes: give the ground reaction on the subject (minus the load on the plate)"
            )
        moment = np.zeros((n, 3)) if self.free_moment_nm is None else np.asarray(self.free_moment_nm, float)
        if moment.shape == (n,):
            moment = np.stack([np.zeros(n), moment, np.zeros(n)], axis=1)  # about lab Y
        if moment.shape != (n, 3):
            raise ValueError(f"{self.name}: free_moment_nm must have shape ({n},) or ({n}, 3), got {moment.shape}")
        self.free_moment_nm = moment
        loaded = self.loaded
        for what, x in (("cop_m", self.cop_m), ("free_moment_nm", moment)):
            bad = np.flatnonzero(loaded & ~np.all(np.isfinite(x), axis=1))
            if bad.size:
                raise ValueError(f"{self.name}: non-finite {what} in loaded frames {bad[:10].tolist()}")
        if self.corners_m is not None:
            self.corners_m = np.asarray(self.corners_m, float)
            if self.corners_m.shape != (4, 3):
                raise ValueError(f"{self.name}: corners_m must have shape (4, 3), got {self.corners_m.shape}")
            self._check_cop_inside()

    @property
    def n_frames(self) -> int:
        return len(self.force_n)

    @property
    def loaded(self) -> np.ndarray:
        """(N,) bool: vertical force at or above ``threshold_n``."""
        return self.force_n[:, 1] >= self.threshold_n

    def _check_cop_inside(self):
        c = self.corners_m
        normal = np.cross(c[2] - c[0], c[3] - c[1])
        normal /= np.linalg.norm(normal)
        edges = np.roll(c, -1, axis=0) - c  # (4, 3)
        # Signed distance of the CoP to each edge line, in the plate plane (> 0 inside).
        inward = np.cross(normal, edges)
        inward /= np.linalg.norm(inward, axis=1, keepdims=True)
        dist = np.einsum("nkj,kj->nk", self.cop_m[:, None, :] - c[None], inward)
        outside = np.flatnonzero(self.loaded & np.any(dist < -COP_TOLERANCE_M, axis=1))
        if outside.size:
            raise ValueError(
                f"{self.name}: centre of pressure outside the plate corners in loaded frames "
                f"{outside[:10].tolist()}{' ...' if outside.size > 10 else ''}"
            )

    def lab_loads(self):
        """[(body, force (N, 3), moment about the lab origin (N, 3))], zeroed where unloaded."""
        if self.body is None:
            raise ValueError(
                f"{self.name}: no body; give body= or let hkf.dynamics.inverse_dynamics assign it from the CoP"
            )
        on = self.loaded[:, None]
        force = np.where(on, self.force_n, 0.0)
        cop = np.where(on, self.cop_m, 0.0)
        moment = np.where(on, self.free_moment_nm, 0.0)
        return [(self.body, force, np.cross(cop, force) + moment)]


@dataclass
class PointForce:
    """Force on a body at a lab point (e.g. a knee–floor contact).

    Parameters
    ----------
    body : body name in the model.
    force_n : (N, 3) force on the body, lab frame, N.
    point_m : (N, 3) point of application, lab frame, m.
    """

    body: str
    force_n: np.ndarray
    point_m: np.ndarray
    name: str = "point force"

    def __post_init__(self):
        self.force_n = _frames_by_3(self.force_n, f"{self.name} force_n")
        self.point_m = _frames_by_3(self.point_m, f"{self.name} point_m")
        if len(self.point_m) != len(self.force_n):
            raise ValueError(f"{self.name}: force_n has {len(self.force_n)} frames, point_m {len(self.point_m)}")

    @property
    def n_frames(self) -> int:
        return len(self.force_n)

    def lab_loads(self):
        """[(body, force (N, 3), moment about the lab origin (N, 3))]."""
        return [(self.body, self.force_n, np.cross(self.point_m, self.force_n))]


@dataclass
class IntersegmentalPair:
    """Contact between two bodies: +F on ``body_b``, −F on ``body_a`` at one lab point (docs/contract.md §6).

    Parameters
    ----------
    body_a, body_b : body names; for thigh–calf contact femur ↔ tibia, for
        heel–gluteal contact femur ↔ foot (see :meth:`thigh_calf`,
        :meth:`heel_gluteal`).
    force_on_b_n : (N, 3) force that ``body_a`` exerts on ``body_b``, lab frame, N.
    point_m : (N, 3) centre of force, lab frame, m.
    """

    body_a: str
    body_b: str
    force_on_b_n: np.ndarray
    point_m: np.ndarray
    name: str = "intersegmental pair"

    def __post_init__(self):
        if self.body_a == self.body_b:
            raise ValueError(f"{self.name}: body_a and body_b are both '{self.body_a}'")
        self.force_on_b_n = _frames_by_3(self.force_on_b_n, f"{self.name} force_on_b_n")
        self.point_m = _frames_by_3(self.point_m, f"{self.name} point_m")
        if len(self.point_m) != len(self.force_on_b_n):
            raise ValueError(
                f"{self.name}: force_on_b_n has {len(self.force_on_b_n)} frames, point_m {len(self.point_m)}"
            )

    @classmethod
    def thigh_calf(cls, force_on_tibia_n, point_m) -> "IntersegmentalPair":
        """Thigh–calf contact: force of the thigh on the calf (lab, N) at the centre of force (lab, m)."""
        return cls("femur", "tibia", force_on_tibia_n, point_m, name="thigh-calf contact")

    @classmethod
    def heel_gluteal(cls, force_on_foot_n, point_m) -> "IntersegmentalPair":
        """Heel–gluteal contact: force of the thigh/buttock on the heel (lab, N) at the centre of force (lab, m)."""
        return cls("femur", "foot", force_on_foot_n, point_m, name="heel-gluteal contact")

    @property
    def n_frames(self) -> int:
        return len(self.force_on_b_n)

    def lab_loads(self):
        """[(body, force (N, 3), moment about the lab origin (N, 3))] for b, then a."""
        moment = np.cross(self.point_m, self.force_on_b_n)
        return [(self.body_b, self.force_on_b_n, moment), (self.body_a, -self.force_on_b_n, -moment)]


# --- generic layer: any Pinocchio model -----------------------------------------
def body_joint_map(pin_model: pin.Model) -> dict:
    """Body (BODY frame) name → id of the joint that carries it."""
    return {f.name: f.parentJoint for f in pin_model.frames if f.type == pin.FrameType.BODY}


def _motion(pin_model: pin.Model, q, v, a):
    q, v, a = (np.atleast_2d(np.asarray(x, float)) for x in (q, v, a))
    for what, x, width in (("q", q, pin_model.nq), ("v", v, pin_model.nv), ("a", a, pin_model.nv)):
        if x.ndim != 2 or x.shape[1] != width:
            raise ValueError(f"{what}: expected shape (frames, {width}), got {x.shape}")
        bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
        if bad.size:
            raise ValueError(f"{what}: non-finite values in frames {bad[:10].tolist()}")
    if not len(q) == len(v) == len(a):
        raise ValueError(f"motion frame counts differ: q {len(q)}, v {len(v)}, a {len(a)}")
    return q, v, a


def joint_placements(pin_model: pin.Model, q: np.ndarray, joint_ids, data: pin.Data | None = None):
    """Lab placements ``data.oMi`` of some joints for every frame.

    Returns
    -------
    rotation : (N, k, 3, 3) joint frame → lab rotation.
    translation : (N, k, 3) joint origin in the lab, m.
    """
    data = pin_model.createData() if data is None else data
    joint_ids = list(joint_ids)
    rotation = np.empty((len(q), len(joint_ids), 3, 3))
    translation = np.empty((len(q), len(joint_ids), 3))
    for k, qk in enumerate(q):
        pin.forwardKinematics(pin_model, data, qk)
        for i, j in enumerate(joint_ids):
            placement = data.oMi[j]
            rotation[k, i] = placement.rotation
            translation[k, i] = placement.translation
    return rotation, translation


def lab_to_local(rotation: np.ndarray, translation: np.ndarray, force: np.ndarray, moment_origin: np.ndarray):
    """Lab spatial forces → joint-frame spatial forces, vectorised ``oMi.actInv(pin.Force(F, M_O))``.

    Parameters
    ----------
    rotation, translation : (..., 3, 3), (..., 3) joint placement in the lab.
    force, moment_origin : (..., 3) force and its moment about the lab origin
        (``p × F + M`` for a force F at p with a couple M).

    Returns
    -------
    (..., 6) ``[R^T F, R^T (M_O − t × F)]``: linear then angular, at the joint origin.
    """
    local_force = np.einsum("...ji,...j->...i", rotation, force)
    local_moment = np.einsum("...ji,...j->...i", rotation, moment_origin - np.cross(translation, force))
    return np.concatenate([local_force, local_moment], axis=-1)


def _loads_by_joint(wrenches, bodies: dict, n_frames: int) -> dict:
    """Joint id → (force, moment about the lab origin), summed over all wrenches on its bodies."""
    per_joint = {}
    for w in wrenches:
        if w.n_frames != n_frames:
            raise ValueError(f"{w.name}: {w.n_frames} frames, but the motion has {n_frames}")
        for body, force, moment in w.lab_loads():
            if body not in bodies:
                raise ValueError(f"{w.name}: the model has no body '{body}'; bodies: {', '.join(sorted(bodies))}")
            j = bodies[body]
            if j in per_joint:
                per_joint[j] = (per_joint[j][0] + force, per_joint[j][1] + moment)
            else:
                per_joint[j] = (force, moment)
    return per_joint


def rnea_with_wrenches(
    pin_model: pin.Model,
    q,
    v,
    a,
    wrenches=(),
    joint_ids=None,
    bodies: dict | None = None,
    data: pin.Data | None = None,
):
    """RNEA over frames with lab-frame wrenches, on any Pinocchio model.

    Parameters
    ----------
    pin_model : the model; its ``gravity`` is used.
    q, v, a : (N, nq), (N, nv), (N, nv) configurations, velocities and
        accelerations (one frame may be given as 1-D arrays).
    wrenches : :class:`ForcePlate` (with ``body`` set), :class:`PointForce`,
        :class:`IntersegmentalPair`, each with N frames.
    joint_ids : joints whose spatial force ``data.f`` to return (default all,
        so that the index is the joint id; joint 0, the universe, gives zeros).
    bodies : body name → joint id accepted for wrenches (default every BODY
        frame of the model, :func:`body_joint_map`).
    data : a ``pin.Data`` to reuse.

    Returns
    -------
    tau : (N, nv) generalized forces (internal: what the actuators supply).
    joint_forces : (N, len(joint_ids), 6) ``data.f[j]``: spatial force of the
        parent on the subtree of joint j, in joint j's frame at its origin,
        linear (N) then angular (N·m).
    """
    q, v, a = _motion(pin_model, q, v, a)
    n = len(q)
    joint_ids = list(range(pin_model.njoints)) if joint_ids is None else list(joint_ids)
    per_joint = _loads_by_joint(wrenches, body_joint_map(pin_model) if bodies is None else bodies, n)
    data = pin_model.createData() if data is None else data
    loaded = sorted(per_joint)
    if loaded:
        rotation, translation = joint_placements(pin_model, q, loaded, data)
        force = np.stack([per_joint[j][0] for j in loaded], axis=1)
        moment = np.stack([per_joint[j][1] for j in loaded], axis=1)
        fext_local = lab_to_local(rotation, translation, force, moment)  # (N, k, 6)
        fext = pin.StdVec_Force()
        fext.extend(pin.Force.Zero() for _ in range(pin_model.njoints))
    tau = np.empty((n, pin_model.nv))
    joint_forces = np.empty((n, len(joint_ids), 6))
    for k in range(n):
        if loaded:
            for i, j in enumerate(loaded):
                fext[j] = pin.Force(fext_local[k, i])
            tau[k] = pin.rnea(pin_model, data, q[k], v[k], a[k], fext)
        else:
            tau[k] = pin.rnea(pin_model, data, q[k], v[k], a[k])
        for i, j in enumerate(joint_ids):
            joint_forces[k, i] = data.f[j].vector
    return tau, joint_forces


# --- hkf layer ---------------------------------------------------------------------
def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    s = np.clip(np.einsum("ni,ni->n", p - a, ab) / np.einsum("ni,ni->n", ab, ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def assign_force_plate(model: HkfModel, q, plate: ForcePlate) -> np.ndarray:
    """Body under a plate's CoP in each frame: "foot" or "tibia" (N,) (docs/contract.md §6).

    The CoP's distance to the foot segment (heel–toe landmarks) is compared with
    its distance to the tibia segment (KJC–AJC); the nearer body wins. Frames
    where the plate is unloaded (CoP meaningless) get "foot"; they carry no load.
    """
    q = np.atleast_2d(np.asarray(q, float))
    if plate.n_frames != len(q):
        raise ValueError(f"{plate.name}: {plate.n_frames} frames, but the motion has {len(q)}")
    lm = model.spec.landmarks
    (foot_body, heel), (_, toe) = lm["heel"], lm["toe"]
    tibia_body, ajc = lm["ankle_joint_centre"]
    if foot_body != "foot" or tibia_body != "tibia":
        raise ValueError("landmarks heel/toe must be on the foot and ankle_joint_centre on the tibia")
    ids = [model.body_joint_ids["foot"], model.body_joint_ids["tibia"]]
    rotation, translation = joint_placements(model.pin_model, q, ids)

    def lab(i, point):  # body point → lab, (N, 3)
        return translation[:, i] + rotation[:, i] @ point

    cop = np.where(plate.loaded[:, None], plate.cop_m, 0.0)
    d_foot = _point_segment_distance(cop, lab(0, heel), lab(0, toe))
    d_tibia = _point_segment_distance(cop, translation[:, 1], lab(1, ajc))  # tibia origin = KJC
    return np.where(plate.loaded & (d_tibia < d_foot), "tibia", "foot")


def assign_force_plates(model: HkfModel, q, wrenches) -> list:
    """Wrenches with every body-less :class:`ForcePlate` split into a foot plate and a tibia plate.

    Each split plate carries the reaction only in the frames assigned to its
    body by :func:`assign_force_plate` (zero elsewhere).
    """
    out = []
    for w in wrenches:
        if not (isinstance(w, ForcePlate) and w.body is None):
            out.append(w)
            continue
        body = assign_force_plate(model, q, w)
        for b in ("foot", "tibia"):
            mine = (body == b) & w.loaded
            if mine.any():
                out.append(replace(w, force_n=np.where(mine[:, None], w.force_n, 0.0), body=b, name=f"{w.name} ({b})"))
        log.info("%s: %d loaded frames on the foot, %d on the tibia", w.name,
                 np.count_nonzero((body == "foot") & w.loaded), np.count_nonzero((body == "tibia") & w.loaded))
    return out


@dataclass
class JointLoads:
    """Loads of one joint group per frame (docs/contract.md §6).

    Attributes
    ----------
    coordinates : names of the joint's coordinates, in v order.
    generalized : (N, k) generalized forces along them: N·m for rotations,
        N for translations (SI), sign positive along the coordinate.
    force : (N, 3) net joint force at the joint centre, N.
    moment : (N, 3) net joint moment about the joint centre, N·m.
    frame : body in whose frame (axes x anterior, y up, z right) ``force`` and
        ``moment`` are expressed: the distal body, or the pelvis for the residual.
    """

    coordinates: tuple
    generalized: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    frame: str


@dataclass
class InverseDynamicsResult:
    """Inverse dynamics of a trial (docs/contract.md §6).

    Attributes
    ----------
    tau : (N, nv) generalized forces, v order (pelvis free-flyer, then
        :data:`~hkf.model.COORDINATES`).
    hip, knee, ankle : :class:`JointLoads`; force and moment are the load of the
        proximal side on the distal subtree, in the femur, tibia and foot frame at
        the HJC, KJC (tibia side) and AJC.
    pelvis : :class:`JointLoads` of the free-flyer: the residual load (pelvis
        frame, at mid-ASIS) that the rest of the body (trunk, left leg) would have
        to supply; reported, never balanced by muscles.
    external : False for internal loads (muscles and joint structures, the
        default), True for external loads (= −internal, the thesis' convention).
    body_weight_n, height_m : subject used by :meth:`percent`.
    """

    tau: np.ndarray
    hip: JointLoads
    knee: JointLoads
    ankle: JointLoads
    pelvis: JointLoads
    external: bool
    body_weight_n: float
    height_m: float
    dof_names: tuple = field(default=PELVIS_COORDINATES + COORDINATES, repr=False)

    @property
    def joints(self) -> dict:
        return {"hip": self.hip, "knee": self.knee, "ankle": self.ankle}

    def coordinate(self, name: str) -> np.ndarray:
        """(N,) generalized force along one coordinate (of :data:`hkf.coordinates.PELVIS_COORDINATES` or
        :data:`~hkf.coordinates.COORDINATES`): N·m for rotations, N for translations."""
        return _dof_column(self.tau, self.dof_names, name)

    def percent(self) -> "InverseDynamicsPercent":
        """The same loads normalised: forces in %BW, moments in %BW·HT (100 × value / (BW × height)).

        Generalized forces follow their coordinate: %BW for translations,
        %BW·HT for rotations.
        """
        bw, bwht = self.body_weight_n / 100.0, self.body_weight_n * self.height_m / 100.0

        def scale(names):
            return np.array([bw if n in _LINEAR_DOFS else bwht for n in names])

        def joint(j: JointLoads) -> JointLoadsPercent:
            return JointLoadsPercent(j.coordinates, j.generalized / scale(j.coordinates), j.force / bw,
                                     j.moment / bwht, j.frame)

        return InverseDynamicsPercent(
            tau_pct=self.tau / scale(self.dof_names),
            hip=joint(self.hip),
            knee=joint(self.knee),
            ankle=joint(self.ankle),
            pelvis=joint(self.pelvis),
            external=self.external,
            dof_names=self.dof_names,
        )

    def to_table(self, time_s: np.ndarray, rate_hz: float, *, name: str = "", header: dict | None = None) -> TimeSeries:
        """The loads as a table (:func:`hkf.io.write_sto`, :func:`~hkf.io.write_csv`), one row per frame.

        Per joint group (hip, knee, ankle, then the pelvis residual), for each of its coordinates the
        generalized force, ``<coordinate>_moment`` (N·m) for a rotation or ``<coordinate>_force`` (N)
        for a translation (OpenSim's inverse-dynamics naming), and the same normalised,
        ``<coordinate>_moment_bwht`` (%BW·HT) or ``<coordinate>_force_bw`` (%BW); then the net joint
        force and moment, ``<group>_force_<x|y|z>_<frame>`` (N) and ``<group>_moment_<x|y|z>_<frame>``
        (N·m), in the group's body frame (x anterior, y proximal, z right) at its joint centre. Signs
        are hkf's (positive along the coordinate); the header's ``hkf_loads`` says whether the loads are
        internal (the default: what muscles and joint structures supply) or external (−internal).
        """
        pct = self.percent()
        labels, cols, units = [], [], []
        for group in ("hip", "knee", "ankle", "pelvis"):
            j, jp = getattr(self, group), getattr(pct, group)
            for k, c in enumerate(j.coordinates):
                linear = c in _LINEAR_DOFS
                labels += [generalized_force_label(c), generalized_force_label(c) + ("_bw" if linear else "_bwht")]
                cols += [j.generalized[:, k], jp.generalized_pct[:, k]]
                units += ["N", "%BW"] if linear else ["N·m", "%BW·HT"]
            for quantity, vec, unit in (("force", j.force, "N"), ("moment", j.moment, "N·m")):
                for a, axis in enumerate("xyz"):
                    labels.append(f"{group}_{quantity}_{axis}_{j.frame}")
                    cols.append(vec[:, a])
                    units.append(unit)
        loads = ("external (the thesis' convention: −internal)" if self.external else
                 "internal (what muscles and joint structures supply; external = −internal)")
        return TimeSeries(time_s, tuple(labels), np.column_stack(cols), rate_hz, tuple(units), in_degrees=False,
                          header={"hkf_loads": loads, **(header or {})}, name=name)


def generalized_force_label(coordinate: str) -> str:
    """Column label of the generalized force along a coordinate: ``<coordinate>_moment`` (N·m) for a
    rotation, ``<coordinate>_force`` (N) for a translation, as OpenSim's inverse dynamics names them."""
    return f"{coordinate}_force" if coordinate in _LINEAR_DOFS else f"{coordinate}_moment"


@dataclass(frozen=True)
class JointLoadsPercent:
    """Loads of one joint group per frame, normalised (:meth:`InverseDynamicsResult.percent`).

    Attributes
    ----------
    coordinates : names of the joint's coordinates, in v order.
    generalized_pct : (N, k) generalized forces: %BW·HT for rotations, %BW for translations.
    force_pct_bw : (N, 3) net joint force, %BW.
    moment_pct_bwht : (N, 3) net joint moment, %BW·HT.
    frame : the body whose axes ``force_pct_bw`` and ``moment_pct_bwht`` are in.
    """

    coordinates: tuple
    generalized_pct: np.ndarray
    force_pct_bw: np.ndarray
    moment_pct_bwht: np.ndarray
    frame: str


@dataclass(frozen=True)
class InverseDynamicsPercent:
    """Inverse dynamics of a trial in %BW and %BW·HT (:meth:`InverseDynamicsResult.percent`).

    Attributes
    ----------
    tau_pct : (N, nv) generalized forces, v order: %BW·HT for rotations, %BW for translations.
    hip, knee, ankle, pelvis : :class:`JointLoadsPercent`, frames as in :class:`InverseDynamicsResult`.
    external : as in the SI result (internal or external loads).
    """

    tau_pct: np.ndarray
    hip: JointLoadsPercent
    knee: JointLoadsPercent
    ankle: JointLoadsPercent
    pelvis: JointLoadsPercent
    external: bool
    dof_names: tuple = field(default=PELVIS_COORDINATES + COORDINATES, repr=False)

    def coordinate(self, name: str) -> np.ndarray:
        """(N,) normalised generalized force along one coordinate (%BW·HT or %BW)."""
        return _dof_column(self.tau_pct, self.dof_names, name)


def _dof_column(tau: np.ndarray, dof_names: tuple, name: str) -> np.ndarray:
    if name not in dof_names:
        raise KeyError(f"unknown coordinate '{name}'; known: {dof_names}")
    return tau[:, dof_names.index(name)]


def inverse_dynamics(
    model: HkfModel,
    q,
    v,
    a,
    wrenches=(),
    external: bool = False,
    gravity=None,
) -> InverseDynamicsResult:
    """Net joint loads of hip, knee, ankle and the pelvis residual by RNEA (docs/contract.md §6, thesis §5.2.5).

    Parameters
    ----------
    model : the subject's :class:`~hkf.model.HkfModel`.
    q, v, a : (N, 20), (N, 19), (N, 19) as in ``docs/design.md`` (v, a of the
        free-flyer in the pelvis frame; ``knee_anterior`` set from the flexion,
        :func:`hkf.coordinates.apply_knee_rollback`).
    wrenches : lab-frame :class:`ForcePlate` (``body=None`` assigns foot or
        tibia per frame, :func:`assign_force_plate`), :class:`PointForce`,
        :class:`IntersegmentalPair` on the bodies pelvis, femur, tibia, foot.
    external : return external loads (= −internal) instead of internal ones.
    gravity : optional (3,) lab gravity, m/s², replacing the model's (0, −9.81, 0).

    Returns
    -------
    InverseDynamicsResult, SI; ``.percent()`` for %BW and %BW·HT.
    """
    pin_model = model.pin_model
    q, v, a = _motion(pin_model, q, v, a)
    quat_norm = np.linalg.norm(q[:, 3:7], axis=1)
    bad = np.flatnonzero(np.abs(quat_norm - 1.0) > 1e-6)
    if bad.size:
        raise ValueError(f"q: pelvis quaternion not normalised in frames {bad[:10].tolist()}")
    if gravity is not None:
        pin_model = pin.Model(pin_model)
        pin_model.gravity = pin.Motion(np.asarray(gravity, float), np.zeros(3))
    wrenches = assign_force_plates(model, q, wrenches)
    bodies = {b: model.body_joint_ids[b] for b in ("pelvis", *(b for b, _ in JOINT_GROUPS.values()))}
    tau, f = rnea_with_wrenches(pin_model, q, v, a, wrenches, joint_ids=list(bodies.values()), bodies=bodies)
    if external:
        tau, f = -tau, -f
    loads = {}
    groups = {"pelvis": ("pelvis", PELVIS_COORDINATES), **JOINT_GROUPS}
    for i, (group, (body, coords)) in enumerate(groups.items()):  # same order as `bodies`
        cols = list(range(6)) if group == "pelvis" else [model.v_index[c] for c in coords]
        loads[group] = JointLoads(coords, tau[:, cols], f[:, i, :3], f[:, i, 3:], body)
    return InverseDynamicsResult(
        tau=tau,
        external=external,
        body_weight_n=model.body_weight_n,
        height_m=model.subject.height_m,
        **loads,
    )
