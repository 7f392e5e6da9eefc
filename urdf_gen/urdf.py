"""URDF text of a :class:`ModelSpec` (docs/contract.md §2) and writing URDF + sidecar.

The kinematic tree is the one of :mod:`hkf.coordinates` (``docs/design.md``):
pelvis root, then 13 one-DoF joints with massless intermediate links. Landmarks are added as fixed
child links named ``lm_<landmark>`` so any URDF tool can show them.
"""

from __future__ import annotations

import logging
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from scipy.spatial.transform import Rotation

from ..coordinates import ANKLE_FRAME_JOINT, BODY_LINKS, JOINTS, KNEE_ANTERIOR_PER_RAD, KNEE_TRANSLATION
from .meshes import mesh_folder_name, visual_xml, write_meshes
from .spec import ModelSpec, sidecar_path

log = logging.getLogger(__name__)


def _v(x) -> str:
    return " ".join(repr(float(c)) for c in x)


def urdf_xml(spec: ModelSpec, mesh_folder: str | None = None) -> str:
    """URDF document of the subject model (SI units, body frames of docs/contract.md §1); with ``mesh_folder``
    (relative to the URDF, e.g. ``NAME_meshes``) each body link gets a ``<visual>`` and
    ``<collision>`` mesh ``mesh_folder/BODY.stl`` (:mod:`hkf.urdf_gen.meshes`)."""
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- hkf subject model: {spec.subject.sex}, {spec.subject.height_m} m, {spec.subject.mass_kg} kg; "
        f"scaling: {spec.scaling_method}. Muscles, patella and wrap sphere are in the sidecar NAME.hkf.json. -->",
        f"<robot name={quoteattr(spec.subject.name)}>",
    ]
    links = [JOINTS[0].parent] + [j.child for j in JOINTS]
    for link in links:
        inertia = spec.inertias.get(link)
        if inertia is None:  # massless intermediate link of a multi-DoF joint
            lines.append(f'  <link name="{link}"/>')
            continue
        I = inertia.inertia_kgm2
        lines += [
            f'  <link name="{link}">',
            "    <inertial>",
            f'      <origin xyz="{_v(inertia.com_m)}" rpy="0 0 0"/>',
            f'      <mass value="{float(inertia.mass_kg)!r}"/>',
            '      <inertia ' + " ".join(
                f'{k}="{float(I[i, j])!r}"' for k, (i, j) in
                (("ixx", (0, 0)), ("ixy", (0, 1)), ("ixz", (0, 2)), ("iyy", (1, 1)), ("iyz", (1, 2)), ("izz", (2, 2)))
            ) + "/>",
            "    </inertial>",
            *(visual_xml(link, mesh_folder) if mesh_folder and link in BODY_LINKS else []),
            "  </link>",
        ]
    for joint in JOINTS:
        xyz = spec.joint_origins_m.get(joint.name, np.zeros(3))
        # the ankle rotations turn about the subject's malleolar axes (ModelSpec.ankle_frame_rotation);
        # URDF rpy is fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll) = scipy's extrinsic "xyz"
        rpy = (Rotation.from_matrix(spec.ankle_frame_rotation).as_euler("xyz") if joint.name == ANKLE_FRAME_JOINT
               else np.zeros(3))
        lines += [
            f'  <joint name="{joint.name}" type="{joint.kind}">',
            f'    <parent link="{joint.parent}"/>',
            f'    <child link="{joint.child}"/>',
            f'    <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>',
            f'    <axis xyz="{_v(joint.axis)}"/>',
            f'    <limit lower="{joint.lower:.9g}" upper="{joint.upper:.9g}" effort="10000" velocity="100"/>',
        ]
        if joint.name == KNEE_TRANSLATION:
            lines.append(f"    <!-- prescribed: q = {KNEE_ANTERIOR_PER_RAD:.9g} m/rad x knee_flexion (docs/contract.md section 2) -->")
        lines.append("  </joint>")
    for lm, (body, p) in sorted(spec.landmarks.items()):
        lines += [
            f'  <link name="lm_{lm}"/>',
            f'  <joint name="lm_{lm}_fixed" type="fixed">',
            f'    <parent link="{body}"/>',
            f'    <child link="lm_{lm}"/>',
            f'    <origin xyz="{_v(p)}" rpy="0 0 0"/>',
            "  </joint>",
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_model(spec: ModelSpec, urdf_path: str | Path, meshes: bool = True) -> tuple[Path, Path]:
    """Write ``NAME.urdf`` and its sidecar ``NAME.hkf.json`` (and, with ``meshes``, the segment
    meshes ``NAME_meshes/BODY.stl`` that the URDF refers to); returns the URDF and sidecar paths."""
    urdf_path = Path(urdf_path)
    if urdf_path.suffix != ".urdf":
        raise ValueError(f"{urdf_path}: output file must end in .urdf")
    xml = urdf_xml(spec, mesh_folder_name(urdf_path) if meshes else None)
    side = spec.to_json()
    urdf_path.parent.mkdir(parents=True, exist_ok=True)
    urdf_path.write_text(xml, encoding="utf-8")
    sidecar = sidecar_path(urdf_path)
    sidecar.write_text(side, encoding="utf-8")
    if meshes:
        write_meshes(spec, urdf_path)
    log.info("wrote %s and %s", urdf_path, sidecar)
    return urdf_path, sidecar
