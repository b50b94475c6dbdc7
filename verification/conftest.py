"""Session-wide verification report (see reporting.py)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

from reporting import Report  # noqa: E402

_REPORT = Report()


@pytest.fixture(scope="session")
def report():
    return _REPORT


def pytest_sessionfinish(session, exitstatus):
    if _REPORT.rows or _REPORT.notes or _REPORT.tables:
        _REPORT.write("all checks passed" if exitstatus == 0 else f"pytest exit status {exitstatus}")
