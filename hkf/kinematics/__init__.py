"""Kinematics from motion capture: markers to the model's q, v, a (docs/contract.md §5).

Pipeline, one plain function per step, vectorised over frames:

1. :func:`fill_gaps` -- cubic-spline fill of short NaN runs (at most ``max_gap``
   frames, default 10); longer runs, and runs at either end of the trial, are
   refused with a message naming marker and frames.
2. :func:`butterworth` -- 2nd-order 6 Hz low-pass applied forward and backward
   (zero lag), as in the thesis (§3.2.4, §5.2.3).
3. :func:`calibrate_static` -- static trial: the shape of each segment's marker
   cluster, and the landmarks and joint centres carried by each cluster
   (calibrated anatomical systems technique). Joint centres: SCoRE (Eq 5.1,
   :func:`functional_joint_centre`) or, without a functional trial, the
   Harrington et al. (2007) hip regression and the epicondyle midpoint for the
   knee; or the hip centre of a scaled OpenSim model (:func:`osim_hip_centre`).
   Marker sets without epicondyles or malleoli: knee and ankle centres on
   functional axes (SARA, :func:`functional_axis`) with virtual landmarks on
   them. The method used is recorded. :meth:`Calibration.subject` gives the subject
   model the calibrated lengths and hip centre.
4. :func:`segment_poses` -- dynamic trial: least-squares rigid fit of each
   cluster (:func:`rigid_fit`), landmarks reconstructed from it, segment frames
   of Appendix F with the origins of docs/contract.md §1 (:mod:`hkf.frames`).
5. :func:`model_coordinates` -- Z-X-Y Cardan angles (Eq 5.9), knee rollback
   law, ankle translations and the pelvis free-flyer pose: q of shape (F, 20)
   in the layout of :mod:`hkf.coordinates`.
6. :func:`tangent_derivatives` -- v and a (F, 19) by central differences in
   Pinocchio's tangent space.

:func:`kinematics_from_markers` runs all of them.

One module per step (each imports only the steps before it):

===========================  ==========================================================
:mod:`.markersets`           marker-set TOML files, landmark distance checks
:mod:`.signal`               Butterworth low-pass, gap filling (also used by :mod:`hkf.emg`)
:mod:`.clusters`             rigid cluster fits (Kabsch/Umeyama)
:mod:`.joint_centres`        hip regressions, SCoRE, SARA, OpenSim hip centre
:mod:`.calibration`          static-trial calibration (:func:`calibrate_static`)
:mod:`.poses`                segment poses of a dynamic trial, joint angles
:mod:`.model_motion`         q, v, a of the model (:class:`ModelKinematics`)
===========================  ==========================================================

This package re-exports the public names of those modules (``__all__``, the
package's public surface) together with :class:`~hkf.frames.MarkerError` and
:class:`~hkf.frames.Pose`, the error and the pose type of this pipeline.

Frames and signs (docs/contract.md §1, §2, docs/design.md): lab frame right-handed, Y up;
body frames x anterior, y superior, z right. Rotation matrices ``R`` map body
coordinates to lab coordinates (columns are the body axes). Relative rotations
are D = R_prox^T R_dist = Rz(θz) Rx(θx) Ry(θy); positive angles are flexion /
adduction / internal rotation (hip, knee) and dorsiflexion / adduction /
internal rotation (ankle) for the right leg; knee flexion is -θz because the
knee_flexion axis is -z.

Segment landmarks (canonical names in marker-set TOML files):

=============  =========================================================
pelvis         ``r_asis``, ``l_asis``, ``mid_psis``
femur          ``greater_trochanter``, ``lat_epicondyle``, ``med_epicondyle``
tibia          ``lat_malleolus``, ``med_malleolus``, ``patella`` (static pose only)
foot           ``heel``, ``toe``
=============  =========================================================
"""

from hkf.frames import MarkerError, Pose

from .calibration import Calibration, calibrate_static
from .clusters import RigidFit, rigid_fit
from .joint_centres import (
    AXIS_CENTRES, DEFAULT_WIDTH, JointCentre, ScoreResult, bell_hjc, functional_axis, functional_joint_centre,
    harrington_hjc, osim_hip_centre, sara, score, score_nearest,
)
from .markersets import LANDMARK_SEGMENT, SEGMENTS, MarkerSet, MarkerSetError, load_markerset
from .model_motion import (
    ModelKinematics, kinematics_from_markers, model_coordinates, model_kinematics, tangent_derivatives,
)
from .poses import SegmentPoses, align_knee_to_model, joint_angles, segment_poses
from .signal import butterworth, effective_cutoff, fill_gaps

__all__ = [
    "SEGMENTS", "LANDMARK_SEGMENT", "MarkerError", "MarkerSetError", "MarkerSet", "load_markerset",
    "butterworth", "effective_cutoff", "fill_gaps", "RigidFit", "rigid_fit", "Pose",
    "harrington_hjc", "bell_hjc", "ScoreResult", "score", "score_nearest", "sara", "JointCentre",
    "AXIS_CENTRES", "DEFAULT_WIDTH", "functional_joint_centre", "functional_axis", "osim_hip_centre",
    "Calibration", "calibrate_static", "SegmentPoses", "segment_poses", "joint_angles", "align_knee_to_model",
    "model_coordinates", "tangent_derivatives", "ModelKinematics", "model_kinematics", "kinematics_from_markers",
]
