"""hls_common.validation: what counts as a number and an integer, and the errors' texts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hls_common.errors import ParameterError
from hls_common.validation import finite_real, integer, is_integer, is_real_number, positive_real


@pytest.mark.parametrize(
    "value, real, whole",
    [
        (1, True, True),
        (2.5, True, False),
        (np.float64(0.1), True, False),
        (np.int32(3), True, True),
        (True, False, False),
        (np.bool_(False), False, False),
        ("1.0", False, False),
        (None, False, False),
        (1 + 2j, False, False),
        ([1.0], False, False),
    ],
)
def test_what_is_a_real_number_and_an_integer(value, real, whole):
    assert is_real_number(value) is real
    assert is_integer(value) is whole


def test_a_value_that_passes_comes_back_as_a_plain_float_or_int():
    value = finite_real("plant.mass_kg", np.float32(0.5))
    assert type(value) is float and value == 0.5
    count = integer("queue_depth", np.int64(7), minimum=1)
    assert type(count) is int and count == 7
    assert positive_real("period_s", 0, allow_zero=True) == 0.0


@pytest.mark.parametrize(
    "call, text",
    [
        (lambda: finite_real("plant.mass_kg", True), "plant.mass_kg: must be a number, got bool True"),
        (lambda: finite_real("plant.mass_kg", "0.5"), "plant.mass_kg: must be a number, got str '0.5'"),
        (lambda: finite_real("x", math.nan), "x: must be finite, got nan"),
        (lambda: finite_real("x", 3.0, maximum=2.0, unit=" s"), "x: must be <= 2 s, got 3"),
        (lambda: finite_real("x", -1, minimum=0.0), "x: must be >= 0, got -1"),
        (lambda: positive_real("flush_period_s", 0.0, unit=" s"), "flush_period_s: must be > 0 s, got 0"),
        (
            lambda: positive_real("tolerance_m", -1e-6, allow_zero=True),
            "tolerance_m: must be >= 0, got -1e-06",
        ),
        (lambda: integer("n", 2.0), "n: must be an integer, got float 2.0"),
        (
            lambda: integer("node_id", 0, minimum=1, maximum=127),
            "node_id: must be an integer from 1 to 127, got 0",
        ),
        (lambda: integer("budget.trials", 0, minimum=1), "budget.trials: must be an integer >= 1, got 0"),
        (lambda: integer("k", 9, maximum=8), "k: must be an integer <= 8, got 9"),
    ],
)
def test_a_refused_value_names_the_parameter_and_says_why(call, text):
    with pytest.raises(ParameterError) as raised:
        call()
    assert str(raised.value) == text


def test_a_package_gets_its_own_error():
    class OwnError(Exception):
        pass

    with pytest.raises(OwnError, match="^window must be an integer >= 1, got 0$"):
        integer("window", 0, minimum=1, error=lambda name, message: OwnError(f"{name} {message}"))
