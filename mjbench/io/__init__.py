"""Files written by mjbench: atomic writes, logs, figures, clips.

The run log (:class:`McapSink` writes it as a run goes, :func:`read_log` reads it back), a run
folder (:func:`write_run`, :func:`write_comparison`), the HTML page (:func:`write_report`), a
Foxglove layout (:func:`write_layout`), a clip (:func:`render_clip`). The names load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "McapSink": "mjbench.io.mcap_log:McapSink",
    "read_log": "mjbench.io.replay:read_log",
    "LoggedRun": "mjbench.io.replay:LoggedRun",
    "write_run": "mjbench.io.report:write_run",
    "write_comparison": "mjbench.io.report:write_comparison",
    "write_report": "mjbench.io.html_report:write_report",
    "write_layout": "mjbench.io.foxglove_layout:write_layout",
    "render_clip": "mjbench.io.video:render_clip",
})
