"""The one stepping core: what every simulation of a scenario in mjbench goes through.

* :mod:`~mjbench.stepping.protocols`: the typed contracts (``typing.Protocol``) of the three
  collaborators of a run: a :class:`~mjbench.stepping.protocols.Dispatcher` (the controller at
  the MuJoCo step: the reference Python one or the compiled one), a
  :class:`~mjbench.stepping.protocols.RecordStore` (the recorded rows) and a
  :class:`~mjbench.stepping.protocols.Sink` (a log written as the run goes);
* :mod:`~mjbench.stepping.status`: what a sink is told at the start (``RunContext``) and the end
  (``RunStatus``) of a run, and ``RunInterrupted``;
* :mod:`~mjbench.stepping.watch`: one run's monitor, its events and the stop rule
  (``safety.on_failure``), and its summary (the metrics object): shared by the single run, the
  Monte Carlo batch (one watch per row) and the learning environments;
* :mod:`~mjbench.stepping.core`: :class:`~mjbench.stepping.core.RunCore`, one run on one
  ``MjData``: the record store, the sinks, the watch, stepping in chunks between checks.
  :func:`mjbench.runner.run_scenario` drives it to the end; the PettingZoo environment
  (:mod:`mjbench.envs.parallel`) drives it one control period at a time.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "Sink": "mjbench.stepping.protocols:Sink",
    "Dispatcher": "mjbench.stepping.protocols:Dispatcher",
    "RecordStore": "mjbench.stepping.protocols:RecordStore",
    "RunContext": "mjbench.stepping.status:RunContext",
    "RunStatus": "mjbench.stepping.status:RunStatus",
    "RunInterrupted": "mjbench.stepping.status:RunInterrupted",
})
