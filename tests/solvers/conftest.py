"""Fixtures for the tests of :mod:`solvers`."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from solvers import registry


@pytest.fixture
def clean_registry() -> Iterator[None]:
    """Restore the user part of the backend registry after the test."""
    saved = dict(registry._USER)
    yield
    registry._USER.clear()
    registry._USER.update(saved)
