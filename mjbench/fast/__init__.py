"""The fast controller path: the Table 2.1 network controller compiled to a C ``mjcb_control``.

* :class:`~mjbench.fast.dispatcher.FastNetworkDispatcher`: drop-in for the reference
  :class:`~mjbench.sim.dispatcher.NetworkDispatcher` (``controller.implementation: fast``),
  with an optional C-side log (``attach_log`` / ``log_series``);
* :func:`~mjbench.fast.dispatcher.plant_with_userdata`: the plant with room for the
  controller state in ``userdata`` (saved and restored with MuJoCo's state);
* :mod:`mjbench.fast.build`: compiles ``kernel.c`` on first use (cached);
* :mod:`mjbench.batch` uses the same kernel inside ``mujoco.batch``.

Importing :mod:`mjbench.fast.dispatcher` builds the kernel (or loads the cached build) and
raises :class:`FastPathUnavailable` (an ImportError) where no C compiler is available.
See docs/performance.md for the design and the measured costs.
"""

from mjbench.fast.build import FastPathUnavailable, load_kernel

__all__ = ["FastPathUnavailable", "load_kernel", "FastNetworkDispatcher", "plant_with_userdata"]


def __getattr__(name):
    if name in ("FastNetworkDispatcher", "plant_with_userdata"):
        from mjbench.fast import dispatcher

        return getattr(dispatcher, name)
    raise AttributeError(name)
