"""A run's logged signals, read from its Context: the fast tick's record or the loggers."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context


def logged_signals(reaching, context: Context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The loggers' samples in ``context`` (the root context of ``reaching.diagram``), by name."""
    signals = {}
    t = None
    for name, logger in reaching.loggers.items():
        log = logger.FindLog(context)
        if t is None:
            t = log.sample_times().copy()
        signals[name] = log.data().T.copy()
    return t, signals


def tick_signals(reaching, context: Context) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The fast controller's signal rows in ``context``, by name, at the ticks that computed them.

    ``context`` is the root context of ``reaching.diagram``, whose tick
    holds the rows (:class:`~seds_drake.systems.reaching_controller_system.TickRecord`).

    Besides the rows of its :class:`~seds_drake.control.reaching_controller.SignalLayout`,
    ``saturated_ticks`` (n per sample) counts for each motor the ticks up to that
    sample (the last sample: up to the run's last tick) whose command was clipped
    to the torque limit.

    The tick records each row with its time; the initialization tick and the
    periodic one at t = 0 compute the same row from the same state, and the
    first is dropped.  Every ``log_period``'s tick is kept.
    """
    system = reaching.controller
    record = system.get_record(context)
    if record is None:  # built with log=False
        return np.zeros(0), {}
    period = system.control_period
    t, rows = record.times.copy(), record.rows.copy()
    if len(t) > 1 and t[0] == t[1] == 0.0:
        t, rows = t[1:], rows[1:]
    layout = system.controller.layout
    # A count from the logged rows would miss the ticks between them.
    saturated_ticks = np.cumsum(rows[:, layout.slices["saturated"]], axis=0)
    stride = max(1, int(round(reaching.config.log_period / period)))
    t, rows = t[::stride], rows[::stride]
    signals = {name: rows[:, part].copy() for name, part in layout.slices.items()}
    signals["saturated_ticks"] = saturated_ticks[::stride]
    signals["saturated_ticks"][-1] = saturated_ticks[-1]  # through the run's last tick
    if not reaching.config.orientation:
        signals.pop("tcp_orientation")
    return t, signals
