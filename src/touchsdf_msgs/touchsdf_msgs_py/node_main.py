"""The main() every touchsdf node shares: init, build, spin, and a clean exit on any signal."""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable

# Fast DDS reads its XML profiles from the file this variable names (Fast DDS 2.x, Jazzy).
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
# A clean stop takes about a second (sim, perception, recon); past this many seconds every
# thread's stack goes to stderr, so a stop that hangs says where (a test harness or launch
# escalates to SIGKILL soon after, which would leave nothing to read).
SHUTDOWN_WATCHDOG_S = 5.0


def use_service_profile() -> str | None:
    """Point Fast DDS at touchsdf_msgs' service profile unless the user named a file of their own.

    Without it a service can drop the answer to a client created a moment before the request,
    whose reply reader the server has not matched yet (config/fastdds_services.xml says more).
    Returns the file now in use, or None where touchsdf_msgs' share folder is not found.
    """
    if os.environ.get(PROFILES_ENV):
        return os.environ[PROFILES_ENV]
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = get_package_share_directory("touchsdf_msgs")
    except PackageNotFoundError:
        return None
    path = os.path.join(share, "config", "fastdds_services.xml")
    if not os.path.isfile(path):
        return None
    os.environ[PROFILES_ENV] = path
    return path


def spin_node(make_node: Callable[[], object], prog: str, num_threads: int = 2,
              argv: list[str] | None = None) -> int:
    """Run the node make_node() builds until SIGINT/SIGTERM; 0 on a clean stop.

    A ValueError while building (bad parameter, missing or corrupt model file) is an expected
    error: one line on stderr and exit code 2, no traceback.

    SIGINT and SIGTERM are handled here rather than by rclpy, whose handler shuts the context
    down at once, under worker threads that may still be publishing (their publish then fails,
    and the node counts an error or its thread dies). Here the executor stops first (it starts
    no callback afterwards; rclpy 7.1's shutdown does not wait for one already running in its
    pool), then the node's optional stop() (worker threads finish what they are doing, the
    simulator disconnects), and only then the node and rclpy shut down. A stop that takes
    longer than SHUTDOWN_WATCHDOG_S prints every thread's stack to stderr (the watchdog stays
    armed through interpreter exit, where a hang would otherwise be silent: this is meant to be
    the process's last act). Before rclpy.init the service profile is put in place
    (use_service_profile).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from touchsdf_common.memory import bound_allocator_growth

    bound_allocator_growth()  # RSS tracks live data over a long run (see memory.py)
    use_service_profile()
    stop_requested = threading.Event()
    # Set before init, so a signal during it only asks the loop below to stop (with
    # SignalHandlerOptions.NO rclpy installs no handlers of its own), and set explicitly: SIGINT
    # is ignored in a process started in the background by a non-interactive shell.
    previous = {sig: signal.signal(sig, lambda *_: stop_requested.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = make_node()
        except ValueError as err:
            print(f"{prog}: error: {err}", file=sys.stderr)
            rclpy.try_shutdown()
            return 2
        executor = MultiThreadedExecutor(num_threads=num_threads)
        executor.add_node(node)
        failure: BaseException | None = None
        try:
            # Spun here, in the main thread, a fifth of a second at a time (a signal's handler
            # runs when the wait returns), so that nothing is spinning when the executor is shut
            # down below. Shut down from another thread, rclpy's executor races the spinning
            # thread: it clears the nodes and destroys the guard condition while that thread may
            # be building its next wait set, which can then hold nothing that ever wakes it.
            while not stop_requested.is_set() and executor.context.ok():
                executor.spin_once(timeout_sec=0.2)
        except ExternalShutdownException:
            pass
        except BaseException as exc:  # noqa: BLE001 - a callback raised: end the process
            failure = exc
        finally:
            faulthandler.dump_traceback_later(SHUTDOWN_WATCHDOG_S, exit=False)
            executor.shutdown()
            stop = getattr(node, "stop", None)
            if stop is not None:
                stop()
            node.destroy_node()
            rclpy.try_shutdown()
        if failure is not None:
            raise failure
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
