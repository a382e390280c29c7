import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def repo_root():
    return REPO


@pytest.fixture(autouse=True)
def no_control_callback_left_behind():
    """Every test must leave MuJoCo's process-wide mjcb_control hook empty."""
    import mujoco

    assert mujoco.get_mjcb_control() is None, "a previous test left an mjcb_control callback installed"
    yield
    leftover = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    assert leftover is None, "this test left an mjcb_control callback installed"


@pytest.fixture(autouse=True)
def sigint_handler_left_as_found(request):
    """A test that leaves another SIGINT handler behind makes later Ctrl-C tests lie: say which."""
    import signal
    import warnings

    before = signal.getsignal(signal.SIGINT)
    yield
    after = signal.getsignal(signal.SIGINT)
    if after is not before:
        warnings.warn(f"{request.node.nodeid} left SIGINT handled by {after!r} (was {before!r}); restored")
        if before is not None:
            signal.signal(signal.SIGINT, before)


# --- how pytest-xdist shares the tests out (pyproject.toml: --dist loadgroup) -------------------

_SHARED_SCOPES = ("module", "package", "session")


def xdist_group_of(item) -> str | None:
    """The pytest-xdist group an item runs in: the tests that share an expensive fixture run in
    one worker, so that the fixture is built once.

    * a test that uses a module-scoped fixture of its own module: the module's group
      (``--dist load`` would share the module's tests out between the workers, and each worker
      would build the fixture again: the 150 s reference runs twice, say);
    * a test that uses a session-scoped fixture of the test folder (conftest.py): that fixture's
      group, the same for every module that uses it;
    * any other test: None (no group: it goes to whichever worker is free).

    Only fixtures defined under tests/ count (pytest's own ``tmp_path_factory`` is session-scoped
    and cheap). Read from the item's static fixture closure (``request.getfixturevalue`` calls
    are not seen)."""
    info = getattr(item, "_fixtureinfo", None)
    module = getattr(item, "module", None)
    if info is None or module is None:
        return None
    shared, own = set(), False
    for name in info.names_closure:
        definitions = info.name2fixturedefs.get(name)
        if not definitions:
            continue
        definition = definitions[-1]
        scope = getattr(definition.scope, "value", definition.scope)
        if scope not in _SHARED_SCOPES:
            continue
        where = getattr(definition.func, "__module__", "")
        if where == module.__name__:
            own = True
        elif where == __name__ or where.startswith("tests."):
            shared.add(name)
    if shared:
        return "+".join(sorted(shared))
    return item.nodeid.split("::", 1)[0] if own else None


@pytest.hookimpl(trylast=True)  # after pytest's own reordering of the items by fixture scope
def pytest_collection_modifyitems(config, items):
    """Mark each test with its xdist group (see xdist_group_of); only ``--dist loadgroup`` reads it.

    In an xdist worker, also move the ``slow`` tests outside a group to the front: xdist sends
    the groups first (the most tests first), then the single tests in collection order, and a
    long single test sent last would end long after the other worker ran out of tests. Groups
    and the order within a module stay as they are; a run without -n keeps collection order."""
    for item in items:
        group = xdist_group_of(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
    if os.environ.get("PYTEST_XDIST_WORKER"):
        items.sort(key=lambda item: not (item.get_closest_marker("slow") and not item.get_closest_marker("xdist_group")))
