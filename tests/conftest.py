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
