"""Layering of the source tree (issue #15): no import cycle, urdf_gen on hkf's leaf modules only.

The import graph is read from the source (every ``import`` statement, also those
inside functions), so it holds whatever order modules are imported in.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# folder → the package it is installed as (pyproject.toml [tool.setuptools] package-dir)
FOLDERS = {"hkf": "hkf", "urdf_gen": "hkf.urdf_gen"}
LEAVES = {"hkf.errors", "hkf.frames", "hkf.coordinates"}


def _modules() -> dict:
    """Module name → (path, is_package) of every module of hkf and hkf.urdf_gen."""
    out = {}
    for folder, package in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts = parts[:-1]
            out[".".join([package, *parts])] = (path, is_package)
    return out


MODULES = _modules()


def _imports(name: str) -> set:
    """hkf modules that module ``name`` imports (a package's names resolve to its submodules when they are ones)."""
    path, is_package = MODULES[name]
    here = name if is_package else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = here.split(".")[: len(here.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


GRAPH = {name: _imports(name) for name in MODULES}


def test_graph_covers_the_modules_that_moved():
    assert {"hkf.coordinates", "hkf.kinematics.signal", "hkf.contact.measured", "hkf.pressure.files",
            "hkf.movements.phases", "hkf.urdf_gen.build"} <= set(MODULES)
    assert "hkf.kinematics.signal" in GRAPH["hkf.emg"]  # the resolver sees relative and absolute imports


def test_no_import_cycle():
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(GRAPH[node]):
            if nxt == node.rpartition(".")[0] and MODULES[nxt][1]:
                continue  # a submodule importing its own package's __init__ is how packages load
            if state.get(nxt) == "open":
                cycle = stack[stack.index(nxt):] + [nxt]
                raise AssertionError("import cycle: " + " → ".join(cycle))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for name in sorted(GRAPH):
        if name not in state:
            visit(name)


def test_urdf_gen_is_given_data_and_uses_only_hkf_leaf_modules():
    for name, deps in GRAPH.items():
        if name.startswith("hkf.urdf_gen"):
            outside = {d for d in deps if not d.startswith("hkf.urdf_gen")}
            assert outside <= LEAVES, f"{name} imports {sorted(outside - LEAVES)}"
    for leaf in LEAVES:
        assert GRAPH[leaf] <= {"hkf.errors"}, f"{leaf} imports {sorted(GRAPH[leaf])}"


def test_emg_needs_only_the_signal_module_of_kinematics():
    assert {d for d in GRAPH["hkf.emg"] if d.startswith("hkf.kinematics")} == {"hkf.kinematics.signal"}


def test_no_import_path_tricks():
    for name, (path, _) in MODULES.items():
        text = path.read_text(encoding="utf-8")
        assert "__path__" not in text and "sys.path" not in text, name


def test_only_hkf_coordinates_states_the_coordinate_layout():
    """The joint table, the q/v offsets, the prismatic names and the rollback constant are written once."""
    restated = {
        "rollback constant": "0.03 / math.pi",
        "prismatic names": '"knee_anterior", "ankle_tx"',
        "ankle translation names": '"ankle_tx", "ankle_ty", "ankle_tz"',
        "intermediate links": '"hip_z"',
        "q offset of the joints": "7 + i",
        "v offset of the joints": "6 + i",
        "knee flexion axis": "(0, 0, -1)",
    }
    for name, (path, _) in MODULES.items():
        if name == "hkf.coordinates":
            continue
        text = path.read_text(encoding="utf-8")
        for what, pattern in restated.items():
            assert pattern not in text, f"{name} restates the {what} ({pattern!r}); use hkf.coordinates"
