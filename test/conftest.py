"""Session-wide test hooks."""

import nodes_harness


def pytest_sessionfinish(session, exitstatus):
    """Leave no node process behind, whatever failed (see ``NodeProcess``)."""
    nodes_harness.close_all()
