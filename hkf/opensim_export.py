"""The subject model as an OpenSim 4.x model file (``.osim``), written without OpenSim.

Bodies, joints and muscles are those of :class:`~hkf.model.HkfModel`, in the
same body frames (x anterior, y up, z right; m, kg) and with hkf's coordinate
names and signs:

* ``ground_pelvis``: a CustomJoint with the pelvis pose in the lab as
  OpenSim's six pelvis coordinates (``pelvis_tilt``, ``pelvis_list``,
  ``pelvis_rotation`` about z, x, y in that body-fixed order, then
  ``pelvis_tx/ty/tz`` along the ground axes): hkf's free-flyer as Z-X-Y Cardan
  angles (:func:`opensim_coordinates`).
* ``hip``, ``knee``, ``ankle``: CustomJoints whose SpatialTransform rotations
  are z, x, y: OpenSim composes them as body-fixed successive rotations,
  R = R1(q1)·R2(q2)·R3(q3), which is hkf's Z-X-Y (``docs/design.md``);
  knee flexion turns about −z. The ankle translations come before its
  rotations in hkf and in a CustomJoint (whose translations are along axes of
  the parent frame), so the ankle is one joint with all six coordinates; a
  tibial-torsion ``ankle_frame_rotation`` is the parent offset frame's
  orientation, with the translation axes turned back so they stay the tibia's.
* ``knee_anterior``: the tibia's translation along its own x axis, *after*
  the knee's three rotations. A CustomJoint translates along axes fixed in its
  parent frame, and a TransformAxis function may only depend on its own
  joint's coordinates, so the translation is a separate one-coordinate joint
  from a massless ``knee_rotated`` body (the frame between knee rotation and
  translation, hkf's URDF link ``knee_y``) to the tibia, coupled to knee
  flexion by a CoordinateCouplerConstraint with a LinearFunction
  (``KNEE_ANTERIOR_PER_RAD`` m/rad), as hkf keeps it its own coordinate set
  from flexion.
* Muscles: one Thelen2003Muscle per element, with hkf's origin, via points and
  insertion as PathPoints; max isometric force σ·PCSA, optimal fibre length,
  pennation; tendon slack length = the path length at the reference pose
  (:meth:`~hkf.model.HkfModel.q_reference`) minus optimal fibre length·cos
  (pennation), floored at 1 cm (it changes no length). Points on the patella
  are MovingPathPoints in the tibia frame whose x, y, z are SimmSplines of
  knee flexion, sampled every degree over the knee's range from hkf's patella
  pose (:func:`hkf.muscles.patella_pose`). The femoral wrap sphere and the
  wrap cylinders are WrapSphere / WrapCylinder objects on the segment that
  wraps in hkf (PathWrap range). hkf's cylinders wrap in one rotational sense,
  OpenSim's in one half space (quadrant "+x"), centred by
  :func:`cylinder_quadrant_turns` on the arc hkf's paths use.

Straight paths have hkf's lengths to rounding, patella-routed ones to 1e-10 m
and cylinder-wrapped ones to 0.25 mm (OpenSim 4.6 iterates the helical
tangency); but from about 150° of knee flexion hkf takes the long way round
the sphere for some knee extensors, OpenSim (which has no such option) the
short one, and there the exported paths are shorter by R·(2π − 2θ), up to
3.4 cm (``tests/test_opensim_export.py``).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np
from scipy.spatial.transform import Rotation

from .frames import cardan_zxy
from .coordinates import ANKLE_TRANSLATIONS, BODY_LINKS, COORDINATES, JOINT_ROTATIONS, JOINTS, KNEE_ANTERIOR_PER_RAD
from .io import TimeSeries
from .model import HkfModel

OPENSIM_PELVIS_COORDINATES = ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz")
OSIM_BODIES = ("pelvis", "femur", "knee_rotated", "tibia", "foot")
_ROT = ("rotation1", "rotation2", "rotation3")
_TRA = ("translation1", "translation2", "translation3")
PATELLA_SAMPLE_STEP_DEG = 1.0
TENDON_SLACK_FLOOR_M = 0.01
WRAP_CYLINDER_LENGTH_M = 1.0
_LIMITS = {j.name: (j.lower, j.upper) for j in JOINTS}  # rad or m


def _v(x) -> str:
    return " ".join(repr(float(c)) for c in np.ravel(x))


def _range(name: str) -> tuple[float, float]:
    """The documented range of a coordinate: rad (revolute) or m (prismatic)."""
    return _LIMITS[name]


# hkf coordinate → (the coordinate of OpenSim's Gait2354 / Gait2392 family, right leg, that turns about the
# same axis, sign): value in OpenSim = sign × value in hkf. Knee flexion is negative in those models
# (knee_angle_r, −120°…10°). ankle_angle_r turns about Inman's oblique talocrural axis, 12° from hkf's
# tibia z: the same motion to first order, not the same definition. hkf's other coordinates (knee
# adduction, rotation and translation; ankle translations, adduction and rotation; Gait2354's
# subtalar_angle_r is oblique) have no counterpart. Checked against the Gait2354 model in
# tests/test_opensim_export.py. The exported model's pelvis_tilt/list/rotation (opensim_coordinates) are
# that family's pelvis angles (same Z-X-Y sequence); its pelvis_tx/ty/tz are of a different point
# (hkf's pelvis origin is mid-ASIS).
OPENSIM_COORDINATE_NAMES = {
    "hip_flexion": ("hip_flexion_r", 1),
    "hip_adduction": ("hip_adduction_r", 1),
    "hip_rotation": ("hip_rotation_r", 1),
    "knee_flexion": ("knee_angle_r", -1),
    "ankle_flexion": ("ankle_angle_r", 1),
}


def opensim_labels(labels, *, inverse: bool = False) -> tuple[list, np.ndarray]:
    """OpenSim's names and signs for table columns named after hkf coordinates.

    A label that is an hkf coordinate of :data:`OPENSIM_COORDINATE_NAMES`, or starts with one and
    ``_`` (``knee_flexion_moment``), gets OpenSim's name in its place (``knee_angle_r``,
    ``knee_angle_r_moment``) and that coordinate's sign: multiply the column by it, since a
    coordinate, its generalized force and a reserve along it change sign together. Other labels
    are kept, sign +1. ``inverse=True`` maps OpenSim's names back to hkf's (same signs).
    Returns the new labels and the (columns,) signs.
    """
    pairs = [(osim, name, sign) if inverse else (name, osim, sign)
             for name, (osim, sign) in OPENSIM_COORDINATE_NAMES.items()]
    out, signs = [], []
    for label in labels:
        for name, new, sign in pairs:
            if label == name or label.startswith(name + "_"):
                out.append(new + label[len(name):])
                signs.append(sign)
                break
        else:
            out.append(label)
            signs.append(1)
    return out, np.array(signs, dtype=float)


#: Output-table header key saying whose coordinate names and signs the columns carry: "hkf" or "opensim".
COORDINATE_NAMES_KEY = "hkf_coordinate_names"


def with_opensim_names(series: TimeSeries) -> TimeSeries:
    """An output table with OpenSim's names (``hkf run/id/demo --opensim-names``).

    Columns of the coordinates OpenSim's Gait2354-family models share get their names and signs
    (:func:`opensim_labels`: ``knee_angle_r`` = −``knee_flexion``, ``knee_angle_r_moment``, ...);
    every other label is made a valid OpenSim component name (:func:`osim_muscle_name`), which
    leaves hkf's own labels as they are and gives the muscle elements the names of the exported
    ``.osim`` (``Adductor_Brevis_proximal_1``). The header says ``hkf_coordinate_names=opensim``.
    """
    labels, signs = opensim_labels(series.labels)
    labels = [label if label != old else osim_muscle_name(label) for label, old in zip(labels, series.labels)]
    if len(set(labels)) != len(labels):
        raise ValueError(f"{series.name}: OpenSim names would repeat a column label")
    return TimeSeries(series.time_s, tuple(labels), series.data * signs, series.rate_hz, series.units,
                      series.in_degrees, {**series.header, COORDINATE_NAMES_KEY: "opensim"}, series.name,
                      series.source)


def osim_muscle_name(element_name: str) -> str:
    """OpenSim component name of an hkf element: runs of characters other than letters, digits,
    ``-`` and ``.`` become one ``_`` (OpenSim refuses spaces, ``/``, ``*``, ``+``)."""
    return re.sub(r"[^A-Za-z0-9.\-]+", "_", element_name).strip("_")


def opensim_coordinates(model: HkfModel, q: np.ndarray) -> dict:
    """Values of the exported model's coordinates at one hkf configuration q (20,).

    hkf's 13 coordinates keep their names and values; the free-flyer pose
    becomes ``pelvis_tilt/list/rotation`` (Z-X-Y Cardan angles of the pelvis
    orientation, rad) and ``pelvis_tx/ty/tz`` (mid-ASIS in the lab, m).
    """
    q = np.asarray(q, float)
    x, y, z, w = q[3:7]
    R = Rotation.from_quat([x, y, z, w]).as_matrix()
    out = dict(zip(OPENSIM_PELVIS_COORDINATES, (*cardan_zxy(R), *q[0:3])))
    out.update({name: float(q[model.q_index[name]]) for name in COORDINATES})
    return {k: float(v) for k, v in out.items()}


def _coordinate(name: str, lo: float, hi: float, default: float = 0.0) -> str:
    return (f'<Coordinate name="{name}"><default_value>{default!r}</default_value>'
            f"<range>{lo!r} {hi!r}</range><clamped>false</clamped><locked>false</locked></Coordinate>")


def _offset(name: str, body: str, translation, orientation=(0.0, 0.0, 0.0)) -> str:
    return (f'<PhysicalOffsetFrame name="{name}"><socket_parent>{body}</socket_parent>'
            f"<translation>{_v(translation)}</translation><orientation>{_v(orientation)}</orientation>"
            "</PhysicalOffsetFrame>")


def _custom_joint(name: str, parent: str, child: str, parent_at, axes: list, coordinates: list,
                  parent_orientation=(0.0, 0.0, 0.0)) -> str:
    """CustomJoint; ``axes`` six (coordinate or None, axis (3,)) for rotation1-3, translation1-3."""
    parent_path = "/ground" if parent == "ground" else f"/bodyset/{parent}"
    lines = [f'<CustomJoint name="{name}">',
             f"<socket_parent_frame>{parent}_offset</socket_parent_frame>",
             f"<socket_child_frame>{child}_offset</socket_child_frame>",
             "<coordinates>" + "".join(_coordinate(*c) for c in coordinates) + "</coordinates>",
             "<frames>" + _offset(f"{parent}_offset", parent_path, parent_at, parent_orientation)
             + _offset(f"{child}_offset", f"/bodyset/{child}", np.zeros(3)) + "</frames>",
             "<SpatialTransform>"]
    for ta, (coord, axis) in zip(_ROT + _TRA, axes):
        fn = ('<LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction>' if coord
              else '<Constant name="function"><value>0</value></Constant>')
        lines.append(f'<TransformAxis name="{ta}"><coordinates>{coord or ""}</coordinates>'
                     f"<axis>{_v(axis)}</axis>{fn}</TransformAxis>")
    lines += ["</SpatialTransform>", "</CustomJoint>"]
    return "\n".join(lines)


def _joints(spec) -> str:
    ex, ey, ez = np.eye(3)
    none3 = [(None, ex), (None, ey), (None, ez)]
    hkf = lambda names, axes: [(n, a) for n, a in zip(names, axes)]  # noqa: E731
    coords = lambda names: [(n, *_range(n)) for n in names]  # noqa: E731
    out = [_custom_joint(
        "ground_pelvis", "ground", "pelvis", np.zeros(3),
        hkf(OPENSIM_PELVIS_COORDINATES, (ez, ex, ey, ex, ey, ez)),
        [(n, -math.pi, math.pi) for n in OPENSIM_PELVIS_COORDINATES[:3]]
        + [(n, -10.0, 10.0) for n in OPENSIM_PELVIS_COORDINATES[3:]])]
    hip = JOINT_ROTATIONS["hip"]  # flexion (z), adduction (x), rotation (y)
    out.append(_custom_joint("hip", "pelvis", "femur", spec.joint_origins_m["hip_flexion"],
                             hkf(hip, (ez, ex, ey)) + none3, coords(hip)))
    knee = JOINT_ROTATIONS["knee"]
    out.append(_custom_joint("knee", "femur", "knee_rotated", spec.joint_origins_m["knee_flexion"],
                             hkf(knee, (-ez, ex, ey)) + none3, coords(knee)))
    out.append(_custom_joint("knee_anterior", "knee_rotated", "tibia", np.zeros(3),
                             [(None, ex), (None, ey), (None, ez), ("knee_anterior", ex), (None, ey), (None, ez)],
                             coords(["knee_anterior"])))
    # X = T(AJC)·T(t)·A·Rz·Rx·Ry with A = ankle_frame_rotation: parent offset T(AJC)·A, translation axes A^T e_i.
    A = np.asarray(spec.ankle_frame_rotation, float)
    ankle_rot = JOINT_ROTATIONS["ankle"]
    ankle_tra = ANKLE_TRANSLATIONS
    out.append(_custom_joint("ankle", "tibia", "foot", spec.joint_origins_m["ankle_tx"],
                             hkf(ankle_rot, (ez, ex, ey)) + hkf(ankle_tra, A),  # rows of A = A^T e_i
                             coords(ankle_rot + ankle_tra),
                             parent_orientation=Rotation.from_matrix(A).as_euler("XYZ")))
    return "\n".join(out)


def _spline(xs: np.ndarray, ys: np.ndarray) -> str:
    return f"<SimmSpline><x>{_v(xs)}</x><y>{_v(ys)}</y></SimmSpline>"


def _cylinder_basis(cyl) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit x, y, z of a WrapCylinder's frame in its body: z the axis, x the side hkf's ``sense`` wraps on.

    From the proximal end (above, +y in every body frame at the neutral pose), a path turning
    round +sense·axis passes on the side sense·(axis × y).
    """
    z = np.asarray(cyl.axis, float) / np.linalg.norm(cyl.axis)
    side = cyl.sense * np.cross(z, [0.0, 1.0, 0.0])
    x = side - side.dot(z) * z
    x /= np.linalg.norm(x)
    return x, np.cross(z, x), z


def cylinder_quadrant_turns(model: HkfModel) -> dict:
    """Cylinder name → angle (rad, about its axis) from the ``sense`` side to the middle of the used arc.

    OpenSim constrains a cylinder wrap to a half space (quadrant "+x" of the cylinder frame), hkf to a
    rotational sense; the two agree while every tangent point hkf uses, and every end point of a
    wrapping segment fixed in the cylinder's body, lies inside the half space, away from its edge
    (a gastrocnemius origin sits 0.2° from the edge of the sense side). So the half space is centred
    on the angular range of those points over a grid of poses (reference pose, knee flexion
    0–160°, hip flexion −10–120°, ankle flexion ±30°); an error if they span more than 150°.
    """
    from .muscles import _body_poses, _path_state, _segments

    grid = [(k, h, a) for k in range(0, 161, 20) for h in (-10, 30, 90, 120) for a in (-30, 0, 30)]
    q = np.array([model.q_reference({"knee_flexion": k, "hip_flexion": h, "ankle_flexion": a}, degrees=True)
                  for k, h, a in grid])
    paths = model.paths
    R, o, _ = _body_poses(model, q, jacobians=False)
    X = _path_state(model, paths, q, R, o).points
    _, _, _, _, T1, T2 = _segments(paths, X, R[:, 1], ends=True)
    seg_of = {int(paths.seg_element[s]): int(s) for s in paths.cyl_seg}
    turns = {}
    for cyl in model.spec.wrap_cylinders:
        b = BODY_LINKS.index(cyl.body)
        x, y, _ = _cylinder_basis(cyl)
        local = []
        for e in cyl.elements:
            s = seg_of[e]
            for T, ends in ((T1, paths.seg_a), (T2, paths.seg_b)):
                touched = np.linalg.norm(T[:, s] - X[:, ends[s]], axis=1) > 1e-12
                local.append(np.einsum("fji,fj->fi", R[touched, b], T[touched, s] - o[touched, b]))
                if paths.point_body[ends[s]] == b:
                    local.append(paths.point_local[ends[s]][None])
        d = np.concatenate(local) - cyl.centre_m
        angle = np.arctan2(d @ y, d @ x)
        lo, hi = angle.min(), angle.max()
        if hi - lo > math.radians(150):
            raise ValueError(f"wrap cylinder '{cyl.name}': its paths touch it over {math.degrees(hi - lo):.0f}° "
                             "of its circumference, more than one OpenSim quadrant can hold")
        turns[cyl.name] = 0.5 * (lo + hi)
    return turns


def _wrap_objects(spec, quadrant_turn_rad: dict) -> dict:
    """body → XML of its wrap objects; the WrapSphere and one WrapCylinder per ``spec.wrap_cylinders``."""
    objs = {"femur": [f'<WrapSphere name="femoral_sphere"><translation>{_v(spec.wrap_centre_m)}</translation>'
                      f"<quadrant>all</quadrant><radius>{float(spec.wrap_radius_m)!r}</radius></WrapSphere>"]}
    for cyl in spec.wrap_cylinders:
        x, y, z = _cylinder_basis(cyl)
        turn = quadrant_turn_rad[cyl.name]
        x, y = math.cos(turn) * x + math.sin(turn) * y, math.cos(turn) * y - math.sin(turn) * x
        R = np.column_stack([x, y, z])
        objs.setdefault(cyl.body, []).append(
            f"<WrapCylinder name={quoteattr(cyl.name)}><xyz_body_rotation>{_v(Rotation.from_matrix(R).as_euler('XYZ'))}"
            f"</xyz_body_rotation><translation>{_v(cyl.centre_m)}</translation><quadrant>+x</quadrant>"
            f"<radius>{float(cyl.radius_m)!r}</radius><length>{WRAP_CYLINDER_LENGTH_M!r}</length></WrapCylinder>")
    return objs


def _bodies(model: HkfModel) -> str:
    spec = model.spec
    wraps = _wrap_objects(spec, cylinder_quadrant_turns(model))
    out = []
    for body in OSIM_BODIES:
        inertia = spec.inertias.get(body)
        mass, com, I = (0.0, np.zeros(3), np.zeros((3, 3))) if inertia is None else (
            float(inertia.mass_kg), inertia.com_m, np.asarray(inertia.inertia_kgm2))
        w = ("<WrapObjectSet><objects>" + "".join(wraps[body]) + "</objects></WrapObjectSet>") if body in wraps else ""
        out.append(f'<Body name="{body}">{w}<mass>{mass!r}</mass><mass_center>{_v(com)}</mass_center>'
                   f"<inertia>{_v([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}</inertia></Body>")
    return "\n".join(out)


def _muscles(model: HkfModel, tendon_slack_m: np.ndarray, specific_tension_n_per_cm2: float) -> str:
    from .muscles import patella_pose

    spec = model.spec
    m = spec.muscles
    paths = model.paths
    lo, hi = _range("knee_flexion")
    theta = np.radians(np.arange(math.degrees(lo), math.degrees(hi) + 1e-9, PATELLA_SAMPLE_STEP_DEG))
    p0, Rp, _, _ = patella_pose(paths, theta)
    fmax = m.max_force_n(specific_tension_n_per_cm2)
    names = [osim_muscle_name(n) for n in m.names]
    if len(set(names)) != len(names):
        raise ValueError("element names are not unique once made OpenSim component names")
    cyl_of = {e: cyl.name for cyl in spec.wrap_cylinders for e in cyl.elements}
    cyl_seg_of = {int(paths.seg_element[s]): int(s) for s in paths.cyl_seg}
    out = []
    for e, path in enumerate(m.paths):
        pts = []
        for k, (body, p) in enumerate(path):
            name = quoteattr(f"{names[e]}-P{k + 1}")
            if body == "patella":
                xyz = p0 + np.einsum("fij,j->fi", Rp, p)  # in the tibia frame
                fns = "".join(f"<{c}_location>{_spline(theta, xyz[:, i])}</{c}_location>" for i, c in enumerate("xyz"))
                socks = "".join(f"<socket_{c}_coordinate>/jointset/knee/knee_flexion</socket_{c}_coordinate>" for c in "xyz")
                pts.append(f"<MovingPathPoint name={name}><socket_parent_frame>/bodyset/tibia</socket_parent_frame>"
                           f"{socks}{fns}</MovingPathPoint>")
            else:
                pts.append(f"<PathPoint name={name}><socket_parent_frame>/bodyset/{body}</socket_parent_frame>"
                           f"<location>{_v(p)}</location></PathPoint>")
        wraps = []
        first = int(np.flatnonzero(paths.seg_element == e)[0])  # segment k of the element joins points k, k+1
        if m.wraps_femoral_sphere[e]:
            wraps.append(("femoral_sphere", int(paths.knee_cross_seg[e]) - first))
        if e in cyl_of:
            wraps.append((cyl_of[e], cyl_seg_of[e] - first))
        wrap_xml = "".join(f'<PathWrap name="{w}"><wrap_object>{w}</wrap_object><method>hybrid</method>'
                           f"<range>{s + 1} {s + 2}</range></PathWrap>" for w, s in wraps)
        out.append(
            f"<Thelen2003Muscle name={quoteattr(names[e])}><GeometryPath name=\"path\">"
            f"<PathPointSet><objects>{''.join(pts)}</objects></PathPointSet>"
            f"<PathWrapSet><objects>{wrap_xml}</objects></PathWrapSet></GeometryPath>"
            f"<max_isometric_force>{float(fmax[e])!r}</max_isometric_force>"
            f"<optimal_fiber_length>{float(m.fibre_length_m[e])!r}</optimal_fiber_length>"
            f"<tendon_slack_length>{float(tendon_slack_m[e])!r}</tendon_slack_length>"
            f"<pennation_angle_at_optimal>{float(m.pennation_rad[e])!r}</pennation_angle_at_optimal>"
            "</Thelen2003Muscle>")
    return "\n".join(out)


def tendon_slack_lengths(model: HkfModel) -> np.ndarray:
    """(elements,) m: path length at the reference pose − optimal fibre length·cos(pennation), ≥ 1 cm."""
    from .muscles import element_lengths

    m = model.spec.muscles
    lmt = element_lengths(model, model.q_reference())[0]
    return np.maximum(lmt - m.fibre_length_m * np.cos(m.pennation_rad), TENDON_SLACK_FLOOR_M)


def osim_xml(model: HkfModel, specific_tension_n_per_cm2: float = 30.0) -> str:
    """OpenSim 4.x model document (``.osim`` text) of an hkf model."""
    spec = model.spec
    s = spec.subject
    coupler = (
        '<CoordinateCouplerConstraint name="knee_anterior_from_flexion"><isEnforced>true</isEnforced>'
        f"<coupled_coordinates_function><LinearFunction><coefficients>{KNEE_ANTERIOR_PER_RAD!r} 0"
        "</coefficients></LinearFunction></coupled_coordinates_function>"
        "<independent_coordinate_names>knee_flexion</independent_coordinate_names>"
        "<dependent_coordinate_name>knee_anterior</dependent_coordinate_name></CoordinateCouplerConstraint>")
    note = escape(f"hkf subject model {s.name}: {s.sex}, {s.height_m} m, {s.mass_kg} kg; scaling {spec.scaling_method}. "
                  "Body frames x anterior, y up, z right (m); coordinates with hkf's names and signs.")
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8" ?>',
        '<OpenSimDocument Version="40000">',
        f"<Model name={quoteattr(s.name)}>",
        f"<credits>{note}</credits>",
        "<gravity>0 -9.81 0</gravity>",
        "<length_units>meters</length_units>",
        "<force_units>N</force_units>",
        '<Ground name="ground"/>',
        '<BodySet name="bodyset"><objects>', _bodies(model), "</objects></BodySet>",
        '<JointSet name="jointset"><objects>', _joints(spec), "</objects></JointSet>",
        '<ConstraintSet name="constraintset"><objects>', coupler, "</objects></ConstraintSet>",
        '<ForceSet name="forceset"><objects>',
        _muscles(model, tendon_slack_lengths(model), specific_tension_n_per_cm2),
        "</objects></ForceSet>",
        "</Model>",
        "</OpenSimDocument>",
    ]) + "\n"


def write_osim(model: HkfModel, path: str | Path, specific_tension_n_per_cm2: float = 30.0) -> Path:
    """Write the model as ``path`` (``.osim``); returns the path."""
    path = Path(path)
    if path.suffix != ".osim":
        raise ValueError(f"{path}: output file must end in .osim")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(osim_xml(model, specific_tension_n_per_cm2), encoding="utf-8")
    return path
