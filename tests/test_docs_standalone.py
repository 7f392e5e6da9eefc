"""The documentation stands alone: nothing cites the private contract file the project began from,
and every reference to the contract, "docs/contract.md §N" (or "docs/contract.md section N" in
data files and generated text), names a section that docs/contract.md has."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = ROOT / "docs" / "contract.md"
SEARCHED = ["hkf", "urdf_gen", "models", "docs", "examples", "tests", "benchmarks", "README.md"]
SUFFIXES = {".py", ".md", ".csv", ".toml", ".txt", ".cff", ".json", ".yaml", ".yml"}

# Built from pieces so that this file does not match itself. A whole word: identifiers such as
# POSTURE_SPECS or SPECIFIC_TENSIONS_N_PER_CM2 are code, not citations.
_PRIVATE = re.compile(r"\b" + "SP" + r"EC\b")
_REFERENCE = re.compile(r"docs/contract\.md,?\s*(?:§|section\s+)(\d+(?:\s*(?:[,/–-]|and)\s*(?:§|section\s+)?\d+)*)")


def _files():
    for name in SEARCHED:
        path = ROOT / name
        paths = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        for p in paths:
            if p.suffix in SUFFIXES and "__pycache__" not in p.parts:
                yield p


def _sections() -> set[int]:
    """Numbers of the contract's level-2 headings ("## 8. Muscle paths and moment arms")."""
    return {int(m) for m in re.findall(r"^## (\d+)\. \S", CONTRACT.read_text(encoding="utf-8"), flags=re.M)}


def test_the_contract_has_sections_0_to_12():
    assert _sections() == set(range(13))


def test_the_contract_cites_the_thesis_in_full():
    text = " ".join(CONTRACT.read_text(encoding="utf-8").split())
    assert ("Kingston, D. C. (2019). Development of a full flexion 3D musculoskeletal model of the knee "
            "considering intersegmental contact and deep muscle activity during high knee flexion. "
            "PhD thesis, University of Waterloo") in text.replace("*", "")


def test_nothing_cites_the_private_contract_file():
    hits = []
    for path in _files():
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if _PRIVATE.search(line) or ("shared/" + "SP" + "EC") in line:
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not hits, "cite docs/contract.md instead:\n" + "\n".join(hits)


def test_every_contract_reference_names_an_existing_section():
    sections = _sections()
    found, bad = 0, []
    for path in _files():
        if path in (CONTRACT, Path(__file__).resolve()):  # this file holds wrong references on purpose
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            for match in _REFERENCE.finditer(line):
                found += 1
                for section in re.findall(r"\d+", match.group(1)):
                    if int(section) not in sections:
                        bad.append(f"{path.relative_to(ROOT)}:{number}: §{section}")
    assert found > 100, f"only {found} references to docs/contract.md found: is the pattern right?"
    assert not bad, "references to sections docs/contract.md does not have:\n" + "\n".join(bad)


@pytest.mark.parametrize("line", ["see docs/contract.md §14", "(docs/contract.md §8/§13)",
                                  "docs/contract.md section 99"])
def test_a_wrong_section_is_caught(line):
    numbers = [int(n) for m in _REFERENCE.finditer(line) for n in re.findall(r"\d+", m.group(1))]
    assert numbers and not set(numbers) <= _sections()
