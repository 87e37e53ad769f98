"""Shared fixtures: where the external reference data and the sample data live."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def external_dir() -> Path:
    env = os.environ.get("DRIFTPROC_EXTERNAL")
    return Path(env) if env else REPO.parent / "shared" / "external"


@pytest.fixture(scope="session")
def external() -> Path:
    p = external_dir()
    if not p.is_dir():
        pytest.skip(f"external reference data not found at {p}")
    return p


@pytest.fixture(autouse=True)
def _driftproc_logger_restored():
    """Each test sees the ``driftproc`` logger as it was before it: a CLI invocation
    (``configure_logging``) gives it a stderr handler and stops it propagating, after which a
    later test's ``caplog`` on the same pytest worker would see nothing (tests/stages/test_window.py
    failed so whenever xdist gave a worker a CLI test first)."""
    import logging

    log = logging.getLogger("driftproc")
    state = (log.handlers[:], log.level, log.propagate)
    yield
    log.handlers[:], log.propagate = state[0], state[2]
    log.setLevel(state[1])


@pytest.fixture(scope="session")
def sample_data() -> Path:
    p = REPO / "sample_data"
    if not (p / "deployments").is_dir():
        pytest.skip("sample_data/ not generated")
    return p


# Property tests: reproducible in CI (same examples on every run), exploratory elsewhere.
from hypothesis import settings as _hsettings  # noqa: E402

_hsettings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    _hsettings.load_profile("ci")
