"""Property tests: the lab-file readers raise only their documented errors.

Each reader gets 1000 generated files: near-valid ones (the format's own
header keys and layout, with runs of tabs, missing or extra fields, NaN,
zeros, infinities, empty and zero-row tables, wrong counts, random units and
unicode labels, all three line endings), the same with one random edit, and
random text or bytes. Whatever the file, a reader either returns a consistent
result or raises a :class:`hkf.errors.HkfError` (for these readers
:class:`hkf.io.LabFileError`, for the trial file :class:`hkf.trial.TrialError`).
Any other exception (IndexError, UnicodeDecodeError, a bare ValueError from
``float``, ...) fails the test. FileNotFoundError is documented for a path that
does not exist; every file here exists, so it is not allowed either.

To keep 1000 examples per reader cheap on a slow machine, Hypothesis draws the
structure (sizes, which header keys, which kind of file) and a seeded
``random.Random`` fills in the fields; a failure reports that seed, so it
reproduces.
"""

import json
import math
import random

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hkf import io
from hkf.errors import HkfError
from hkf.trial import read_trial_file

pytestmark = pytest.mark.slow  # 1000 examples per reader

FUZZ = settings(
    max_examples=1000, deadline=None, database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

LABELS = ["A", "B", "R.ASIS", "L ASIS", "knee_angle_r", "é", "膝", "x [mm]"]
BAD_LABELS = ["Frame#", "Time", "time", "", " ", "a\tb", "[deg]", "=", "A"]
NUMBERS = ["0", "1.5", "-2", "1e-3", "1000", "-0", "nan", ""]
BAD_NUMBERS = ["NaN", "inf", "-inf", "1e400", "abc", " ", "1,5", "0x10", "1_0", "\u0663", "\uff11", "--1", "1e",
               ".", "+", "\x00", "\u00e9", "0"]
TABS = ["\t"]
BAD_TABS = ["\t\t", "\t\t\t", " ", "\t \t", ","]
EOLS = ["\n", "\r\n", "\r"]
INSERTS = ["\t", "\n", "\r", "=", ",", "0", "\x00", "\ufeff", '"', "[", "é", "\U0001f9b5", "\x85", "\u2028"]


class Noisy(random.Random):
    """A seeded random source that picks the valid option, except with probability ``noise``."""

    def __init__(self, seed: int, noise: float):
        super().__init__(seed)
        self.noise = noise

    def word(self) -> str:
        """A short random string over all of unicode but surrogates."""
        return "".join(chr(self.choice([self.randrange(32, 127), self.randrange(0, 32), self.randrange(0xA0, 0xD800),
                                         self.randrange(0xE000, 0x110000)])) for _ in range(self.randrange(6)))

    def pick(self, good: list[str], bad: list[str] = ()) -> str:
        """One of ``good``; with probability ``noise`` one of ``bad`` or a random word instead."""
        if self.random() >= self.noise:
            return self.choice(good)
        return self.choice(list(bad)) if bad and self.random() < 0.8 else self.word()

    def count(self, n: int) -> int:
        """n, or with probability ``noise`` one more or less."""
        return n if self.random() >= self.noise else max(n + self.choice([-1, 1]), 0)


def mutate(rnd: Noisy, text: str) -> str:
    """The text, or (with probability ``noise``) the text with one random deletion, insertion or line swap."""
    if rnd.random() >= rnd.noise or not text:
        return text
    kind = rnd.choice(["delete", "insert", "swap"])
    i = rnd.randrange(len(text))
    if kind == "delete":
        return text[:i] + text[i + rnd.randint(1, 4):]
    if kind == "insert":
        return text[:i] + rnd.choice(INSERTS) + text[i:]
    lines = text.split("\n")
    a, b = rnd.randrange(len(lines)), rnd.randrange(len(lines))
    lines[a], lines[b] = lines[b], lines[a]
    return "\n".join(lines)


def file_content(structured):
    """A strategy of file bytes: ``structured(draw, rnd)`` text as UTF-8 (4 times in 6; valid, or with
    its fields and layout spoiled at one of three noise levels), random text or random bytes."""

    @st.composite
    def content(draw):
        kind = draw(st.integers(0, 5))
        if kind == 4:
            return draw(st.text(max_size=120)).encode("utf-8")
        if kind == 5:
            return draw(st.binary(max_size=120))
        rnd = Noisy(draw(st.integers(0, 2**32)), [0.0, 0.01, 0.05, 0.3][kind])
        return mutate(rnd, structured(draw, rnd)).encode("utf-8")

    return content()


def documented(read):
    """The reader's result, or None where it raised a documented (HkfError) error."""
    try:
        return read()
    except HkfError as exc:
        assert str(exc)
        return None


# --------------------------------------------------------------------------- TRC

TRC_KEYS = ["DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate", "OrigDataStartFrame",
            "OrigNumFrames"]


def trc_text(draw, rnd):
    n = draw(st.integers(0, 3))
    n_rows = draw(st.integers(0, 3))
    labels = [f"{rnd.pick(LABELS, BAD_LABELS)}{k}" if rnd.random() < 0.9 else rnd.pick(LABELS, BAD_LABELS)
              for k in range(n)]
    values = {
        "DataRate": rnd.pick(["100", "60.00", "120"], ["0", "-1", "nan", "inf"] + BAD_NUMBERS),
        "NumMarkers": rnd.pick([str(n)], [str(n + 1), f"{n}.0", "x", "-1", "1e3"]),
        "NumFrames": rnd.pick([str(n_rows)], ["7", "x", "2.5"]),
        "Units": rnd.pick(["mm", "m", "cm"], ["in", "", "MM", "\u00b5m", "mm mm"]),
    }
    keys = rnd.pick([TRC_KEYS], [TRC_KEYS[:5], TRC_KEYS[1:], TRC_KEYS[::-1], ["DataRate", "X"]])
    key_line = rnd.pick(TABS, BAD_TABS).join(keys)
    value_line = "".join(values.get(k, rnd.pick(NUMBERS, BAD_NUMBERS)) + rnd.pick(TABS, BAD_TABS + ["\t\t"])
                         for k in keys)
    label_line = "\t".join(["Frame#", "Time"] + [lab + rnd.pick(["\t\t"], ["", "\t"]) for lab in labels])
    axes = [rnd.pick([f"{c}{i + 1}"], [f"{c}{i}", "Q", ""]) for i in range(n) for c in "XYZ"]
    axis_line = "\t\t" + "\t".join(axes[: rnd.count(len(axes))])
    rows = []
    for k in range(n_rows):
        fields = [rnd.pick(NUMBERS, BAD_NUMBERS) for _ in range(rnd.count(3 * n))]
        time = rnd.pick([f"{k / 100:g}"], ["0", "", "nan", "-1"] + BAD_NUMBERS)
        rows.append("\t".join([str(k + 1), time] + fields) + rnd.pick(["", "\t"], ["\t\t\t\t", " "]))
    first = rnd.pick(["PathFileType\t4\t(X/Y/Z)\tf.trc"], ["PathFile", ""])
    blank = rnd.pick([[""], []], [["", ""]])
    return rnd.choice(EOLS).join([first, key_line, value_line, label_line, axis_line, *blank, *rows]) + "\n"


@FUZZ
@given(content=file_content(trc_text), up=st.sampled_from(["y", "z"]), zeros=st.booleans())
def test_fuzz_read_trc(tmp_path, content, up, zeros):
    path = tmp_path / "f.trc"
    path.write_bytes(content)
    m = documented(lambda: io.read_trc(path, up_axis=up, zero_is_missing=zeros))
    if m is not None:
        assert m.data.shape == (len(m.time_s), len(m.labels), 3) and len(m.time_s) >= 1
        assert (np.diff(m.time_s) > 0).all() and m.rate_hz > 0 and math.isfinite(m.rate_hz)
        assert set(m.missing_labels()) <= set(m.labels)
        assert not np.isinf(m.data).any()
        if zeros:
            assert not (m.data == 0).all(axis=2).any()


# ------------------------------------------------------------------- MOT / STO

MOT_KEYS = ["version", "nRows", "nColumns", "inDegrees", "DataType", "OpenSimVersion", "name"]


def mot_text(draw, rnd):
    labels = ["time"] + [f"{rnd.pick(LABELS, BAD_LABELS)}{k}" if rnd.random() < 0.9 else rnd.pick(LABELS, BAD_LABELS)
                         for k in range(draw(st.integers(0, 3)))]
    labels[0] = rnd.pick(["time"], ["Time", "frame", ""])
    n_rows = draw(st.integers(0, 3))
    values = {
        "nRows": rnd.pick([str(n_rows)], [str(n_rows + 1), "x", "1.0", "-1"]),
        "nColumns": rnd.pick([str(len(labels))], ["0", "-1", "1e9"]),
        "inDegrees": rnd.pick(["yes", "no"], ["Yes", "maybe", "", "true"]),
    }
    header = [rnd.pick(["walk", "Coordinates", ""], ["a=b", "endheader"])]
    for key in rnd.sample(MOT_KEYS, draw(st.integers(0, len(MOT_KEYS)))):
        header.append(f"{rnd.pick([key], ['', ' ', 'nRows'])}={values.get(key, rnd.pick(['1', '4.3'], ['']))}"
                      + rnd.pick(["", "\t\t"]))
    header += [rnd.pick(["", "Units are S.I. units"], ["a=b=c", "=", "endheader x"]) for _ in range(rnd.randint(0, 2))]
    end = rnd.pick(["endheader"], ["EndHeader", " endheader\t", "end header", ""])
    label_line = rnd.pick(["\t"], [" ", "\t\t", ","]).join(labels) + rnd.pick(["", "\t"])
    rows = []
    for k in range(n_rows):
        fields = [rnd.pick(NUMBERS, BAD_NUMBERS) for _ in range(rnd.count(len(labels) - 1))]
        time = rnd.pick([f"{k / 600:.4f}"], ["0", "nan", "-1"] + BAD_NUMBERS)
        rows.append(rnd.pick(["\t"], [" ", "  ", ","]).join([time] + fields))
    return rnd.choice(EOLS).join(header + [end, *rnd.pick([[]], [[""]]), label_line, *rows])


@FUZZ
@given(content=file_content(mot_text), suffix=st.sampled_from([".mot", ".sto"]))
def test_fuzz_read_mot_and_sto(tmp_path, content, suffix):
    path = tmp_path / f"f{suffix}"
    path.write_bytes(content)
    t = documented(lambda: (io.read_mot if suffix == ".mot" else io.read_sto)(path))
    if t is not None:
        assert t.data.shape == (len(t.time_s), len(t.labels)) and len(t.time_s) >= 1
        assert (np.diff(t.time_s) > 0).all() and t.in_degrees in (True, False, None)
        assert len(set(t.labels)) == len(t.labels) and "" not in t.labels
        assert not np.isinf(t.data).any()


# -------------------------------------------------------------------------- CSV

UNITS = ["s", "ms", "deg", "rad", "mm", "m", "N", "lbf", "N.mm", "V", "%BW"]
BAD_UNITS = ["", "[", "]", "s]", " "]


def csv_text(draw, rnd):
    names = [f"{rnd.pick(LABELS, BAD_LABELS)}{k}" if rnd.random() < 0.9 else rnd.pick(LABELS, BAD_LABELS)
             for k in range(draw(st.integers(0, 3)))]
    if rnd.pick([True], [False]):
        names.insert(rnd.randint(0, len(names)), "time")
    labelled = [f"{n} [{rnd.pick(UNITS, BAD_UNITS)}]" if rnd.random() < 0.5 else n for n in names]
    quote = rnd.pick([""], ['"'])
    header = ",".join(f"{quote}{lab}{quote}" for lab in labelled) + rnd.pick([""], [",", ",,"])
    rows = []
    for k in range(draw(st.integers(0, 3))):
        fields = [rnd.pick(NUMBERS, BAD_NUMBERS) for _ in range(rnd.count(len(names)))]
        rows.append(",".join(fields) + rnd.pick(["", ","], [",,", '"']))
    return rnd.choice(EOLS).join([header, *rnd.pick([[]], [[""], [",,"]]), *rows])


@st.composite
def csv_arguments(draw):
    """units= and require_units= as a caller might pass them."""
    rnd = Noisy(draw(st.integers(0, 2**32)), 0.2)
    labels = [f"{rnd.pick(LABELS, BAD_LABELS)}{k}" for k in range(3)]
    stated = {lab: rnd.pick(UNITS, BAD_UNITS) for lab in labels if rnd.random() < 0.5}
    units = [None, rnd.pick(UNITS, BAD_UNITS), stated]
    return units[draw(st.integers(0, 2))], [rnd.choice(labels) for _ in range(draw(st.integers(0, 2)))]


@FUZZ
@given(content=file_content(csv_text), arguments=csv_arguments())
def test_fuzz_read_csv(tmp_path, content, arguments):
    units, require = arguments
    path = tmp_path / "f.csv"
    path.write_bytes(content)
    t = documented(lambda: io.read_csv(path, units, require_units=require))
    if t is not None:
        assert t.data.shape == (len(t.time_s), len(t.labels)) and len(t.units) == len(t.labels)
        assert "time" not in t.labels and len(set(t.labels)) == len(t.labels)
        assert not np.isinf(t.data).any()


# ------------------------------------------------------------------ trial TOML

# key -> kind of value, per table of a trial file (as docs/ and hkf.trial describe them)
TOML_TABLES = {
    "subject": {"file": "str", "geometry_from_static": "bool", "name": "str", "sex": "str", "height_m": "num",
                "mass_kg": "num", "anthropometrics": "table", "landmarks": "table", "hip_centre_m": "3num"},
    "markers": {"static": "str", "dynamic": "str", "markerset": "str", "up_axis": "str", "prefix": "str",
                "hip": "str", "knee": "str", "ankle": "str"},
    "force_plates": {"file": "str", "external_loads": "str", "data_file": "str", "platform": "int",
                     "force": "3str", "cop": "3str", "moment": "3str", "reaction": "bool", "body": "str",
                     "threshold_n": "num", "name": "str"},
    "contact": {"source": "str", "posture": "str", "dataset": "str", "measured": "tables"},
    "options": {"cutoff_hz": "num", "specific_tension_n_per_cm2": "num", "crop": "str"},
}
STRINGS = ["none", "measured", "auto", "foot", "z", "y", "walk", "../x", "a/b", "", "trim", "harrington2007", "con"]


def typed(rnd, kind):
    """A value of the kind a trial key takes."""
    number = lambda: rnd.choice([0, 1, -1.5, 72.6, 1.8, 1e300, math.nan, math.inf, 10**30])
    return {
        "str": lambda: rnd.pick(STRINGS), "bool": lambda: rnd.random() < 0.5, "num": number,
        "int": lambda: rnd.choice([0, 1, 2, -1, 99]), "3num": lambda: [number() for _ in range(rnd.count(3))],
        "3str": lambda: [rnd.pick(STRINGS) for _ in range(rnd.count(3))],
        "table": lambda: {rnd.pick(STRINGS): rnd.choice([number(), [number()] * 3]) for _ in range(rnd.randint(0, 2))},
        "tables": lambda: [{rnd.pick(["file", "index", "region", "frame"]): rnd.pick(STRINGS)}
                           for _ in range(rnd.randint(0, 2))],
    }[kind]()


def toml_scalar(rnd):
    return rnd.choice([
        lambda: rnd.random() < 0.5, lambda: rnd.randint(-10**20, 10**20),
        lambda: rnd.choice([0.0, -1.5, 72.6, 1.8, 1e300, math.nan, math.inf]), lambda: rnd.pick(STRINGS),
    ])()


def toml_value(rnd, depth=0):
    """A random TOML value: scalar, array or inline table (two levels at most)."""
    kind = rnd.randrange(4) if depth < 2 else 0
    if kind == 2:
        return [toml_value(rnd, depth + 1) for _ in range(rnd.choice([0, 1, 2, 3, 3]))]
    if kind == 3:
        return {rnd.pick(STRINGS): toml_value(rnd, depth + 1) for _ in range(rnd.randint(0, 3))}
    return toml_scalar(rnd)


def toml_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {toml_text(v)}" for k, v in value.items()) + "}"


def trial_toml(draw, rnd):
    lines = [f"name = {toml_text(rnd.pick(STRINGS))}"] if rnd.random() < 0.5 else []
    for _ in range(draw(st.integers(0, 5))):
        table = rnd.pick(sorted(TOML_TABLES), ["extra", "name"])
        schema = TOML_TABLES.get(table, {"x": "str"})
        keys = {rnd.pick(sorted(schema), ["x", "mass", ""]) for _ in range(rnd.randint(0, 4))}
        lines.append(f"[[{table}]]" if table == "force_plates" and rnd.random() < 0.7 else f"[{table}]")
        for k in keys:
            value = typed(rnd, schema[k]) if k in schema and rnd.random() >= rnd.noise else toml_value(rnd)
            lines.append(f"{json.dumps(k, ensure_ascii=False)} = {toml_text(value)}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(content=file_content(trial_toml))
def test_fuzz_read_trial_file(tmp_path, content):
    path = tmp_path / "trial.toml"
    path.write_bytes(content)
    doc = documented(lambda: read_trial_file(path))
    assert doc is None or isinstance(doc, dict)
