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
See docs/performance.md for the design and the measured costs. The names load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "FastPathUnavailable": "mjbench.fast.build:FastPathUnavailable",
    "load_kernel": "mjbench.fast.build:load_kernel",
    "FastNetworkDispatcher": "mjbench.fast.dispatcher:FastNetworkDispatcher",
    "plant_with_userdata": "mjbench.fast.dispatcher:plant_with_userdata",
})
