"""Integration-test harness: real node processes over real DDS, always cleaned up.

- Each test gets a ROS_DOMAIN_ID of its own, reserved with a lock file so concurrent test runs on the
  same machine never share a domain, and LOCALHOST discovery.
- Executables start from the colcon install tree exactly as `ros2 run <pkg> <exe>` would, each in its
  own process group with its output in a log file.
- Waiting is on graph state (publisher/subscriber counts, messages arriving), never a bare sleep.
- Teardown interrupts, then terminates, then kills every process group it started and reaps it, also
  when the test failed; the logs of every process are attached to a failing test's report.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "install"
DOMAIN_RANGE = range(101, 230)  # valid ROS_DOMAIN_IDs for DDS port mapping, clear of the default 0
LOCK_DIR = Path(os.environ.get("TMPDIR", "/tmp")) / "touchsdf-ros-domains"


# Monotonic time by which every wait must have given up, so that a wait that cannot succeed fails
# with its own message and the nodes' logs rather than pytest-timeout's bare stacks (conftest sets
# it per test from the test's timeout, less teardown's share).
TEST_DEADLINE: float | None = None

# recon_node parameters for tests of behaviour other than what the shipped fit reconstructs
QUICK_RECON = {"config": str(Path(__file__).parent / "helpers" / "recon_quick.yaml")}


def executable(package: str, name: str) -> Path:
    """Path of an installed executable, where `ros2 run` looks on a full ROS install."""
    path = INSTALL / package / "lib" / package / name
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run `make setup` (colcon build) first")
    return path


class DomainReservation:
    """Holds an exclusive lock on one ROS_DOMAIN_ID for the life of a test."""

    def __init__(self) -> None:
        LOCK_DIR.mkdir(parents=True, exist_ok=True)
        start = os.getpid() % len(DOMAIN_RANGE)
        for k in range(len(DOMAIN_RANGE)):
            domain = DOMAIN_RANGE[(start + k) % len(DOMAIN_RANGE)]
            handle = open(LOCK_DIR / f"{domain}.lock", "w")
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                continue
            self.domain_id, self._handle = domain, handle
            return
        raise RuntimeError("no free ROS_DOMAIN_ID in 101..229 (too many concurrent test runs?)")

    def release(self) -> None:
        fcntl.flock(self._handle, fcntl.LOCK_UN)
        self._handle.close()


class NodeProcess:
    """One started process (a node executable or a helper script) with its log file."""

    def __init__(self, argv: list[str], env: dict[str, str], log_path: Path, label: str,
                 expect_exit: bool = False) -> None:
        self.label, self.log_path, self.argv = label, log_path, argv
        self.expect_exit = expect_exit  # a tool that ends by itself (exit 0 is not a failure)
        self.ended = False  # stopped or killed on purpose by the test (its end is no failure)
        self._log = open(log_path, "wb")
        self.popen = subprocess.Popen(
            argv, env=env, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True, cwd=ROOT,
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log_text(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def signal(self, sig: int) -> None:
        """Send sig to the whole process group (children of the node too)."""
        if self.alive():
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> int:
        """SIGKILL the group now (a crash, as a fault test wants it) and reap it."""
        self.ended = True
        self.signal(signal.SIGKILL)
        return self.popen.wait(10.0)

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL the group; reap; return the exit code."""
        self.ended = True
        for sig, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if not self.alive():
                break
            self.signal(sig)
            try:
                self.popen.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
        code = self.popen.wait(5.0)
        if self._log.closed:  # stopped before
            return code
        try:  # anything left in the group (e.g. a grandchild) goes too
            os.killpg(self.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self._log.close()
        return code


class RosGraph:
    """A test's view of the graph: start processes, and a probe node to publish, subscribe, call."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self._reservation = DomainReservation()
        self.domain_id = self._reservation.domain_id
        self.processes: list[NodeProcess] = []
        self.env = dict(os.environ)
        self.env.update(
            ROS_DOMAIN_ID=str(self.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0",
            TOUCHSDF_CACHE=str(log_dir / "cache"),  # session stores and meshes of this test only
        )
        os.environ["ROS_DOMAIN_ID"] = str(self.domain_id)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.node = rclpy.create_node("test_probe", context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self._spin_until_shutdown, daemon=True)
        self._spin.start()

    def _spin_until_shutdown(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            self.executor.spin()
        except (ExternalShutdownException, RuntimeError):
            pass

    # ----------------------------------------------------------------------------- processes
    def start(self, package: str, name: str, *args: str, params: dict[str, Any] | None = None,
              params_file: str | Path | None = None, namespace: str | None = None,
              label: str | None = None, expect_exit: bool = False) -> NodeProcess:
        """Start an installed executable as `ros2 run package name args --ros-args ...` would.

        expect_exit: the process ends by itself (a tool); only a non-zero exit then fails waits.
        """
        argv = [str(executable(package, name)), *args]
        ros_args: list[str] = []
        if namespace:
            ros_args += ["-r", f"__ns:={namespace}"]
        if params_file:
            ros_args += ["--params-file", str(params_file)]
        for key, value in (params or {}).items():
            ros_args += ["-p", f"{key}:={_param_text(value)}"]
        if ros_args:
            argv += ["--ros-args", *ros_args]
        return self._launch(argv, label or name, expect_exit)

    def start_script(self, script: str | Path, *args: str, label: str | None = None,
                     expect_exit: bool = False) -> NodeProcess:
        """Start a Python helper script with this interpreter (for tests of interfaces alone)."""
        return self._launch([sys.executable, str(script), *args], label or Path(script).stem,
                            expect_exit)

    def _launch(self, argv: list[str], label: str, expect_exit: bool) -> NodeProcess:
        index = len(self.processes)
        proc = NodeProcess(argv, self.env, self.log_dir / f"{index:02d}_{label}.log", label,
                           expect_exit)
        self.processes.append(proc)
        return proc

    def logs(self, tail_lines: int | None = None) -> str:
        """Every process's log (or its last tail_lines lines), headed by its command line."""
        def text(p: NodeProcess) -> str:
            lines = p.log_text().splitlines()
            return "\n".join(lines[-tail_lines:] if tail_lines else lines)

        return "\n".join(
            f"----- {p.label} (pid {p.pid}, exit {p.popen.poll()}) {' '.join(p.argv)}\n"
            f"{text(p)}" for p in self.processes
        )

    # ----------------------------------------------------------------------------- waiting
    def wait_until(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Poll condition until true; on timeout (or at the test's TEST_DEADLINE, whichever comes
        first) fail with what was awaited and the logs."""
        started = time.monotonic()
        deadline = started + timeout_s
        if TEST_DEADLINE is not None and TEST_DEADLINE < deadline:
            deadline = TEST_DEADLINE
        while time.monotonic() < deadline:
            if condition():
                return
            dead = [p for p in self.processes if not p.alive() and not p.ended
                    and (not p.expect_exit or p.popen.returncode != 0)]
            if dead:
                raise AssertionError(
                    f"while waiting for {what}: process {dead[0].label} exited with code "
                    f"{dead[0].popen.poll()}\n{self.logs()}")
            time.sleep(0.05)
        cut = " (the test's own timeout is near)" if deadline < started + timeout_s else ""
        raise AssertionError(f"timed out after {time.monotonic() - started:.0f} s{cut} waiting for "
                             f"{what}\n{self.logs(tail_lines=40)}")

    def wait_for_publishers(self, topic: str, count: int = 1, timeout_s: float = 30.0) -> None:
        self.wait_until(lambda: self.node.count_publishers(topic) >= count, timeout_s,
                        f"{count} publisher(s) on {topic}")

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout_s: float = 30.0) -> None:
        self.wait_until(lambda: self.node.count_subscribers(topic) >= count, timeout_s,
                        f"{count} subscriber(s) on {topic}")

    def wait_for_service(self, client, timeout_s: float = 30.0) -> None:
        self.wait_until(client.service_is_ready, timeout_s, f"service {client.srv_name}")

    # ----------------------------------------------------------------------------- messaging
    def collector(self, topic: str, msg_type, qos=10) -> MessageCollector:
        """Subscribe now; messages accumulate in the returned collector."""
        return MessageCollector(self, topic, msg_type, qos)

    def call(self, srv_type, name: str, request, timeout_s: float = 60.0):
        """Call a service (waiting for it first) and return the response."""
        client = self.node.create_client(srv_type, name)
        try:
            self.wait_for_service(client, timeout_s)
            future = client.call_async(request)
            self.wait_until(future.done, timeout_s, f"the response of {name}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    # ----------------------------------------------------------------------------- teardown
    def close(self) -> dict[str, int | None]:
        """Stop every process (reaped), shut the probe down, free the domain. Returns exit codes."""
        codes = {f"{i}:{p.label}": p.stop() for i, p in enumerate(self.processes)}
        self.executor.shutdown(timeout_sec=5.0)
        self._spin.join(timeout=5.0)
        self.node.destroy_node()
        self.context.try_shutdown()
        self._reservation.release()
        return codes


class MessageCollector:
    """Messages received on one topic, in arrival order, thread-safe."""

    def __init__(self, graph: RosGraph, topic: str, msg_type, qos) -> None:
        self.graph, self.topic = graph, topic
        self._lock = threading.Lock()
        self._messages: list = []
        self.subscription = graph.node.create_subscription(msg_type, topic, self._on_message, qos)

    def _on_message(self, msg) -> None:
        with self._lock:
            self._messages.append(msg)

    @property
    def messages(self) -> list:
        with self._lock:
            return list(self._messages)

    def wait_for(self, count: int, timeout_s: float = 60.0) -> list:
        self.graph.wait_until(lambda: len(self.messages) >= count, timeout_s,
                              f"{count} message(s) on {self.topic} (got {len(self.messages)})")
        return self.messages


def _param_text(value: Any) -> str:
    """A value as `-p name:=value` text (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_param_text(v) for v in value) + "]"
    return str(value)


def wait_for_exit(processes: Iterable[NodeProcess], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    for proc in processes:
        proc.popen.wait(max(0.1, deadline - time.monotonic()))


def ensure_bag_ground_truth(bag: Path) -> Path:
    """The ground-truth mesh a recorded bag's ObjectInfo names (a path in the recording machine's
    cache), written there from the object spec when this machine lacks it, as sim_node would.
    Returns its folder: the recon_node under test must be allowed to read ground truth there."""
    from rclpy.serialization import deserialize_message
    from touchsdf_bringup.bags import read_bag
    from touchsdf_objects.objects import load_object, save_obj

    from touchsdf_msgs.msg import ObjectInfo

    record = next(read_bag(bag, ["/touchsdf/object"]))
    info = deserialize_message(record.raw, ObjectInfo)
    path = Path(info.mesh_uri.removeprefix("file://"))
    if not path.is_file():
        obj = load_object(info.object_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_obj(path, obj.vertices, obj.faces)
    return path.parent


def touch_until(graph: RosGraph, ns: str, count: int, done: list[int],
                max_attempts: int = 200) -> None:
    """Call sim_node's touch service until ``count`` touches succeeded in all (``done``: their
    ids, appended to): a session driven touch by touch, at the test's pace."""
    from touchsdf_msgs.srv import Touch

    attempts = 0
    while len(done) < count:
        attempts += 1
        assert attempts <= max_attempts, f"only {len(done)} of {count} touches succeeded"
        response = graph.call(Touch, f"{ns}/touch", Touch.Request(random=True), timeout_s=60)
        if response.success:
            done.append(response.contact.touch_id)


def node_status(diagnostics: MessageCollector, node: str) -> dict[str, str]:
    """The latest diagnostics values of the node whose name ends with ``node`` (empty before
    its first)."""
    for msg in reversed(diagnostics.messages):
        for status in msg.status:
            if status.name.endswith(node):
                return {kv.key: kv.value for kv in status.values}
    return {}


def final_reconstruction(ros_graph: RosGraph, recons: MessageCollector, n: int,
                         timeout_s: float = 900.0):
    """The last reconstruction recon_node publishes from ``n`` touches.

    A fit is published at once and again when a restart of it wins (recon_session.update), so
    this waits until recon's diagnostics say the touches are all in (``touches`` n, ``fitting``
    0) and every publication counted there (``fits`` + ``restarts_won``) has arrived; ``recons``
    must have been collecting since before recon_node started. More than ``n`` touches fails at
    once; either failure names what each node counted (a touch split in two, frames dropped).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from touchsdf_msgs_py import topics as t

    diagnostics = ros_graph.collector("/diagnostics", DiagnosticArray, t.DIAGNOSTICS_QOS)

    def counts() -> str:
        names = sorted({s.name for m in diagnostics.messages for s in m.status})
        return "; ".join(f"{name}: " + ", ".join(
            f"{k}={v}" for k, v in node_status(diagnostics, name).items()) for name in names)

    def done() -> bool:
        status = node_status(diagnostics, "recon_node")
        touches = int(float(status.get("touches", -1))) if status else -1
        if touches > n:
            raise AssertionError(f"recon_node has {touches} touches, expected {n}; the nodes' "
                                 f"diagnostics: {counts()}")
        if touches != n:
            return False
        published = int(status.get("fits", 0)) + int(status.get("restarts_won", 0))
        return float(status.get("fitting", 1)) == 0 and len(recons.messages) >= published

    try:
        ros_graph.wait_until(done, timeout_s, f"recon_node idle after fitting all {n} touches "
                             "(diagnostics touches, fitting, fits + restarts_won messages)")
    except AssertionError as err:
        raise AssertionError(f"{err}\nthe nodes' last diagnostics: {counts()}") from None
    return [r for r in recons.messages if r.num_touches == n][-1]


def assert_replay_matches_live(ros_graph: RosGraph, recons: MessageCollector, live: dict) -> None:
    """Wait for the last reconstruction from every replayed touch; its CD (2048 samples, live
    mesh) must be within 10 % of what the recorded live run reconstructed last (``live``: its
    metrics)."""
    n = live["touches_used"]
    final = final_reconstruction(ros_graph, recons, n)
    live_cd = live["curve"][-1]["chamfer_distance"]
    assert final.chamfer_distance <= 1.1 * live_cd, (
        f"replay CD {final.chamfer_distance:.5f} vs live {live_cd:.5f} (must be within 10 %)")


# ------------------------------------------------------------------ processes (Linux /proc)


def proc_stat(pid: int) -> list[str] | None:
    """Fields of /proc/pid/stat after the command name (state first), None when gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def start_time(pid: int) -> str | None:
    fields = proc_stat(pid)
    return fields[19] if fields else None


def cpu_seconds(pid: int) -> float:
    """User plus system CPU time of pid so far (s); 0 when gone."""
    fields = proc_stat(pid)
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK") if fields else 0.0


def descendants(pid: int) -> dict[int, str]:
    """Every process below pid (any session or group), with its start time to spot pid reuse."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                parents[int(entry.name)] = int(fields[1])
            except (OSError, IndexError, ValueError):
                continue
    found, frontier = {}, [pid]
    while frontier:
        parent = frontier.pop()
        for child, ppid in parents.items():
            if ppid == parent and child not in found:
                found[child] = start_time(child)
                frontier.append(child)
    return found


def survivors(children: dict[int, str], pgid: int) -> list[str]:
    """Processes still alive among children, or in the process group pgid."""
    left = []
    for pid, started in children.items():
        fields = proc_stat(pid)
        if fields and fields[19] == started and fields[0] != "Z":  # alive, same process
            left.append(f"child {pid}")
    try:
        os.killpg(pgid, 0)
        left.append(f"process group {pgid}")
    except ProcessLookupError:
        pass
    return left
