"""flightlog.app.numfmt: every number formatter of the app, with known answers."""

import math

import numpy as np
import pytest

from flightlog.app import numfmt
from flightlog.app.numfmt import DASH, significant


@pytest.mark.parametrize("value, digits, expected", [
    (0.0, 4, "0"),
    (1.0, 4, "1.000"),
    (123.456, 4, "123.5"),
    (-0.012345, 3, "-0.0123"),
    (999999.0, 4, "999999"),
    (1234567.0, 4, "1.235e+06"),
    (0.00012345, 4, "0.0001234"),   # 1e-4 is still fixed by default
    (0.000012345, 4, "1.234e-05"),
])
def test_known_answers(value, digits, expected):
    assert significant(value, digits) == expected


def test_the_smallest_fixed_magnitude_can_be_raised():
    assert significant(0.00012345, 4, smallest_fixed_exponent=-3) == "1.234e-04"
    assert significant(0.0012345, 4, smallest_fixed_exponent=-3) == "0.001234"


MISSING = [None, float("nan"), float("inf"), -float("inf"), True, "1.5", np.float32("nan")]


@pytest.mark.parametrize("value", MISSING)
def test_one_rule_for_missing_values(value):
    assert numfmt.finite(value) is None
    assert numfmt.number(value) == DASH and numfmt.number(value, missing="-") == "-"
    assert numfmt.fixed(value, 1) == DASH and numfmt.percent(value) == DASH and numfmt.exact(value) == ""
    assert numfmt.param(value) == "nan" and numfmt.p_value(value) == "-" and numfmt.duration(value) == "unknown"


def test_finite_gives_plain_python_numbers():
    assert numfmt.finite(np.int64(7)) == 7 and type(numfmt.finite(np.int64(7))) is int
    assert type(numfmt.finite(np.float32(0.5))) is float and numfmt.finite(np.float32(0.5)) == 0.5
    assert numfmt.finite(3) == 3 and numfmt.finite(-2.5) == -2.5


@pytest.mark.parametrize("value, expected", [
    (12345, "12,345"), (np.int64(1234567), "1,234,567"), (0.123456, "0.1235"), (12345.678, "12346"),
    (2e6, "2.000e+06"), (-3.5e-5, "-3.500e-05"), (0, "0"),
])
def test_number(value, expected):
    assert numfmt.number(value) == expected


def test_number_variants_of_the_terminal_tables():
    assert numfmt.number(5, 4, group_integers=False) == "5.000"
    assert numfmt.number(0.00012345, 4, smallest_fixed_exponent=-3) == "1.234e-04"


@pytest.mark.parametrize("value, decimals, width, expected", [
    (1.25, 1, 0, "1.2"), (1.35, 1, 0, "1.4"), (7, 2, 0, "7.00"), (-0.004, 2, 0, "-0.00"), (12.3456, 2, 9, "    12.35"),
])
def test_fixed(value, decimals, width, expected):
    assert numfmt.fixed(value, decimals, width=width) == expected


def test_percent_and_exact():
    assert numfmt.percent(0.25) == "25%" and numfmt.percent(1) == "100%" and numfmt.percent(0.005) == "0%"
    for v in (0.1, 1 / 3, 1e-300, 123456789.123, -2.5, np.float64(0.7)):
        assert float(numfmt.exact(v)) == v  # the exact value round-trips
    assert numfmt.exact(3) == "3.0"


@pytest.mark.parametrize("value, expected", [
    (4.0, "4"), (-1.0, "-1"), (0.135, "0.135"), (np.float32(0.15), "0.15"), (1048575.0, "1048575"),
    (1.5e-5, "1.5e-05"), (2e9, "2e+09"), (123.4567891, "123.457"),
])
def test_param(value, expected):
    assert numfmt.param(value) == expected


@pytest.mark.parametrize("value, expected", [(0.5, "0.5"), (0.04321, "0.043"), (0.001, "0.001"),
                                             (0.000123, "1.2e-04"), (0.0, "0.0e+00")])
def test_p_value(value, expected):
    assert numfmt.p_value(value) == expected


@pytest.mark.parametrize("seconds, expected", [(0.0, "0.0 s"), (59.94, "59.9 s"), (754.2, "12 min 34.2 s"),
                                               (3600.0, "1 h 0 min 0 s"), (7322.6, "2 h 2 min 3 s")])
def test_duration(seconds, expected):
    assert numfmt.duration(seconds) == expected


@pytest.mark.parametrize("n_bytes, expected", [(0, "0 B"), (1023, "1023 B"), (1024, "1.0 KiB"),
                                               (3146291, "3.0 MiB"), (5 * 1024 ** 3, "5.0 GiB")])
def test_size(n_bytes, expected):
    assert numfmt.size(n_bytes) == expected


def test_number_agrees_with_significant_on_many_values():
    rng = np.random.default_rng(3)
    for v in np.concatenate([10 ** rng.uniform(-9, 9, 5000), -(10 ** rng.uniform(-9, 9, 5000))]):
        text = numfmt.number(float(v))
        assert text == significant(float(v), 4)
        assert math.isclose(float(text), v, rel_tol=5e-4)  # 4 significant figures hold the value


def test_short_drops_trailing_zeros():
    from flightlog.app.numfmt import short

    assert [short(v) for v in (5.0, 0.3, 18.42297692914094, 1200.0, 0, 10.61054, -0.02)] == \
        ["5", "0.3", "18.42", "1200", "0", "10.61", "-0.02"]
    assert short(1.5e-7) == "1.5e-07" and short(1234567.0) == "1.235e+06" and short(None) == "\u2014"
    assert short(0.000920447, 2) == "0.00092" and short(float("nan")) == "\u2014"
