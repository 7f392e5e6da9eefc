"""The exported ``.osim`` document, read as XML (no OpenSim needed; tests/test_opensim_export.py loads it in OpenSim)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from hkf.model import COORDINATES, build_model
from hkf.opensim_export import OPENSIM_PELVIS_COORDINATES, osim_muscle_name, osim_xml, write_osim


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def root(model):
    return ET.fromstring(osim_xml(model).encode("utf-8"))


def test_bodies_joints_and_coordinates(root):
    bodies = [b.get("name") for b in root.iter("Body")]
    assert bodies == ["pelvis", "femur", "knee_rotated", "tibia", "foot"]
    coords = [c.get("name") for c in root.iter("Coordinate")]
    assert sorted(coords) == sorted(OPENSIM_PELVIS_COORDINATES + COORDINATES)
    frames = {"/ground"} | {f"/bodyset/{b}" for b in bodies}
    for joint in root.iter("CustomJoint"):
        offsets = {f.get("name"): f.findtext("socket_parent") for f in joint.iter("PhysicalOffsetFrame")}
        for socket in ("socket_parent_frame", "socket_child_frame"):
            assert offsets[joint.findtext(socket)] in frames
        used = [ta.findtext("coordinates") for ta in joint.iter("TransformAxis") if ta.findtext("coordinates")]
        assert sorted(used) == sorted(c.get("name") for c in joint.iter("Coordinate"))
    coupler = root.find(".//CoordinateCouplerConstraint")
    assert coupler.findtext("dependent_coordinate_name") == "knee_anterior"
    assert coupler.findtext("independent_coordinate_names") == "knee_flexion"
    assert float(coupler.findtext(".//coefficients").split()[0]) == pytest.approx(0.03 / np.pi, rel=1e-15)


def test_every_path_point_and_wrap_references_what_exists(model, root):
    bodies = {b.get("name") for b in root.iter("Body")}
    wraps = {w.get("name") for tag in ("WrapSphere", "WrapCylinder") for w in root.iter(tag)}
    coordinates = {f"/jointset/{j.get('name')}/{c.get('name')}" for j in root.iter("CustomJoint") for c in j.iter("Coordinate")}
    muscles = root.findall(".//ForceSet/objects/Thelen2003Muscle")
    assert [m.get("name") for m in muscles] == [osim_muscle_name(n) for n in model.muscles.names]
    for mus, path in zip(muscles, model.muscles.paths):
        points = mus.find("GeometryPath/PathPointSet/objects")
        assert len(points) == len(path)
        for p, (body, local) in zip(points, path):
            assert p.findtext("socket_parent_frame").removeprefix("/bodyset/") in bodies
            if body == "patella":  # moves in the tibia frame with knee flexion
                assert p.tag == "MovingPathPoint" and p.findtext("socket_parent_frame") == "/bodyset/tibia"
                assert all(p.findtext(f"socket_{c}_coordinate") in coordinates for c in "xyz")
            else:
                assert p.tag == "PathPoint" and p.findtext("socket_parent_frame") == f"/bodyset/{body}"
                np.testing.assert_array_equal(np.array(p.findtext("location").split(), float), local)
        for w in mus.iter("PathWrap"):
            assert w.findtext("wrap_object") in wraps
            start, end = map(int, w.findtext("range").split())
            assert 1 <= start and end == start + 1 <= len(path)
    n_wrapped = sum(1 for mus in muscles if mus.find(".//PathWrap") is not None)
    assert n_wrapped == 26 + sum(len(c.elements) for c in model.spec.wrap_cylinders)


def test_write_needs_osim_suffix(model, tmp_path):
    with pytest.raises(ValueError, match=".osim"):
        write_osim(model, tmp_path / "model.xml")


def test_cli_urdf_osim_writes_the_osim_beside_the_urdf(tmp_path, capsys):
    from hkf.cli import main

    out = tmp_path / "S01.urdf"
    assert main(["urdf", "--sex", "female", "--height", "1.65", "--mass", "60", "--osim", "-o", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["S01.hkf.json", "S01.osim", "S01.urdf", "S01_meshes"]
    assert f"wrote {tmp_path / 'S01.osim'}" in capsys.readouterr().out
    doc = ET.parse(tmp_path / "S01.osim").getroot()
    assert doc.find("Model").get("name") == "S01" and len(doc.findall(".//Thelen2003Muscle")) == 161


def test_opensim_labels_rename_and_sign_coordinate_columns():
    from hkf.opensim_export import opensim_labels

    labels, signs = opensim_labels(["time", "knee_flexion", "knee_flexion_generalized", "hip_flexion",
                                    "hip_adduction_generalized", "ankle_flexion", "knee_anterior", "ankle_tx",
                                    "knee_moment_x_tibia"])
    assert labels == ["time", "knee_angle_r", "knee_angle_r_generalized", "hip_flexion_r",
                      "hip_adduction_r_generalized", "ankle_angle_r", "knee_anterior", "ankle_tx", "knee_moment_x_tibia"]
    np.testing.assert_array_equal(signs, [1, -1, -1, 1, 1, 1, 1, 1, 1])
    back, back_signs = opensim_labels(labels, inverse=True)
    assert back == ["time", "knee_flexion", "knee_flexion_generalized", "hip_flexion", "hip_adduction_generalized",
                    "ankle_flexion", "knee_anterior", "ankle_tx", "knee_moment_x_tibia"]
    np.testing.assert_array_equal(back_signs, signs)
