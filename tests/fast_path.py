"""Skip a test (or a test module) where the compiled controller cannot be built, saying why.

``pytest.importorskip`` skips only on ModuleNotFoundError (pytest 9), and a machine without a
C compiler raises :class:`mjbench.fast.build.FastPathUnavailable` (another ImportError) when
``mjbench.fast.dispatcher`` is imported; ``importorskip(..., exc_type=ImportError)`` would also
hide a real import bug. This asks the build itself, and only its own error skips.
"""

from __future__ import annotations

import pytest


def fast_path_or_skip(why: str = "the compiled controller needs a C compiler"):
    """The ``mjbench.fast.dispatcher`` module, or a skip naming ``why`` and the build's own reason."""
    from mjbench.fast.build import FastPathUnavailable, load_kernel

    try:
        load_kernel()
    except FastPathUnavailable as error:
        pytest.skip(f"{why}: {error}", allow_module_level=True)
    import mjbench.fast.dispatcher as dispatcher

    return dispatcher
