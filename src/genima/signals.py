"""Stopping cleanly on SIGTERM and SIGHUP (``timeout``, ``docker stop``, SLURM preemption, DVC's queue, a closed
terminal): the signal becomes :class:`Terminated`, raised in the main thread so that every ``finally`` runs
(worker pools stop their workers, writers remove their temporaries) before the process exits with
``128 + signal``.

Python runs a signal handler between any two bytecodes of the main thread, also inside a ``__del__`` or a
weakref callback, where it prints an exception and ignores it. A signal landing there would be lost and the
process would go on. So the handler also records the signal, and long loops (the worker pools) call
:func:`raise_if_terminated` between their steps: a swallowed signal stops them there.
"""

from __future__ import annotations

import signal
from typing import Any

#: the signals that stop a genima process cleanly
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)

#: the signal number of the first SIGTERM or SIGHUP received, None before one arrives
_received: int | None = None


class Terminated(SystemExit):
    """SIGTERM or SIGHUP arrived; exits with ``128 + signum``."""

    def __init__(self, signum: int):
        super().__init__(128 + signum)
        self.signum = signum


def _handler(signum: int, frame: Any) -> None:
    global _received
    if _received is None:
        _received = signum
    raise Terminated(signum)


def install_signal_handlers() -> None:
    """Turn SIGTERM and SIGHUP into :class:`Terminated`, and SIGINT into KeyboardInterrupt even when the process
    inherited it as ignored (a shell's background job, a pytest-xdist worker), where Python would drop it."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def raise_if_terminated() -> None:
    """Raise :class:`Terminated` when a signal arrived earlier, whether or not its first exception got through."""
    if _received is not None:
        raise Terminated(_received)
