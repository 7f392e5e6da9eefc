"""Segment meshes (hkf.urdf_gen.meshes): placed on their bodies' landmarks, closed, and loadable
from the URDF by Pinocchio and yourdfpy."""

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from scipy.spatial import cKDTree

from hkf.cli import main
from hkf.model import build_model, load_model
from hkf.urdf_gen.meshes import MESH_BODIES, VIEW_BODIES, segment_meshes

MIRROR = np.array([1.0, 1.0, -1.0])  # the pelvis mesh covers both hemipelves


@pytest.fixture(scope="module", params=[{}, {"sex": "female", "height_m": 1.55, "mass_kg": 50.0}],
                ids=["generic_male", "short_female"])
def model(request):
    return build_model(**request.param)


def _reference_points(model, body: str) -> np.ndarray:
    """Landmarks, muscle path points and joint centres of ``body``, in its frame (m)."""
    spec = model.spec
    pts = [p for b, p in spec.landmarks.values() if b == body]
    pts += [p for path in spec.muscles.paths for b, p in path if b == body]
    pts.append(np.zeros(3))  # the proximal joint centre (or the patella's distal pole)
    pts = np.array(pts)
    return np.vstack([pts, pts * MIRROR]) if body == "pelvis" else pts


def _landmark(model, name: str) -> np.ndarray:
    return np.asarray(model.spec.landmarks[name][1])


def test_every_vertex_lies_near_its_segment_and_the_meshes_are_closed(model):
    meshes = segment_meshes(model.spec)
    assert tuple(meshes) == VIEW_BODIES
    for body, mesh in meshes.items():
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume, body
        distance, _ = cKDTree(_reference_points(model, body)).query(mesh.vertices)
        assert distance.max() < 0.04, (body, distance.max())  # within 4 cm of a landmark or attachment


def test_bones_span_their_joint_centres(model):
    meshes = segment_meshes(model.spec, MESH_BODIES)
    lo, hi = meshes["femur"].bounds
    kjc = _landmark(model, "knee_joint_centre")
    assert hi[1] > 0.0 and lo[1] < kjc[1]  # from above the hip joint centre to below the knee joint centre
    lo, hi = meshes["tibia"].bounds
    ajc = _landmark(model, "ankle_joint_centre")
    assert hi[1] > -0.03 and lo[1] < ajc[1]
    lo, hi = meshes["foot"].bounds
    assert lo[0] < _landmark(model, "heel")[0] and hi[0] > _landmark(model, "toe")[0]
    lo, hi = meshes["pelvis"].bounds
    assert lo[2] < _landmark(model, "left_asis")[2] and hi[2] > _landmark(model, "right_asis")[2]


def test_urdf_meshes_load_in_pinocchio_and_yourdfpy_on_the_right_bodies(tmp_path, capsys):
    out = tmp_path / "S.urdf"
    assert main(["urdf", "--sex", "male", "--height", "1.8", "--mass", "80", "-o", str(out)]) == 0
    assert all((tmp_path / "S_meshes" / f"{b}.stl").is_file() for b in MESH_BODIES)
    assert "wrote " + str(tmp_path / "S_meshes" / "femur.stl") in capsys.readouterr().out
    hkf_model = load_model(out)  # the visual tags leave the kinematic model as it was
    model = pin.buildModelFromUrdf(str(out), pin.JointModelFreeFlyer())
    assert model.nq == hkf_model.pin_model.nq == 20
    data = model.createData()
    q = hkf_model.q_from_coordinates({"hip_flexion": 70, "knee_flexion": 120, "ankle_flexion": 20,
                                      "hip_adduction": 10}, degrees=True, pelvis_position_m=[0.3, 0.9, -0.1])
    pin.framesForwardKinematics(model, data, q)
    meshes = segment_meshes(hkf_model.spec, MESH_BODIES)
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        geom = pin.buildGeomFromUrdf(model, str(out), kind, package_dirs=[str(tmp_path)])
        assert len(geom.geometryObjects) == 4
        gdata = pin.GeometryData(geom)
        pin.updateGeometryPlacements(model, data, geom, gdata)
        for k, obj in enumerate(geom.geometryObjects):
            body = model.frames[obj.parentFrame].name
            assert body == MESH_BODIES[k] and obj.meshPath.endswith(f"S_meshes/{body}.stl")
            assert np.allclose(obj.placement.homogeneous, np.eye(4))
            # the mesh moves with its body: at a flexed pose it surrounds the body's landmarks (lab frame)
            M = gdata.oMg[k]
            assert M.isApprox(data.oMf[model.getFrameId(body)])
            lo, hi = meshes[body].bounds
            for name, (b, _) in hkf_model.spec.landmarks.items():
                if b == body:
                    local = M.actInv(data.oMf[model.getFrameId(f"lm_{name}")].translation)
                    assert np.all(local > lo - 0.01) and np.all(local < hi + 0.01), (body, name)
    robot = yourdfpy.URDF.load(str(out))  # meshes found relative to the URDF
    assert sorted(robot.scene.geometry) == sorted(f"{b}.stl" for b in MESH_BODIES)
    for b in MESH_BODIES:
        assert len(robot.link_map[b].visuals) == len(robot.link_map[b].collisions) == 1


def test_no_meshes_flag(tmp_path, capsys):
    out = tmp_path / "S.urdf"
    assert main(["urdf", "--sex", "female", "--height", "1.6", "--mass", "60", "--no-meshes", "-o", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["S.hkf.json", "S.urdf"]
    assert "<visual>" not in out.read_text()
