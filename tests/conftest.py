"""Shared fixtures. Integration tests use `ros_graph` (see ros_harness.py)."""

from __future__ import annotations

import os

import pytest

# Never multicast to the network from tests, whatever the shell had.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Remember each phase's outcome on the item, so fixtures can tell a failing test."""
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"report_{report.when}", report)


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
