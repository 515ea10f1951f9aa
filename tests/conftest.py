"""Shared fixtures. Integration tests use `ros_graph` (see ros_harness.py)."""

from __future__ import annotations

import importlib
import os
import time
from pathlib import Path

import pytest

# Never multicast to the network from tests, whatever the shell had.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

ROOT = Path(__file__).resolve().parents[1]
# What every test module may import: the ROS 2 client library and messages (the venv's wheels),
# the generated interfaces and helpers (the colcon install) and the project's packages.
REQUIRED_MODULES = ("rclpy", "sensor_msgs.msg", "ament_index_python.packages", "touchsdf_msgs.msg",
                    "touchsdf_msgs_py", "touchsdf_common", "touchsdf_objects", "touchsdf_sim",
                    "touchsdf_perception", "touchsdf_recon", "touchsdf_bringup")
TEARDOWN_S = 45.0  # of a test's timeout, kept for ending its processes and reporting
SETUP_HINT = "run `make setup` once, then `source env.sh` in this shell (or use `make test`)"


def environment_problems() -> list[str]:
    """What is missing for the tests: modules that do not import, the install tree, the overlay."""
    problems = []
    for name in REQUIRED_MODULES:
        try:
            importlib.import_module(name)
        except Exception as err:  # noqa: BLE001 - any failure to import is a broken environment
            problems.append(f"cannot import {name} ({type(err).__name__}: {err})")
    if not (ROOT / "install" / "setup.bash").is_file():
        problems.append(f"no colcon install at {ROOT / 'install'}")
    if "touchsdf_bringup" not in os.environ.get("AMENT_PREFIX_PATH", ""):
        problems.append("the install overlay is not sourced (AMENT_PREFIX_PATH lacks touchsdf_*)")
    return problems


def pytest_configure(config: pytest.Config) -> None:
    """Refuse to start in a shell without the project's environment: without it whole modules
    would fail to import or be skipped, which must never pass for a green run."""
    problems = environment_problems()
    if problems:
        raise pytest.UsageError("the touchsdf-ros environment is not set up: "
                                + "; ".join(problems) + f". {SETUP_HINT}")


def pytest_report_header(config: pytest.Config) -> list[str]:
    """What decides the suite's speed, at the top of every log (a CI log included): the cores
    and whether the CPU has bf16 matrix units (fits run bf16 there, float32 elsewhere)."""
    import torch
    from touchsdf_recon.precision import native_bf16, precision_label

    model = next((line.split(":", 1)[1].strip() for line in _read_lines("/proc/cpuinfo")
                  if line.startswith("model name")), "CPU model unknown")
    return [f"touchsdf: {model}, {os.cpu_count()} cores, torch {torch.__version__}, bf16 matrix units: "
            f"{native_bf16()}, so bf16: auto runs {precision_label('auto')}"]


def _read_lines(path: str) -> list[str]:
    try:
        return Path(path).read_text().splitlines()
    except OSError:
        return []


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Remember each phase's outcome on the item, so fixtures can tell a failing test."""
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"report_{report.when}", report)


@pytest.fixture(autouse=True)
def _waits_end_before_the_test_timeout(request):
    """ros_harness waits give up TEARDOWN_S before pytest-timeout would end the test, so a wait
    that cannot succeed fails with its message and the logs, and teardown still has time."""
    import ros_harness

    marker = request.node.get_closest_marker("timeout")
    timeout_s = float(marker.args[0]) if marker and marker.args else float(
        request.config.getoption("timeout", None) or request.config.getini("timeout") or 0)
    ros_harness.TEST_DEADLINE = (time.monotonic() + timeout_s - TEARDOWN_S) if timeout_s > 0 \
        else None
    yield
    ros_harness.TEST_DEADLINE = None


@pytest.fixture
def ros_graph(request, tmp_path):
    """A RosGraph on a fresh ROS_DOMAIN_ID; every process it started is ended and reaped after the
    test, and their logs are attached to the report when the test failed."""
    from ros_harness import RosGraph

    graph = RosGraph(tmp_path)
    try:
        yield graph
    finally:
        logs = graph.logs()
        codes = graph.close()
        failed = getattr(request.node, "report_call", None)
        if failed is not None and failed.failed:
            request.node.add_report_section("call", "node logs", logs + f"\nexit codes: {codes}")
