"""Shared designs for the hls_design tests (computed once per session)."""

from __future__ import annotations

import pytest

from hls_design import design_from_params
from hls_design.blas import limit_blas_threads


@pytest.fixture(scope="session", autouse=True)
def _single_threaded_blas():
    # Order-<10 matrices: BLAS threads only add contention on the shared test machine.
    limit_blas_threads(1)


@pytest.fixture(scope="session")
def designs():
    """Default-parameter designs for each weight preset."""
    return {preset: design_from_params({"weight.preset": preset}) for preset in ("case2", "eq9", "case1")}
