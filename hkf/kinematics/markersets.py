"""Marker sets: which markers are which landmark and form each segment's cluster (TOML files).

A marker set maps canonical landmark names (:data:`LANDMARK_SEGMENT`) to the
labels of a lab's markers, and each segment of :data:`SEGMENTS` to a
technical cluster of at least three markers. Shipped sets live in
``models/markersets`` (package ``hkf.models``). Also the plausibility checks of
landmark distances (m) that catch files in the wrong units.
"""

from __future__ import annotations

import importlib.resources
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hkf.coordinates import BODY_LINKS
from hkf.errors import HkfError
from hkf.frames import MarkerError, frame_runs
from hkf.io import MarkerData

#: The segments that carry marker clusters: the model's rigid bodies.
SEGMENTS = BODY_LINKS
#: Segment that carries each landmark.
LANDMARK_SEGMENT = {
    "r_asis": "pelvis", "l_asis": "pelvis", "mid_psis": "pelvis",
    "greater_trochanter": "femur", "lat_epicondyle": "femur", "med_epicondyle": "femur",
    "lat_malleolus": "tibia", "med_malleolus": "tibia",
    "heel": "foot", "toe": "foot",
    "patella": "tibia",  # static pose only: places a functional knee axis' centre (functional_axis)
}

#: Plausible adult distances (m); a value 1000x off means the file's units are wrong.
PLAUSIBLE_DISTANCES_M = {
    "pelvis width": (0.15, 0.45),
    "knee width": (0.05, 0.18),
    "ankle width": (0.03, 0.13),
    "foot length": (0.10, 0.40),
    "femur length": (0.25, 0.60),
    "tibia length": (0.25, 0.60),
}


class MarkerSetError(HkfError):
    """A marker set is malformed or lacks a landmark that the chosen method needs."""


@dataclass(frozen=True)
class MarkerSet:
    """Which marker is which landmark, and which markers form each segment's cluster.

    Attributes
    ----------
    name : str
        Marker-set name.
    landmarks : dict of str to tuple of str
        Landmark (canonical name, see module docstring) -> marker labels whose
        mean is the landmark.
    clusters : dict of str to tuple of str
        Segment -> at least three markers fixed to it (a technical cluster).
    femur_lateral : str
        Landmark giving the femur's lateral direction: ``greater_trochanter``
        as in Appendix F, or ``lat_epicondyle`` where the set has no trochanter.
    description : str
        Free text from the file.
    source : str
        The TOML file.
    """

    name: str
    landmarks: dict[str, tuple[str, ...]]
    clusters: dict[str, tuple[str, ...]]
    femur_lateral: str
    description: str = ""
    source: str = ""

    def require(self, landmark: str, purpose: str) -> tuple[str, ...]:
        """Marker labels of a landmark; MarkerSetError naming it and its purpose if absent."""
        try:
            return self.landmarks[landmark]
        except KeyError:
            raise MarkerSetError(
                f"marker set {self.name!r} ({self.source}) has no landmark {landmark!r}, needed for {purpose}"
            ) from None


def load_markerset(name: str | Path) -> MarkerSet:
    """Load a marker set: a shipped name (``"gait2354"``, ``"generic_cluster"``) or a TOML path.

    Shipped sets live in ``models/markersets/NAME.toml`` (package ``hkf.models``).
    The file has ``name``, ``description``, ``femur_lateral``, a ``[landmarks]``
    table (landmark = label or list of labels) and a ``[clusters]`` table
    (segment = list of at least three labels) for each of pelvis, femur, tibia, foot.

    Raises
    ------
    MarkerSetError
        Unknown landmark or segment, short cluster, bad femur_lateral (naming the key and file).
    """
    path = Path(name)
    if path.suffix == ".toml":
        text, source = path.read_text(encoding="utf-8"), str(path)
    else:
        folder = importlib.resources.files("hkf.models") / "markersets"
        res = folder / f"{name}.toml"
        if not res.is_file():
            shipped = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))
            raise FileNotFoundError(f"no shipped marker set {name!r}; shipped: {shipped}")
        text, source = res.read_text(encoding="utf-8"), f"hkf.models/markersets/{name}.toml"
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MarkerSetError(f"{source}: {exc}") from None

    def labels(value, key: str) -> tuple[str, ...]:
        items = (value,) if isinstance(value, str) else tuple(value) if isinstance(value, list) else ()
        if not items or not all(isinstance(s, str) and s for s in items):
            raise MarkerSetError(f"{source}: {key} must be a marker label or a list of labels, got {value!r}")
        return items

    landmarks = {}
    for key, value in raw.get("landmarks", {}).items():
        if key not in LANDMARK_SEGMENT:
            raise MarkerSetError(f"{source}: [landmarks] {key!r} is not one of {sorted(LANDMARK_SEGMENT)}")
        landmarks[key] = labels(value, f"[landmarks] {key}")
    clusters = {}
    for key, value in raw.get("clusters", {}).items():
        if key not in SEGMENTS:
            raise MarkerSetError(f"{source}: [clusters] {key!r} is not one of {SEGMENTS}")
        clusters[key] = labels(value, f"[clusters] {key}")
        if len(set(clusters[key])) < 3:
            raise MarkerSetError(f"{source}: [clusters] {key} needs at least three distinct markers")
    missing = [s for s in SEGMENTS if s not in clusters]
    if missing:
        raise MarkerSetError(f"{source}: [clusters] lacks {missing}")
    lateral = raw.get("femur_lateral", "greater_trochanter")
    if lateral not in ("greater_trochanter", "lat_epicondyle"):
        raise MarkerSetError(f"{source}: femur_lateral {lateral!r} is neither greater_trochanter nor lat_epicondyle")
    return MarkerSet(raw.get("name", path.stem), landmarks, clusters, lateral, raw.get("description", ""), source)


def landmark_trajectory(markers: MarkerData, markerset: MarkerSet, name: str) -> np.ndarray:
    return np.mean([markers.marker(lab) for lab in markerset.landmarks[name]], axis=0)


def check_distance(what: str, a: np.ndarray, b: np.ndarray, names: str, markers: MarkerData) -> None:
    lo, hi = PLAUSIBLE_DISTANCES_M[what]
    dist = np.linalg.norm(a - b, axis=-1)
    bad = np.flatnonzero((dist < lo) | (dist > hi))
    if bad.size:
        raise MarkerError(
            f"{markers.source}: {what} {names} is {np.median(dist[bad]):.4g} m at frames "
            f"{frame_runs(bad, markers.time_s)}, outside the plausible {lo}–{hi} m; the file states units "
            f"{markers.source_units!r}: are they right?"
        )
