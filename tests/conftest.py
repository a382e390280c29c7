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
