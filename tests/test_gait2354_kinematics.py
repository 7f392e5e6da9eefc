"""hkf.kinematics on the real OpenSim Gait2354 walking trial, against the peer's IK.

The peer (OpenSim IK, ``subject01_walk1_ik.mot``) placed the hip centre where
its scaled model has it. With that hip centre (``hip=osim_hip_centre(...)``,
checked here against an independent reading of the .osim) the pipeline
(reconstruction, frames, Cardan angles) must follow the peer within 5° RMS.
Our default, the Harrington et al. (2007) regression, lies 35 mm anterior of
the peer's hip centre on this subject: the femur's long axis, and with it knee
flexion, then differs by a near-constant ~4.5°; it is checked for shape, and
its offset shown (a strict xfail records that it misses 5°).
"""

import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hkf import io
from hkf import kinematics as K

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "opensim_gait2354_subject01"
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared Gait2354 data absent ({DATA})")
log = logging.getLogger(__name__)


@pytest.fixture(scope="module")
def trials():
    static = io.read_trc(DATA / "subject01_static.trc")
    walk = io.read_trc(DATA / "subject01_walk1.trc")
    ik = io.read_mot(DATA / "subject01_walk1_ik.mot")
    return static, walk, ik, K.load_markerset("gait2354")


def peer_hjc(static, ms):
    """The hip centre of the peer's scaled model, carried to the static trial by its pelvis markers."""
    root = ET.parse(DATA / "subject01_simbody.osim").getroot()
    markers = {m.get("name"): np.array(m.findtext("location").split(), float) for m in root.iter("Marker")}
    hip = next(j for j in root.iter("CustomJoint") if j.get("name") == "hip_r")
    offset = next(f for f in hip.iter("PhysicalOffsetFrame") if f.get("name") == "pelvis_offset")
    hjc_pelvis = np.array(offset.findtext("translation").split(), float)
    labels = ms.clusters["pelvis"]  # R.ASIS, L.ASIS, V.Sacral: markers on the OpenSim pelvis
    fit = K.rigid_fit(np.stack([markers[lab] for lab in labels]),
                      np.stack([static.marker(lab).mean(axis=0) for lab in labels])[None])
    assert fit.rms[0] < 1e-3
    hjc = fit.rotation[0] @ hjc_pelvis + fit.translation[0]
    return K.JointCentre("hip", "peer model HJC (subject01_simbody.osim, hip_r)", hjc, hjc, 0.0)


def compare(poses, ik):
    """Knee-flexion RMS difference, hip-flexion R² and mean offset (ours - IK), degrees, 0.4–1.6 s."""
    angles = np.degrees(K.joint_angles(poses))
    t = poses.time_s[0] + np.arange(len(poses.time_s)) / poses.rate_hz  # the TRC's Time column is rounded to 1 ms
    sel = (t > 0.4 - 1e-6) & (t < 1.6 + 1e-6)
    knee_ik = -np.interp(t[sel], ik.time_s, ik.column("knee_angle_r"))  # Gait2354: negative in flexion
    hip_ik = np.interp(t[sel], ik.time_s, ik.column("hip_flexion_r"))
    knee_diff = angles[sel, 3] - knee_ik
    hip = angles[sel, 0]
    return {
        "knee_rms": float(np.sqrt(np.mean(knee_diff**2))),
        "knee_offset": float(np.mean(knee_diff)),
        "knee_sd": float(np.std(knee_diff)),
        "hip_r2": float(np.corrcoef(hip, hip_ik)[0, 1] ** 2),
        "hip_offset": float(np.mean(hip - hip_ik)),
    }


def test_osim_hip_centre_matches_an_independent_reading(trials):
    static, _, _, ms = trials
    ours = K.osim_hip_centre(DATA / "subject01_simbody.osim", static, ms)
    np.testing.assert_allclose(ours.proximal_local, peer_hjc(static, ms).proximal_local, atol=1e-12)
    assert "subject01_simbody.osim (hip_r)" in ours.method


def test_knee_and_hip_follow_peer_ik_with_the_peer_hjc(trials):
    static, walk, ik, ms = trials
    poses = K.segment_poses(walk, K.calibrate_static(static, ms, hip=K.osim_hip_centre(DATA / "subject01_simbody.osim",
                                                                             static, ms)))
    assert "lat_epicondyle" in poses.methods["reconstructed"] and "lat_malleolus" in poses.methods["reconstructed"]
    fig = compare(poses, ik)
    log.info("peer HJC: %s", fig)
    assert poses.methods["hip_centre"].startswith("OpenSim model subject01_simbody.osim")
    assert fig["knee_rms"] <= 5.0
    assert fig["hip_r2"] >= 0.95


def test_regression_hjc_follows_peer_ik_in_shape(trials):
    static, walk, ik, ms = trials
    cal = K.calibrate_static(static, ms)
    assert cal.methods["hip_centre"].startswith("Harrington et al. 2007")
    fig = compare(K.segment_poses(walk, cal), ik)
    log.info("Harrington HJC: %s", fig)
    assert fig["hip_r2"] >= 0.95
    assert fig["knee_sd"] <= 3.0  # same waveform; the offset comes from the HJC's AP position
    assert abs(fig["knee_offset"]) < 10.0 and abs(fig["hip_offset"]) < 10.0


@pytest.mark.xfail(strict=True, reason="Harrington HJC is 35 mm anterior of the peer model's: knee RMS 6.5° "
                                       "(mean offset -6.2°) against the peer IK")
def test_regression_hjc_knee_within_5_degrees(trials):
    static, walk, ik, ms = trials
    assert compare(K.segment_poses(walk, K.calibrate_static(static, ms)), ik)["knee_rms"] <= 5.0


def test_full_pipeline_on_a_subject_model(trials):
    """A model built from the static calibration (Calibration.subject): its chain meets the
    measured foot within a few mm in the static trial and within 25 mm while walking."""
    from hkf.model import build_model
    from hkf.urdf_gen.subject import Subject

    static, walk, _, ms = trials
    cal = K.calibrate_static(static, ms)
    model = build_model(cal.subject(Subject(sex="male", height_m=1.80, mass_kg=72.6)))

    def ankle_translations(kin):
        named = kin.coordinates()
        return np.column_stack([named[n] for n in ("ankle_tx", "ankle_ty", "ankle_tz")])

    standing = K.kinematics_from_markers(static, static, ms, model)
    assert np.abs(ankle_translations(standing)).max() < 0.005  # marker noise and sway only, m
    kin = K.kinematics_from_markers(static, walk, ms, model)
    assert kin.q.shape == (151, 20) and kin.v.shape == kin.a.shape == (151, 19)
    assert np.isfinite(kin.q).all() and np.isfinite(kin.a).all()
    named = kin.coordinates()
    assert 55 < named["knee_flexion"].max() < 75  # swing-phase peak of walking, degrees
    # soft-tissue motion of the clusters and the 1 cm knee rollback at 60°, m
    assert np.abs(ankle_translations(kin)).max() < 0.025
    pm = model.pin_model
    data = pm.createData()
    tau = np.array([pin.rnea(pm, data, kin.q[k], kin.v[k], kin.a[k]) for k in range(0, 151, 25)])
    assert np.isfinite(tau).all()
