"""What every executable of the project shares: a clean end on Ctrl-C or SIGTERM (no rclpy),
also while it is still importing."""

from __future__ import annotations

import importlib
import signal
import sys
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _StoppedWhileStarting(BaseException):
    """A stop signal that came while the executable's module was still being imported."""


def _stopped_while_starting(signum, _frame) -> None:
    raise _StoppedWhileStarting(signum)


def entry_point(module: str, prog: str) -> Callable[[], int]:
    """The console_scripts function of executable ``prog``: imports ``module`` and returns its
    ``main()``; a SIGINT or SIGTERM during that import ends the process with exit code 0 and one
    line instead of a KeyboardInterrupt traceback from deep inside an import.

    Importing a node takes seconds (torch, rclpy, PyBullet), and bringup, launch files and users
    stop a graph whenever they like, also while a node is still importing (CI once: bringup's
    recon.log held such a traceback). Nothing has begun then, so nothing is lost. Once imported,
    main() runs under the handlers that were there before; spin_node, bag_record, bringup and
    @interruptible install their own first thing.
    """

    def run() -> int:
        previous = {sig: signal.signal(sig, _stopped_while_starting) for sig in STOP_SIGNALS}
        try:
            main = importlib.import_module(module).main
        except _StoppedWhileStarting as stop:
            name = signal.Signals(stop.args[0]).name
            print(f"{prog}: {name} while starting; stopped before it began", file=sys.stderr,
                  flush=True)
            return 0
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return main()

    run.__name__ = run.__qualname__ = prog.replace("-", "_")
    run.__doc__ = f"Run {prog} ({module}.main)."
    run.module = module  # type: ignore[attr-defined]  # where the executable's code is
    return run


def _interrupt(signum, _frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def pool_worker_signals() -> None:
    """Initializer of an interruptible CLI's process-pool workers: leave Ctrl-C to the parent
    (no traceback per worker) and die at once on SIGTERM. Forked workers would inherit the
    parent's handler (SIGTERM raises KeyboardInterrupt), which the pool catches as one failed
    job before it runs the next, so neither the parent's terminate() nor a SIGTERM to the
    process group ended them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def interruptible(prog: str, kept: str = "nothing was written"):
    """Decorator for a batch CLI's main(argv): SIGTERM acts as Ctrl-C, and either ends the run
    with one line saying what is kept (`kept`) and exit code 0 instead of a traceback. SIGINT
    is handled explicitly too: a process started from a background shell inherits SIGINT
    ignored, and Python then installs no Ctrl-C handler of its own.

    The tools write their outputs atomically (temporary name, then rename) or checkpoint, so an
    interrupted run never leaves a file that looks complete.
    """
    import functools

    def wrap(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def run(argv=None) -> int:
            previous = {sig: signal.signal(sig, _interrupt) for sig in STOP_SIGNALS}
            try:
                return main(argv)
            except KeyboardInterrupt:
                print(f"{prog}: interrupted; {kept}", file=sys.stderr, flush=True)
                return 0
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)

        return run

    return wrap
