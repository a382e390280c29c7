"""How the default test run (``-n 2``, ``--dist loadgroup``) shares the tests out.

tests/conftest.py marks each test that uses an expensive shared fixture with an
``xdist_group``, so that pytest-xdist runs all of that fixture's tests in one worker and the
fixture is built once (with ``--dist load`` a module's tests were shared between the workers
and each built the module's fixtures again). These tests run the real conftest.py on small
test modules (pytest's ``pytester``) and check the groups it gives.
"""

from pathlib import Path

import pytest
import tomllib

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[1]
CONFTEST = (REPO / "tests" / "conftest.py").read_text()
MODULE = """
import pytest

@pytest.fixture(scope="module")
def built_once():
    return 1

@pytest.fixture
def per_test():
    return 2

@pytest.fixture(scope="module")
def on_top_of_it(built_once):
    return built_once + 1

def test_uses_it(built_once):
    pass

def test_through_another(on_top_of_it):
    pass

def test_plain(per_test, tmp_path_factory):
    pass

def test_shared(across_modules):
    pass
"""
SHARED = """
import pytest

@pytest.fixture(scope="session")
def across_modules():
    return 3
"""


def _groups(items) -> dict[str, str | None]:
    out = {}
    for item in items:
        marks = [m.args[0] for m in item.iter_markers("xdist_group")]
        assert len(marks) <= 1, item.nodeid
        out[item.name] = marks[0] if marks else None
    return out


def test_tests_of_a_module_fixture_are_one_group_and_the_others_none(pytester):
    pytester.makeconftest(CONFTEST + SHARED)
    pytester.makepyfile(test_one=MODULE, test_two="def test_shared_too(across_modules):\n    pass\n")
    items, _ = pytester.inline_genitems("-p", "no:cacheprovider")
    groups = _groups(items)
    assert groups["test_uses_it"] == groups["test_through_another"] == "test_one.py"
    assert groups["test_plain"] is None  # function-scoped and pytest's own session fixtures do not group
    # a session fixture of the test folder: one group for every module that uses it
    assert groups["test_shared"] == groups["test_shared_too"] == "across_modules"


ORDER = """
import pytest

@pytest.fixture(scope="module")
def built_once():
    return 1

def test_first(built_once):
    pass

@pytest.mark.slow
def test_slow_in_a_group(built_once):
    pass

def test_plain():
    pass

@pytest.mark.slow
def test_slow_alone():
    pass

def test_last():
    pass
"""


@pytest.mark.parametrize("worker", [None, "gw0"])
def test_in_a_worker_the_slow_tests_outside_a_group_go_first(pytester, monkeypatch, worker):
    """xdist sends single tests in collection order after the groups: a long one sent last ends last."""
    if worker is None:
        monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    else:
        monkeypatch.setenv("PYTEST_XDIST_WORKER", worker)
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(test_order=ORDER)
    _, recorded = pytester.inline_genitems("-p", "no:cacheprovider")
    order = [item.name for item in recorded.getcall("pytest_collection_finish").session.items]  # after the hooks
    written = ["test_first", "test_slow_in_a_group", "test_plain", "test_slow_alone", "test_last"]
    if worker is None:
        assert order == written  # a run without -n keeps collection order
    else:
        assert order == ["test_slow_alone", "test_first", "test_slow_in_a_group", "test_plain", "test_last"]


def test_the_default_run_distributes_by_those_groups():
    """Without ``--dist loadgroup`` xdist ignores the marks: the setting must stay."""
    options = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    addopts = options["addopts"]
    assert "--dist loadgroup" in (" ".join(addopts) if isinstance(addopts, list) else addopts)
