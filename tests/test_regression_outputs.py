"""Outputs unchanged by restructuring: the demo postures and the shared walk against
``tests/regression/reference.npz``, written by ``tests/regression/make_reference.py``
with the code before the change (issue #15).

Tolerance: rtol = 1e-12 and, per array, atol = 1e-12 × max |reference| (the
scale of that quantity: N for forces, m for moment arms), so values near zero
are compared on the array's own scale. Regenerate the reference (against main)
only when the mechanics data legitimately change, and say so in the commit.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent / "regression"
REFERENCE = np.load(HERE / "reference.npz")


def _script():
    spec = importlib.util.spec_from_file_location("make_reference", HERE / "make_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def current():
    script = _script()
    if "walk_q" in REFERENCE and not script.WALK.is_dir():
        pytest.skip(f"shared walk absent ({script.WALK}); the reference has it")
    return script.compute(walk="walk_q" in REFERENCE)


@pytest.mark.parametrize("name", sorted(REFERENCE.files))
def test_output_matches_the_reference(current, name):
    ref = REFERENCE[name]
    assert name in current, f"{name} no longer computed"
    np.testing.assert_allclose(current[name], ref, rtol=1e-12, atol=1e-12 * float(np.abs(ref).max()), err_msg=name)


def test_reference_holds_every_computed_output(current):
    assert sorted(current) == sorted(REFERENCE.files)
