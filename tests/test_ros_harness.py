"""The integration harness's own promises, which every graph test leans on."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.integration


@pytest.mark.timeout(55)
def test_a_wait_longer_than_the_test_fails_with_its_message_before_pytest_timeout(ros_graph):
    """A wait that cannot succeed ends at the test's timeout less conftest.TEARDOWN_S (here
    55 - 45 s) with its own message, not at its 600 s nor with pytest-timeout's bare stacks."""
    started = time.monotonic()
    with pytest.raises(AssertionError, match="test's own timeout is near.*a message never sent"):
        ros_graph.wait_until(lambda: False, 600.0, "a message never sent")
    waited = time.monotonic() - started
    assert waited < 12.0, f"the wait took {waited:.0f} s; it must stop 45 s before the timeout"
