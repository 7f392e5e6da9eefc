"""Rigid marker clusters: least-squares rigid fits (Kabsch/Umeyama) of each segment's cluster.

A cluster's static shape (its markers' mean static positions, m, static lab
frame) is fitted to every frame of a trial; the fit carries segment-fixed
points and detects deformed clusters (swapped labels, unit mistakes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hkf.frames import MarkerError, frame_runs
from hkf.io import MarkerData

from .markersets import MarkerSet
from .signal import fill_gaps


@dataclass(frozen=True)
class RigidFit:
    """Least-squares rigid motion of a cluster: measured ≈ rotation @ reference + translation.

    Attributes
    ----------
    rotation : ndarray, shape (F, 3, 3)
    translation : ndarray, shape (F, 3), m
    rms : ndarray, shape (F,)
        Root-mean-square marker residual per frame, m.
    residual : ndarray, shape (F, n)
        Residual distance of each marker, m.
    """

    rotation: np.ndarray
    translation: np.ndarray
    rms: np.ndarray
    residual: np.ndarray


def rigid_fit(reference: np.ndarray, measured: np.ndarray) -> RigidFit:
    """Kabsch / Umeyama (1991) least-squares rotation and translation, vectorised over frames.

    Minimises sum_i |R r_i + t - m_i|² with R a proper rotation: with the
    centred cross-covariance H = sum_i (r_i - r̄)(m_i - m̄)^T = U S V^T,
    R = V diag(1, 1, det(V U^T)) U^T and t = m̄ - R r̄.

    Parameters
    ----------
    reference : ndarray, shape (n, 3)
        Marker positions in the reference (cluster) frame, n >= 3 not collinear.
    measured : ndarray, shape (F, n, 3)
        The same markers, per frame.
    """
    ref = np.asarray(reference, dtype=float)
    meas = np.asarray(measured, dtype=float)
    c_ref, c_meas = ref.mean(axis=0), meas.mean(axis=1)
    h = np.einsum("ni,fnj->fij", ref - c_ref, meas - c_meas[:, None, :])
    u, _, vt = np.linalg.svd(h)
    v, ut = np.swapaxes(vt, 1, 2), np.swapaxes(u, 1, 2)
    d = np.ones((len(meas), 3))
    d[:, 2] = np.sign(np.linalg.det(v @ ut))
    rot = (v * d[:, None, :]) @ ut
    trans = c_meas - rot @ c_ref
    residual = np.linalg.norm(np.einsum("fij,nj->fni", rot, ref) + trans[:, None, :] - meas, axis=2)
    return RigidFit(rot, trans, np.sqrt(np.mean(residual**2, axis=1)), residual)


def cluster_shapes(static: MarkerData, markerset: MarkerSet, segments, max_gap: int) -> dict[str, np.ndarray]:
    """Mean static position (n, 3) of each cluster's markers: the cluster frames are the static lab frame."""
    labels = [lab for seg in segments for lab in markerset.clusters[seg]]
    filled = fill_gaps(static, labels, max_gap)
    refs = {}
    for seg in segments:
        ref = np.stack([filled.marker(lab).mean(axis=0) for lab in markerset.clusters[seg]])
        spread = np.linalg.svd(ref - ref.mean(axis=0), compute_uv=False)
        if spread[1] < 1e-3:
            raise MarkerError(
                f"{static.source}: cluster {seg} {markerset.clusters[seg]} is collinear in the static trial"
            )
        refs[seg] = ref
    return refs


def fit_clusters(trial: MarkerData, markerset: MarkerSet, refs: dict, segments, max_rms: float) -> dict[str, RigidFit]:
    fits = {}
    for seg in segments:
        labels = markerset.clusters[seg]
        fit = rigid_fit(refs[seg], np.stack([trial.marker(lab) for lab in labels], axis=1))
        bad = np.flatnonzero(fit.rms > max_rms)
        if bad.size:
            worst = labels[int(np.argmax(fit.residual[bad].max(axis=0)))]
            raise MarkerError(
                f"{trial.source}: cluster {seg} {labels} departs from its static shape by up to "
                f"{fit.rms.max() * 1e3:.1f} mm RMS (limit {max_rms * 1e3:.0f} mm) at frames "
                f"{frame_runs(bad, trial.time_s)}; worst marker {worst} (swapped labels, or units "
                f"differing from the static trial: {trial.source_units!r} here)"
            )
        fits[seg] = fit
    return fits
