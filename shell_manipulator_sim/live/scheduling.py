"""Real-time scheduling of a node's process (ROS-free: plain os calls)."""
from __future__ import annotations

import os
import threading


def set_realtime_priority(priority: int) -> str | None:
    """Put every thread of this process (the Python thread and the middleware's) under SCHED_FIFO at
    `priority`; threads started later inherit it. Returns why not, or None. On a machine that the player,
    a plotter and the node share, a node that must answer within milliseconds otherwise waits behind them
    for a time slice (Linux keeps 5 % of each core for other work under RT throttling)."""
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO is not available on this platform"
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        tasks = [str(threading.get_native_id())]
    try:
        for tid in tasks:
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        return "not permitted (needs CAP_SYS_NICE or an rtprio limit, e.g. in /etc/security/limits.conf)"
    except OSError as exc:
        return str(exc)
    return None
