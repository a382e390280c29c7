"""tools/mutation.py stays in step with the source: every named mutant's old text is found
exactly once (a refactor that moves or rewrites the code makes its mutant stale, and this test
says which), and ``--list`` says so with exit status 0. Cheap: no mutant is run here."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "tools" / "mutation.py"
# the mutants docs/testing.md promises (issue 13): the script may add more, never lose these
REQUIRED = {
    "law_sign_reference", "law_sign_kernel", "projection_off_reference", "projection_off_kernel",
    "projection_off_both", "gain_halved", "friction_removed", "fault_noop_kernel", "filter_order_ignored",
    "metrics_window_shifted", "leader_tau_in_update", "leader_tau_paper",
}


def _module():
    spec = importlib.util.spec_from_file_location("mjbench_mutation_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look the module up while the class is built
    spec.loader.exec_module(module)
    return module


def test_every_mutant_s_old_text_is_found_exactly_once_in_the_current_source():
    mutation = _module()
    names = [m.name for m in mutation.MUTANTS]
    assert len(names) == len(set(names))
    assert REQUIRED <= set(names), f"missing mutants: {sorted(REQUIRED - set(names))}"
    for mutant in mutation.MUTANTS:
        assert mutant.edits and mutant.tests, mutant.name
        for edit in mutant.edits:
            count = (REPO / edit.file).read_text().count(edit.old)
            assert count == 1, f"{mutant.name}: {edit.file}: old text found {count} times: {edit.old!r}"
            assert edit.new != edit.old
        for nodeid in mutant.tests:
            assert (REPO / nodeid.split("::")[0]).is_file(), f"{mutant.name}: no test file {nodeid}"


def test_list_option_checks_the_mutants_and_exits_0():
    done = subprocess.run([sys.executable, str(SCRIPT), "--list"], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    mutation = _module()
    lines = [line for line in done.stdout.splitlines() if line and not line.startswith(" ")]
    assert [line.split()[0] for line in lines] == [m.name for m in mutation.MUTANTS]
    assert all(line.split()[1] == "ok" for line in lines), done.stdout


def test_a_stale_mutant_is_reported(tmp_path):
    """An old text that is not in the source (or is there twice) is reported, not silently skipped."""
    mutation = _module()
    (tmp_path / "a.py").write_text("x = 1\nx = 1\n")
    twice = mutation.Mutant("twice", "", (mutation.Edit("a.py", "x = 1", "x = 2"),), ("tests/t.py",))
    missing = mutation.Mutant("missing", "", (mutation.Edit("a.py", "y = 1", "y = 2"),), ("tests/t.py",))
    assert "found 2 times" in mutation.check_mutant(twice, tmp_path)[0]
    assert "not found" in mutation.check_mutant(missing, tmp_path)[0]
    with pytest.raises(mutation.StaleMutant):
        mutation.apply_mutant(missing, tmp_path)
