"""Session-wide verification report (see reporting.py)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

from reporting import Report  # noqa: E402

#: The cases and verdicts docs/verification.md was built from (scripts/make_verification_docs.py).
DOCUMENTED_CASES = os.path.join(os.path.dirname(__file__), "..", "docs", "verification_cases.json")

_REPORT = Report()


@pytest.fixture(scope="session")
def report():
    return _REPORT


def pytest_sessionfinish(session, exitstatus):
    if _REPORT.rows or _REPORT.notes or _REPORT.tables:
        _REPORT.write("all checks passed" if exitstatus == 0 else f"pytest exit status {exitstatus}")
    if os.environ.get("REFDEM_CHECK_DOCS") and exitstatus == 0:
        stale = _REPORT.stale_against(DOCUMENTED_CASES)
        if stale:
            session.exitstatus = 1
            print("\nverification: docs/verification.md is stale (" + "; ".join(stale[:5])
                  + (f"; and {len(stale) - 5} more" if len(stale) > 5 else "")
                  + "): run `python scripts/make_verification_docs.py` after this run and "
                  "commit docs/", file=sys.stderr)
