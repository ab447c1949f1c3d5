"""The mutation check (bench/mutation.py, which holds its fixed list of mutants), in CI: its fixed list is what
it says (at least 40 mutants over the filters, the visual yaw and both kernel precisions, each snippet once
in its file), its apply/restore leaves a file byte for byte as it was, and a fixed subset of mutants
(bench/mutation.py's CI_SUBSET, whose killing tests take a few seconds each) is killed.

The whole list takes minutes (python bench/mutation.py; its figures are in docs/figures.md), so CI runs the
subset. A mutant is written into firmware_c/ in place while its tests run (the bindings compile from the
package folder), so this module must not share a run with other tests in parallel (the suite runs without
xdist), and firmware_c must have no uncommitted change (else the subset is skipped: it refuses to run).
"""
import importlib.util
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware_c"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", REPO / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


mutation = _load("mutation")
mutants = mutation  # the fixed list is in the runner


def test_the_list_covers_every_target_with_unique_snippets():
    """At least 40 mutants; each file of the paper filter, the bias filter, the visual yaw and both
    precisions of both kernel sets has one; each snippet occurs exactly once in its file (as the runner
    requires), its tests exist, and the names are unique."""
    ms = mutants.MUTANTS
    assert len(ms) >= 40
    files = {m.file for m in ms}
    targets = {"ekf/hf_ekf.c", "bias/hf_bias.c", "visual/hf_phasecorr.c", "visual/hf_robust.c",
               "visual/hf_keyframe.c", "visual/hf_visual.c"}
    targets |= {f"ekf/generated/{p}/hf_kernels.c" for p in ("float", "double")}
    targets |= {f"bias/generated/{p}/hf_bias_kernels.c" for p in ("float", "double")}
    assert targets - files == set()
    assert [m.name for m in ms if (FIRMWARE / m.file).read_text(encoding="utf-8").count(m.old) != 1] == []
    assert [t for m in ms for t in m.tests if not (REPO / t.split("::")[0]).is_file()] == []
    assert len({m.name for m in ms}) == len(ms) and all(m.old != m.new and m.reason for m in ms)
    assert set(mutants.CI_SUBSET) <= {m.name for m in ms}


def test_apply_and_restore_on_a_temp_file(tmp_path):
    """apply_mutant changes the one occurrence and returns the original bytes; restore puts them back byte
    for byte; a snippet found 0 or 2 times is refused and leaves the file untouched."""
    path = tmp_path / "x.c"
    original = b"int f(int a) { return a + 1; }\r\n/* \xc2\xb5 */ int g(int b) { return b < 2; }\n"
    path.write_bytes(original)
    assert mutation.apply_mutant(path, "a + 1", "a - 1") == original
    assert path.read_bytes() == original.replace(b"a + 1", b"a - 1")
    mutation.restore(path, original)
    assert path.read_bytes() == original
    for snippet in ("return", "missing"):  # twice, never
        with pytest.raises(ValueError, match="times, not once"):
            mutation.apply_mutant(path, snippet, "x")
        assert path.read_bytes() == original


def test_run_mutant_restores_the_file_even_when_the_tests_raise(tmp_path, monkeypatch):
    """run_mutant's tests see the mutated file; afterwards the file is the original, byte for byte, also
    when running the tests raises (an interrupt, say)."""
    (tmp_path / "m").mkdir()
    path = tmp_path / "m" / "y.c"
    path.write_bytes(b"x = a * b;\n")
    m = mutants.Mutant("t", "m/y.c", "a * b", "a / b", ("none",), "a test mutant")
    seen = []
    monkeypatch.setattr(mutation, "run_tests", lambda tests, timeout: seen.append(path.read_bytes()) or "killed")
    assert mutation.run_mutant(m, root=tmp_path) == "killed" and seen == [b"x = a / b;\n"]
    assert path.read_bytes() == b"x = a * b;\n"

    def interrupted(tests, timeout):
        raise KeyboardInterrupt
    monkeypatch.setattr(mutation, "run_tests", interrupted)
    with pytest.raises(KeyboardInterrupt):
        mutation.run_mutant(m, root=tmp_path)
    assert path.read_bytes() == b"x = a * b;\n"


def test_the_runner_refuses_a_dirty_firmware_and_fails_on_an_unexplained_survivor(monkeypatch, capsys):
    """main() refuses (status 2) when firmware_c has uncommitted changes; a survivor fails the check
    unless marked equivalent, a killed mutant never does."""
    monkeypatch.setattr(mutation, "firmware_is_clean", lambda: False)
    monkeypatch.setattr(sys, "argv", ["mutation.py", "--only", mutants.CI_SUBSET[0]])
    assert mutation.main() == 2 and "refusing" in capsys.readouterr().err
    m = mutants.MUTANTS[0]
    assert mutation.unexplained(m, "survived") and mutation.unexplained(m, "timeout")
    assert not mutation.unexplained(m, "killed")
    assert not mutation.unexplained(mutants.Mutant("e", "f", "a", "b", (), "r", equivalent="same bits"), "survived")


@pytest.mark.parametrize("name", mutants.CI_SUBSET)
def test_a_ci_mutant_is_killed_and_its_file_restored(name):
    """The CI subset: each fixed mutant, applied to the worktree's own C, fails its tests, and afterwards
    its file and every other firmware_c file hash as before."""
    if not mutation.firmware_is_clean():
        pytest.skip("firmware_c has uncommitted changes: the mutation check refuses to run on them")
    m = {m.name: m for m in mutants.MUTANTS}[name]
    before = mutation.tree_hashes()
    assert mutation.run_mutant(m, timeout=120.0) == "killed"
    assert mutation.tree_hashes() == before
