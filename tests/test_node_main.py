"""What every node's main (touchsdf_msgs_py.node_main.spin_node) adds around rclpy.

- The Fast DDS service profile: a service waits up to 2 s for a client's reply reader to match
  before it gives up on the answer (Fast DDS's own default is 100 ms, which a loaded machine can
  miss: the answer is dropped and the caller waits for its timeout; CI saw it on sim_node's
  touch). The test makes a client whose reply reader can never match (its durability asks for
  more than the server's writer offers) and times how long the server holds each answer, with
  the project's profile and with a profile file that lacks it.
- The shutdown watchdog: a stop that hangs prints every thread's stack, so the log says where.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from ros_harness import DomainReservation

pytestmark = pytest.mark.integration

SERVER = """
import os, sys, time
import rclpy
from std_srvs.srv import Trigger
from touchsdf_msgs_py.node_main import PROFILES_ENV, spin_node

def make():
    node = rclpy.create_node("profile_probe_server")
    def answer(request, response):
        print(f"request at {time.monotonic():.3f}", flush=True)
        response.success = True
        return response
    node.create_service(Trigger, "probe", answer)
    print(f"profiles {os.environ.get(PROFILES_ENV)}", flush=True)
    return node

sys.exit(spin_node(make, "profile_probe_server"))
"""

# Two requests at once: the single-threaded service answers the second only after it gave up on
# the first, so the gap between them is how long it waited for the reply reader.
CLIENT = """
import time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

rclpy.init()
node = rclpy.create_node("profile_probe_client")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
client = node.create_client(Trigger, "probe", qos_profile=qos)
# service_is_ready() never holds for this client (its reply reader cannot match): wait for the
# service in the graph instead, then for discovery to settle, so that what stays unmatched is
# the reply reader, for QoS, and the request writer has matched.
deadline = time.monotonic() + 60
def listed():
    return any(name == "/probe" for name, _ in node.get_service_names_and_types())
while not listed() and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
assert listed(), "the probe service never appeared"
settle = time.monotonic() + 2.0
while time.monotonic() < settle:
    rclpy.spin_once(node, timeout_sec=0.05)
client.call_async(Trigger.Request())
client.call_async(Trigger.Request())
end = time.monotonic() + 8
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
"""

NO_SERVICE_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
  <data_writer profile_name="unrelated_writer"><qos/></data_writer>
</profiles></dds>
"""


def _answer_hold_s(tmp_path: Path, profiles_file: str | None) -> tuple[float, str]:
    """Seconds the server held its first answer, and the server's output."""
    (tmp_path / "server.py").write_text(SERVER)
    (tmp_path / "client.py").write_text(CLIENT)
    reservation = DomainReservation()
    env = {**os.environ, "ROS_DOMAIN_ID": str(reservation.domain_id),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "PYTHONUNBUFFERED": "1"}
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    if profiles_file is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = profiles_file
    server = subprocess.Popen([sys.executable, str(tmp_path / "server.py")], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        client = subprocess.run([sys.executable, str(tmp_path / "client.py")], env=env,
                                capture_output=True, text=True, timeout=120)
        assert client.returncode == 0, f"client failed: {client.stderr[-2000:]}"
    finally:
        server.send_signal(signal.SIGINT)
        try:
            out, _ = server.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            out, _ = server.communicate()
        reservation.release()
    times = [float(t) for t in re.findall(r"request at ([\d.]+)", out)]
    assert len(times) == 2, f"the server should have seen both requests:\n{out}"
    return times[1] - times[0], out


def test_a_node_waits_for_a_late_client_before_dropping_its_answer(tmp_path):
    held_s, out = _answer_hold_s(tmp_path, None)
    assert "fastdds_services.xml" in out, f"spin_node should load the service profile:\n{out}"
    assert held_s >= 1.5, (
        f"the answer to an unmatched client was dropped after {held_s:.2f} s; the service "
        f"profile asks for 2 s (is config/fastdds_services.xml installed and read?)\n{out}")


def test_a_profile_file_of_the_users_own_wins(tmp_path):
    own = tmp_path / "own_profiles.xml"
    own.write_text(NO_SERVICE_PROFILE)
    held_s, out = _answer_hold_s(tmp_path, str(own))
    assert f"profiles {own}" in out, out
    # Fast DDS's default (100 ms): the measurement above tells the two apart.
    assert held_s < 1.0, f"without the service profile the answer was held {held_s:.2f} s"


def test_a_stop_that_hangs_prints_every_threads_stack(tmp_path):
    script = tmp_path / "slow_stop.py"
    script.write_text(
        "import sys, time\n"
        "from rclpy.node import Node\n"
        "from touchsdf_msgs_py.node_main import spin_node\n"
        "class SlowStop(Node):\n"
        "    def __init__(self):\n"
        "        super().__init__('slow_stop')\n"
        "        print('ready', flush=True)\n"
        "    def stop(self):\n"
        "        time.sleep(7.0)  # longer than SHUTDOWN_WATCHDOG_S\n"
        "sys.exit(spin_node(SlowStop, 'slow_stop'))\n")
    reservation = DomainReservation()
    env = {**os.environ, "ROS_DOMAIN_ID": str(reservation.domain_id), "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, str(script)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        reservation.release()
    assert proc.returncode == 0, f"exit {proc.returncode}: {err[-2000:]}"
    assert "Timeout (0:00:05)!" in err, f"no stack dump after 5 s of stopping:\n{err[-2000:]}"
    assert re.search(r'line \d+ in stop\b', err), (
        f"the dump should show the thread waiting in stop():\n{err[-2000:]}")
