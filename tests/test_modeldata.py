"""The generic muscle set and landmarks (docs/contract.md §3): counts, thesis spot values, decisions, validation."""

import shutil

import numpy as np
import pytest

from hkf.modeldata import (
    ModelDataError,
    data_path,
    load_landmarks,
    load_muscle_set,
    read_table,
)


@pytest.fixture(scope="module")
def ms():
    return load_muscle_set()


def partition(ms, name):
    return ms.partition_names.index(name)


def test_counts(ms):
    assert ms.n_elements == 161
    assert len(ms.partition_names) == 56
    assert len(ms.muscle_names) == 38
    assert ms.elements_per_partition.sum() == 161
    assert sum(len(v) for v in ms.via_points) == 104


@pytest.mark.parametrize(
    "name, n",
    [("Vastus Lateralis (superior)", 2), ("Vastus Lateralis (inferior)", 6), ("Adductor Longus", 6),
     ("Gluteus Maximus (superior)", 6), ("Biceps Femoris Longus", 1), ("Soleus (medial)", 3),
     ("Vastus Medialis (superior)", 6), ("Quadratus Femoris", 4)],
)
def test_elements_per_partition(ms, name, n):
    assert ms.elements_per_partition[partition(ms, name)] == n


def test_thesis_spot_values(ms):
    assert ms.muscle_pcsa_m2[partition(ms, "Gluteus Medius (inferior)")] == pytest.approx(60.8e-4)
    assert np.degrees(ms.pennation_rad[partition(ms, "Soleus (medial)")]) == pytest.approx(64.5)
    assert ms.fibre_length_m[partition(ms, "Sartorius (proximal)")] == pytest.approx(0.433)
    # Element PCSA = partition PCSA / elements (TLEM convention): VL superior 59 cm² over 2.
    vl = [i for i, p in enumerate(ms.partition_of_element) if ms.partition_names[p] == "Vastus Lateralis (superior)"]
    assert ms.element_pcsa_m2[vl] == pytest.approx([29.5e-4, 29.5e-4])
    assert ms.max_force_n(30.0)[vl[0]] == pytest.approx(30 * 29.5)
    i = ms.element_names.index("Tibialis Anterior 1")
    assert ms.origin_m[i] == pytest.approx([0.0578, -0.4665, 0.0426])
    assert ms.insertion_m[i] == pytest.approx([0.1455, -0.8706, 0.0179])


def test_source_frame_orientation_matches_anatomy(ms):
    """docs/contract.md §1: adductor origins medial (Z<0), gluteus medius origins lateral, foot insertions Y −80…−97 cm."""
    gmed = [i for i, n in enumerate(ms.element_names) if n.startswith("Gluteus Medius")]
    assert ms.origin_m[gmed, 2].mean() > 0
    assert np.all(ms.origin_m[gmed, 2] > -0.05)  # all well lateral of the midline (z = −9 cm)
    for i, name in enumerate(ms.element_names):
        if name.startswith("Adductor"):
            assert ms.origin_m[i, 2] < 0
        if ms.insertion_segment[i] == 1:
            assert -0.975 <= ms.insertion_m[i, 1] <= -0.80


def test_via_point_groups_follow_spec(ms):
    """The garbled via table read as docs/contract.md §3 says."""
    expected = {"Psoas Major": (1, {5}), "Sartorius (proximal)": (13, {4}), "Sartorius (distal)": (1, {4}),
                "Semitendinosus": (7, {2}), "Tibialis Anterior": (2, {2, 1}),
                "Tibialis Posterior (medial)": (11, {2}), "Tibialis Posterior (lateral)": (10, {2}),
                "Extensor Hallucis Longus": (13, {2, 1}), "Gracilis": (8, {2})}
    for name, (n, segs) in expected.items():
        vias = ms.via_points[partition(ms, name)]
        assert len(vias) == n, name
        assert {s for s, _ in vias} == segs, name


def test_via_points_lie_between_origin_and_insertion(ms):
    """In path order, each via point projects between origin and insertion, monotonically."""
    for i in range(ms.n_elements):
        vias = [p for _, p in ms.via_points[ms.partition_of_element[i]]]
        if not vias:
            continue
        o, e = ms.origin_m[i], ms.insertion_m[i]
        d = e - o
        t = [float((p - o) @ d / (d @ d)) for p in vias]
        assert all(-0.05 <= x <= 1.05 for x in t), ms.element_names[i]
        assert all(b >= a - 0.02 for a, b in zip(t, t[1:])), ms.element_names[i]


def test_via_point_segments_are_on_the_path(ms):
    """A via point's segment is the origin's, the insertion's, or one the path crosses."""
    order = {5: 0, 4: 1, 2: 2, 3: 2, 1: 3}  # pelvis, femur, tibia/patella, foot along the chain
    for i in range(ms.n_elements):
        lo, hi = sorted((order[ms.origin_segment[i]], order[ms.insertion_segment[i]]))
        for seg, _ in ms.via_points[ms.partition_of_element[i]]:
            assert lo <= order[seg] <= hi, ms.element_names[i]


def test_adductor_magnus_distal_decision(ms):
    """Raw segment 2 (tibia) at Y = −36.3 cm is above the KJC: the decision is femur (4)."""
    lm = load_landmarks()
    kjc_y = lm["knee_joint_centre"][1][1]
    idx = [i for i, p in enumerate(ms.partition_of_element) if ms.partition_names[p] == "Adductor Magnus (distal)"]
    assert len(idx) == 3
    for i in idx:
        assert ms.insertion_segment_raw[i] == 2
        assert ms.insertion_segment[i] == 4
        assert ms.insertion_m[i, 1] > kjc_y + 0.03  # well above the knee: on the femur
    rows = [r for r in read_table("muscle_elements.csv") if r["partition_id"] == "5"]
    assert all("adductor tubercle" in r["correction"] for r in rows)


def test_obturator_externus_tendon_pcsa_decision(ms):
    rows = {r["partition"]: r for r in read_table("muscle_partitions.csv")}
    sup = rows["Obturator Externus (superior)"]
    assert sup["tendon_pcsa_cm2_raw"] == "(blank)" and float(sup["tendon_pcsa_cm2"]) == 0.1
    assert "missing" in sup["correction"]
    assert rows["Soleus (lateral)"]["name_in_thesis"] == "Sorius (lateral)"


def test_38_muscles_group_biceps_heads_keep_gastrocnemii(ms):
    assert "Biceps Femoris" in ms.muscle_names
    assert {"Gastrocnemius Lateralis", "Gastrocnemius Medialis"} <= set(ms.muscle_names)
    bf = ms.muscle_names.index("Biceps Femoris")
    assert sum(ms.muscle_of_partition == bf) == 2


def test_donor_segment_lengths():
    """Donor 1.74 m: femur 0.40–0.44 m, tibia 0.37–0.42 m (docs/contract.md §3)."""
    lm = {k: p for k, (_, p) in load_landmarks().items()}
    assert 0.40 <= np.linalg.norm(lm["hip_joint_centre"] - lm["knee_joint_centre"]) <= 0.44
    assert 0.37 <= np.linalg.norm(lm["knee_joint_centre"] - lm["ankle_joint_centre"]) <= 0.42
    assert 0.23 <= np.linalg.norm(lm["toe"] - lm["heel"]) <= 0.28
    assert 0.22 <= np.linalg.norm(lm["right_asis"] - lm["left_asis"]) <= 0.30
    kjc = 0.5 * (lm["lateral_epicondyle"] + lm["medial_epicondyle"])
    assert np.allclose(kjc, lm["knee_joint_centre"], atol=1e-4)


def test_attachments_lie_near_their_segments(ms):
    """Each attachment is within a few cm of its segment's bone line (joint centre to joint centre)."""
    lm = {k: p for k, (_, p) in load_landmarks().items()}
    lines = {4: (lm["hip_joint_centre"], lm["knee_joint_centre"], 0.10),  # trochanteric ITB insertions
             2: (lm["knee_joint_centre"], lm["ankle_joint_centre"], 0.08),
             1: (lm["heel"], lm["toe"], 0.08)}
    pelvis_centre = 0.25 * (lm["right_asis"] + lm["left_asis"] + lm["right_psis"] + lm["left_psis"])
    for pts, segs in ((ms.origin_m, ms.origin_segment), (ms.insertion_m, ms.insertion_segment)):
        for p, s in zip(pts, segs):
            if s == 5:
                assert np.linalg.norm(p - pelvis_centre) < 0.25
            elif s == 3:
                assert np.linalg.norm(p - lm["knee_joint_centre"]) < 0.09
            else:
                a, b, tol = lines[s]
                d = b - a
                t = np.clip((p - a) @ d / (d @ d), -0.15, 1.15)
                assert np.linalg.norm(p - (a + t * d)) < tol


def _copy_data(tmp_path):
    for name in ("muscle_partitions.csv", "muscle_elements.csv", "via_points.csv"):
        shutil.copy(data_path(name), tmp_path / name)
    return tmp_path


def _edit(path, line_no, column, value):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    import csv
    import io

    row = next(csv.reader(io.StringIO(lines[line_no - 1])))
    row[header.index(column)] = value
    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow(row)
    lines[line_no - 1] = buf.getvalue()
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    "file, line, column, value, message",
    [
        ("muscle_elements.csv", 7, "origin_segment", "7", "line 7: column 'origin_segment'"),
        ("muscle_elements.csv", 9, "insertion_y_cm", "nan", "line 9: column 'insertion_y_cm' is not finite"),
        ("muscle_elements.csv", 9, "insertion_y_cm", "", "line 9: column 'insertion_y_cm' is not a number"),
        ("muscle_elements.csv", 12, "origin_x_cm", "462.0", "line 12: column 'origin_x_cm' = 462.0 is outside"),
        ("muscle_partitions.csv", 4, "muscle_pcsa_cm2", "0.0015", "line 4: column 'muscle_pcsa_cm2'"),
        ("via_points.csv", 3, "segment", "x", "line 3: column 'segment'"),
    ],
)
def test_loader_names_the_bad_row(tmp_path, file, line, column, value, message):
    d = _copy_data(tmp_path)
    _edit(d / file, line, column, value)
    with pytest.raises(ModelDataError, match=message.replace("(", r"\(").replace(")", r"\)")) as err:
        load_muscle_set(d)
    assert file in str(err.value)


def test_loader_rejects_wrong_count(tmp_path):
    d = _copy_data(tmp_path)
    lines = (d / "muscle_elements.csv").read_text().splitlines()
    (d / "muscle_elements.csv").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(ModelDataError, match="160 elements, expected 161"):
        load_muscle_set(d)


def test_loader_rejects_partition_count_mismatch(tmp_path):
    d = _copy_data(tmp_path)
    _edit(d / "muscle_elements.csv", 162, "partition_id", "55")  # last VM (superior) element moved to VM (mid)
    with pytest.raises(ModelDataError, match="declares 2 elements but muscle_elements.csv has 3"):
        load_muscle_set(d)
