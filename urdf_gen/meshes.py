"""Simple segment meshes of a subject model, for the URDF's ``<visual>``/``<collision>`` and the viewer.

Each bone is drawn from the subject's own (scaled) landmarks, so it is placed
where the model's joints, landmarks and muscle attachments are: every part is
the convex hull of a few spheres ("sphere-swept hulls": a capsule is the hull
of two spheres), in the body frame (m; x anterior, y up/proximal, z right;
origin at the proximal joint centre, as for every point of the
:class:`~hkf.urdf_gen.spec.ModelSpec`). Sizes are fractions of the segment's
length; they are schematic, not bone geometry.

* pelvis: one hull around its landmarks (both ASIS and PSIS, pubic symphysis),
  both hip joint centres and the muscle path points of the right hemipelvis
  mirrored to the left (the model has one leg, the pelvis is whole).
* femur: head and neck (hip joint centre, greater trochanter), shaft, condyles
  (epicondyles, trochlear groove, knee joint centre).
* tibia: plateau (tibial plateaus, tuberosity), shaft, distal end (malleoli,
  ankle joint centre) and a thin fibula to the lateral malleolus.
* foot: one hull around the ankle joint centre, heel, metatarsal heads, toe and
  the foot's muscle attachments.
* patella (viewer only; it is not a URDF link, its pose follows knee flexion
  from the sidecar's patella table): distal pole (frame origin) to the
  quadriceps attachments.

A body's mesh is several closed convex shells (watertight, consistently wound),
written as binary STL into ``NAME_meshes/`` beside ``NAME.urdf``; the URDF
refers to them by relative file names. trimesh is imported only when meshes
are made.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

log = logging.getLogger(__name__)

#: Bodies that are URDF links and get a ``<visual>`` and ``<collision>`` mesh.
MESH_BODIES = ("pelvis", "femur", "tibia", "foot")
#: Bodies drawn by the viewer (the patella in its own frame, see module docstring).
VIEW_BODIES = MESH_BODIES + ("patella",)
BONE_RGBA = (0.89, 0.85, 0.77, 1.0)
_SPHERE_SUBDIVISIONS = 2  # 162 vertices per sphere before the hull


@functools.lru_cache(maxsize=1)
def _unit_sphere() -> np.ndarray:
    import trimesh

    return trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS).vertices


def _extreme(points: np.ndarray) -> np.ndarray:
    """The points that are vertices of their convex hull (spheres of one radius around the others lie inside)."""
    from scipy.spatial import ConvexHull

    points = np.asarray(points, float)
    return points[ConvexHull(points).vertices] if len(points) > 4 else points


def _hull(*spheres):
    """Convex hull (trimesh.Trimesh) of spheres given as (centre (3,) m, radius m)."""
    import trimesh

    unit = _unit_sphere()
    points = np.vstack([np.asarray(c, float) + r * unit for c, r in spheres])
    return trimesh.convex.convex_hull(points)


def _landmarks(spec, body: str) -> dict:
    return {name: np.asarray(p, float) for name, (b, p) in spec.landmarks.items() if b == body}


def _path_points(spec, body: str) -> np.ndarray:
    """(n, 3) muscle path points (origins, via points, insertions) in ``body``'s frame, m."""
    pts = [np.asarray(p, float) for path in spec.muscles.paths for b, p in path if b == body]
    return np.array(pts).reshape(-1, 3)


def _pelvis(spec) -> list:
    lm = _landmarks(spec, "pelvis")
    width = np.linalg.norm(lm["right_asis"] - lm["left_asis"])
    hjc = lm["hip_joint_centre"]
    mirror = np.array([1.0, 1.0, -1.0])
    muscle = _path_points(spec, "pelvis")
    points = [*lm.values(), hjc * mirror, *muscle, *(muscle * mirror)]
    return [_hull(*[(p, 0.03 * width) for p in _extreme(points)])]


def _femur(spec) -> list:
    lm = _landmarks(spec, "femur")
    hjc, kjc = np.zeros(3), lm["knee_joint_centre"]
    gt, lat, med = lm["greater_trochanter"], lm["lateral_epicondyle"], lm["medial_epicondyle"]
    length = np.linalg.norm(kjc - hjc)
    shaft_r = 0.034 * length
    # the shaft leaves the neck below the greater trochanter and joins the condyles above the knee
    top = np.array([gt[0], gt[1] - 0.06 * length, 0.55 * gt[2]])
    bottom = kjc + np.array([0.0, 0.12 * length, 0.0])
    posterior = np.array([-0.25, 0.0, 0.0]) * length * 0.1  # the condyles lie behind the epicondyles
    return [
        _hull((hjc, 0.057 * length), (gt, 0.045 * length), (top, shaft_r)),
        _hull((top, shaft_r), (bottom, shaft_r)),
        _hull((lat + posterior, 0.05 * length), (med + posterior, 0.05 * length),
              (lm["trochlear_groove"], 0.03 * length), (bottom, 1.3 * shaft_r)),
    ]


def _tibia(spec) -> list:
    lm = _landmarks(spec, "tibia")
    ajc = lm["ankle_joint_centre"]
    length = np.linalg.norm(ajc)
    lat_p, med_p, tub = lm["lateral_tibial_plateau"], lm["medial_tibial_plateau"], lm["tibial_tuberosity"]
    lat_m, med_m = lm["lateral_malleolus"], lm["medial_malleolus"]
    shaft_r = 0.032 * length
    top = np.array([0.0, min(lat_p[1], med_p[1]) - 0.12 * length, 0.0])
    bottom = ajc + np.array([0.0, 0.1 * length, 0.0])
    fibula_head = lat_p + np.array([-0.015, -0.05, 0.02]) * (length / 0.4)
    return [
        _hull((lat_p, 0.05 * length), (med_p, 0.05 * length), (tub, 0.025 * length), (top, shaft_r)),
        _hull((top, shaft_r), (bottom, shaft_r)),
        _hull((bottom, shaft_r), (med_m, 0.025 * length), (ajc, 0.04 * length)),
        _hull((fibula_head, 0.028 * length), (lat_m, 0.022 * length)),
    ]


def _foot(spec) -> list:
    lm = _landmarks(spec, "foot")
    length = np.linalg.norm(lm["toe"] - lm["heel"])
    spheres = [(np.zeros(3), 0.1 * length), (lm["heel"], 0.08 * length), (lm["toe"], 0.04 * length),
               (lm["first_metatarsal_head"], 0.05 * length), (lm["fifth_metatarsal_head"], 0.05 * length)]
    spheres += [(p, 0.02 * length) for p in _extreme(_path_points(spec, "foot"))]
    return [_hull(*spheres)]


def _patella(spec) -> list:
    points = _path_points(spec, "patella")
    proximal = points.mean(axis=0) if len(points) else np.array([0.01, 0.045, 0.0])
    size = np.linalg.norm(proximal)  # distal pole (the frame origin) to the quadriceps tendon
    side = np.array([0.0, 0.0, 0.4 * size])
    return [_hull((np.zeros(3), 0.12 * size), (0.9 * proximal, 0.18 * size),
                  (0.55 * proximal + side, 0.15 * size), (0.55 * proximal - side, 0.15 * size))]


_BUILDERS = {"pelvis": _pelvis, "femur": _femur, "tibia": _tibia, "foot": _foot, "patella": _patella}


def segment_meshes(spec, bodies=VIEW_BODIES) -> dict:
    """Body name → trimesh.Trimesh of that segment, in its body frame (m; x anterior, y up, z right).

    ``spec`` is a :class:`~hkf.urdf_gen.spec.ModelSpec` (e.g. ``HkfModel.spec``); the
    patella mesh is in the patella frame (origin at the distal pole, see
    :class:`~hkf.urdf_gen.spec.PatellaSpec`). Each mesh is one or more closed
    convex shells (see the module docstring for what each is built from).
    """
    import trimesh

    out = {}
    for body in bodies:
        parts = _BUILDERS[body](spec)
        mesh = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
        mesh.metadata["name"] = body
        out[body] = mesh
    return out


def mesh_folder_name(urdf_path: str | Path) -> str:
    """``DIR/NAME.urdf`` → ``NAME_meshes``, the folder (beside the URDF) of its meshes."""
    return Path(urdf_path).stem + "_meshes"


def mesh_files(urdf_path: str | Path) -> list[str]:
    """File names of the URDF's meshes relative to its folder: ``NAME_meshes/BODY.stl`` per URDF body."""
    folder = mesh_folder_name(urdf_path)
    return [f"{folder}/{body}.stl" for body in MESH_BODIES]


def write_meshes(spec, urdf_path: str | Path) -> list[Path]:
    """Write the binary STL meshes of the URDF bodies into ``NAME_meshes/`` beside ``urdf_path``.

    Coordinates in the body frame, m. Returns the paths written.
    """
    urdf_path = Path(urdf_path)
    meshes = segment_meshes(spec, MESH_BODIES)
    paths = []
    for name in mesh_files(urdf_path):
        path = urdf_path.parent / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(meshes[path.stem].export(file_type="stl"))
        paths.append(path)
    log.info("wrote %d segment meshes into %s", len(paths), paths[0].parent)
    return paths


def visual_xml(body: str, mesh_folder: str) -> list[str]:
    """URDF lines of a body link's ``<visual>`` and ``<collision>``: the mesh ``mesh_folder/BODY.stl``
    (relative to the URDF), in the link frame (identity origin, metres: no scale)."""
    r, g, b, a = BONE_RGBA
    mesh = f"<mesh filename={quoteattr(f'{mesh_folder}/{body}.stl')}/>"
    return [
        "    <visual>",
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f"      <geometry>{mesh}</geometry>",
        f'      <material name="bone"><color rgba="{r:g} {g:g} {b:g} {a:g}"/></material>',
        "    </visual>",
        "    <collision>",
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f"      <geometry>{mesh}</geometry>",
        "    </collision>",
    ]
