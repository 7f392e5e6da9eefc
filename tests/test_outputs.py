"""Output folders are never half-written (hkf.outputs): atomic replacement, manifest, lock, refusal,
and a fault-injection test that kills writers at random times."""

import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from hkf import outputs
from hkf.cli import main
from hkf.outputs import MANIFEST, OutputError, output_folder, read_manifest, verify_manifest


def _write(target, files, **kw):
    with output_folder(target, **kw) as tmp:
        for name, text in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_text(text)
    return verify_manifest(target)


def _leftovers(parent: Path, name: str) -> list:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}.hkf-"))


def test_folder_written_with_manifest_and_rerun_replaces_it(tmp_path):
    target = tmp_path / "out"
    doc = _write(target, {"a_contact.sto": "1", "a_no_contact.sto": "2", "sub/x.csv": "3"}, command="hkf run a")
    assert sorted(doc["files"]) == ["a_contact.sto", "a_no_contact.sto", "sub/x.csv"]
    assert doc["command"] == "hkf run a"
    _write(target, {"a_no_contact.sto": "new"})  # a condition no longer written disappears
    assert sorted(p.name for p in target.iterdir()) == ["a_no_contact.sto", MANIFEST]
    assert (target / "a_no_contact.sto").read_text() == "new"
    assert _leftovers(tmp_path, "out") == []


def test_failure_while_writing_leaves_the_old_results(tmp_path):
    target = tmp_path / "out"
    _write(target, {"old.csv": "old"})
    with pytest.raises(RuntimeError):
        with output_folder(target) as tmp:
            (tmp / "new.csv").write_text("half")
            raise RuntimeError("boom")
    assert verify_manifest(target)["files"].keys() == {"old.csv"}
    assert _leftovers(tmp_path, "out") == []


def test_non_hkf_folder_or_file_is_refused(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.docx").write_text("precious")
    with pytest.raises(OutputError, match=r"mine is not empty and is not an hkf output folder .*--overwrite"):
        _write(mine, {"a.csv": "1"})
    assert (mine / "thesis.docx").read_text() == "precious"
    _write(mine, {"a.csv": "1"}, overwrite=True)
    assert not (mine / "thesis.docx").exists()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match="afile is a file, not a folder"):
        _write(tmp_path / "afile", {"a.csv": "1"})
    with pytest.raises(OutputError, match="afile is a file, not a folder: cannot create"):
        _write(tmp_path / "afile" / "sub", {"a.csv": "1"})
    # the same through the CLI: one line, status 2, nothing written
    assert main(["id", str(tmp_path / "trial.toml"), "-o", str(tmp_path / "afile")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "afile is a file, not a folder" in err
    (tmp_path / "empty").mkdir()
    _write(tmp_path / "empty", {"a.csv": "1"})  # an empty folder is fine


def test_concurrent_writer_is_refused_and_stale_lock_taken_over(tmp_path):
    target = tmp_path / "out"
    lock = tmp_path / ".out.hkf-lock"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock.write_text(str(sleeper.pid))
        with pytest.raises(OutputError, match=rf"another hkf process \(pid {sleeper.pid}\) is writing there"):
            _write(target, {"a.csv": "1"})
        assert not target.exists()
    finally:
        sleeper.kill()
        sleeper.wait()
    _write(target, {"a.csv": "1"})  # the lock of a process that is gone is taken over
    assert not lock.exists()


def test_fallback_swap_and_recovery_of_an_interrupted_one(tmp_path, monkeypatch):
    target = tmp_path / "out"
    _write(target, {"old.csv": "old"})
    monkeypatch.setattr(outputs, "_exchange", lambda a, b: False)  # a file system without RENAME_EXCHANGE
    _write(target, {"new.csv": "new"})
    assert verify_manifest(target)["files"].keys() == {"new.csv"}
    # a writer killed between its two renames left the old results aside and no target
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    aside = tmp_path / f".out.hkf-old-{int(dead.stdout)}-abc"
    os.rename(target, aside)
    outputs._recover(target)
    assert verify_manifest(target)["files"].keys() == {"new.csv"} and not aside.exists()


def test_urdf_and_sidecar_written_together(tmp_path, capsys):
    out = tmp_path / "models" / "S01.urdf"
    assert main(["urdf", "--sex", "female", "--height", "1.65", "--mass", "60", "-o", str(out)]) == 0
    assert sorted(p.name for p in out.parent.iterdir()) == ["S01.hkf.json", "S01.urdf", "S01_meshes"]  # no temporary left


# The writing path of hkf.cli.main (SIGTERM as interrupt, output_folder) with a cheap workload. It
# loads hkf.outputs without hkf/__init__ (numpy, pinocchio) so that each trial starts in ~50 ms.
_WRITER = textwrap.dedent(f"""
    import sys, time, types
    sys.modules["hkf"] = types.ModuleType("hkf")
    sys.modules["hkf"].__path__ = [{str(Path(outputs.__file__).parent)!r}]
    from hkf.outputs import Terminated, output_folder, sigterm_as_interrupt
    target, generation = sys.argv[1], sys.argv[2]
    try:
        with sigterm_as_interrupt(), output_folder(target, command="generation " + generation) as tmp:
            print("writing", flush=True)
            for i in range(int(sys.argv[3])):
                (tmp / f"trial_{{i}}.csv").write_text(generation * 20000)
                time.sleep(0.002)
    except Terminated:
        sys.exit(143)
    print("done", flush=True)
""")


def _consistent(target: Path, generations: set) -> str | None:
    """None when the target is absent; else its generation, after checking it is complete."""
    if not target.exists():
        return None
    doc = verify_manifest(target)  # exactly the listed files, sizes and SHA-256 as listed
    generation = doc["command"].split()[-1]
    assert generation in generations
    n = {g: int(g.split("_")[1]) for g in generations}[generation]
    assert sorted(doc["files"]) == sorted(f"trial_{i}.csv" for i in range(n))
    assert all((target / f).read_text() == generation * 20000 for f in doc["files"])
    return generation


@pytest.mark.slow
def test_fault_injection_kills_leave_old_or_new_complete_results(tmp_path):
    """25 writers killed at random times (SIGKILL or SIGTERM) while writing: the target is always
    absent (nothing complete yet) or complete and consistent with its manifest, old or new."""
    rng = random.Random(12)
    target = tmp_path / "out"
    script = tmp_path / "writer.py"
    script.write_text(_WRITER)
    complete, seen, outcomes = None, set(), []
    for k in range(25):
        generation = f"g{k}_{rng.choice((20, 40, 60))}"  # files of later generations differ in number
        seen.add(generation)
        proc = subprocess.Popen([sys.executable, str(script), str(target), generation,
                                 generation.split("_")[1]], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "writing"
        time.sleep(rng.uniform(0.0, 0.25))
        sig = rng.choice((signal.SIGKILL, signal.SIGTERM))
        proc.send_signal(sig)
        rest = proc.communicate(timeout=60)[0]
        finished = "done" in rest
        found = _consistent(target, seen)
        # the old complete results, or the new ones (a kill can land after the swap, before "done")
        expected = {generation} if finished else {complete, generation}
        assert found in expected, f"trial {k}: {found} found, {expected} expected ({sig.name}, rc {proc.returncode})"
        complete = found
        outcomes.append(found == generation)
        # SIGTERM: 143 from hkf's handler; -15 when it lands during interpreter shutdown
        assert proc.returncode in ((0, 143, -signal.SIGTERM) if sig == signal.SIGTERM else (0, -signal.SIGKILL))
    assert 0 < sum(outcomes) < len(outcomes), outcomes  # some kills landed while writing, some after
    _consistent(target, seen)
    # the next writer cleans what killed ones left beside the target (temporary folders, locks)
    subprocess.run([sys.executable, str(script), str(target), "g99_20", "20"], check=True, capture_output=True)
    assert _consistent(target, seen | {"g99_20"}) == "g99_20"
    assert _leftovers(tmp_path, "out") == []


def test_two_concurrent_writers_never_mix(tmp_path):
    target = tmp_path / "out"
    script = tmp_path / "writer.py"
    script.write_text(_WRITER)
    procs = [subprocess.Popen([sys.executable, str(script), str(target), g, g.split("_")[1]],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for g in ("a_40", "b_60")]
    results = [p.communicate(timeout=120) for p in procs]
    done = [g for g, (out, _) in zip(("a_40", "b_60"), results) if "done" in out]
    assert done, results
    found = _consistent(target, {"a_40", "b_60"})
    assert found in done
    for (out, err), g in zip(results, ("a_40", "b_60")):
        assert "done" in out or "another hkf process" in err, (g, err)
    assert read_manifest(target)["command"].endswith(found)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_kill_during_hkf_demo_keeps_the_old_results(tmp_path, sig):
    """The real CLI: SIGTERM while `hkf demo` writes leaves the old complete folder, status 143,
    and no temporary folder or lock beside it; after SIGKILL the old folder is intact too and the
    next write removes what the killed one left."""
    target = tmp_path / "demo"
    _write(target, {"old.csv": "old"})
    proc = subprocess.Popen([sys.executable, "-m", "hkf.cli", "demo", "--rate", "4", "--no-plots", "-o", str(target)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:
        if "[2/6]" in line:  # the first posture's files are in the temporary folder by now
            break
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert verify_manifest(target)["files"].keys() == {"old.csv"}
    if sig == signal.SIGTERM:
        assert proc.returncode == 143 and "interrupted; the output was left as it was" in err
    else:
        assert proc.returncode == -signal.SIGKILL and _leftovers(tmp_path, "demo")  # its temporary folder, lock
        _write(target, {"new.csv": "new"})
    assert _leftovers(tmp_path, "demo") == []
