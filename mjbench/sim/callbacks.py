"""The process-wide ``mjcb_control`` hook, installed only inside a context manager.

MuJoCo has one control callback per process (``mujoco.set_mjcb_control``). It fires on
every ``mj_forward``, not only inside ``mj_step``; the dispatcher therefore advances its
controller states once per control tick, keyed on simulation time, never once per call.
"""

from __future__ import annotations

import contextlib
from typing import Callable, Iterator

import mujoco


@contextlib.contextmanager
def control_callback(callback: Callable[[mujoco.MjModel, mujoco.MjData], None]) -> Iterator[None]:
    """Install ``callback`` as ``mjcb_control`` for the block; always reset it afterwards.

    Refuses to replace a callback someone else installed, rather than silently stealing it.
    """
    if mujoco.get_mjcb_control() is not None:
        raise RuntimeError("an mjcb_control callback is already installed; nested simulations are not supported")
    mujoco.set_mjcb_control(callback)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(None)
