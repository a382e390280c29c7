"""Training the learned law (``mjbench train``, :mod:`mjbench.learn.train`); needs the ``train`` extra (cma)."""
