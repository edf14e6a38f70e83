"""Chi-square quantiles against published table values (no scipy)."""

import math

import pytest

from drake_inspect.estimation.chi_square import chi_square_cdf, chi_square_quantile, wilson_hilferty_quantile

# (dof, 2.5% point, 97.5% point), from standard chi-square tables.
KNOWN = [
    (1, 0.000982069, 5.023886),
    (3, 0.2157953, 9.348404),
    (10, 3.246973, 20.483177),
    (24, 12.401150, 39.364077),
    (30, 16.790772, 46.979242),
    (100, 74.221927, 129.561197),
    (1000, 914.257, 1089.531),
]


@pytest.mark.parametrize("dof, lower, upper", KNOWN)
def test_quantiles_match_the_tables(dof, lower, upper):
    assert chi_square_quantile(0.025, dof) == pytest.approx(lower, rel=2e-6)
    assert chi_square_quantile(0.975, dof) == pytest.approx(upper, rel=2e-6)


@pytest.mark.parametrize("dof", [3, 24, 2400, 240_000])
def test_quantile_inverts_the_cdf(dof):
    for probability in (0.001, 0.025, 0.5, 0.975, 0.999):
        assert chi_square_cdf(chi_square_quantile(probability, dof), dof) == pytest.approx(probability, rel=1e-9)


def test_cdf_closed_forms():
    # dof 2: P = 1 - exp(-x/2); dof 1: P = erf(sqrt(x/2)).
    for x in (0.01, 0.7, 3.0, 20.0):
        assert chi_square_cdf(x, 2) == pytest.approx(1 - math.exp(-x / 2), rel=1e-12)
        assert chi_square_cdf(x, 1) == pytest.approx(math.erf(math.sqrt(x / 2)), rel=1e-12)


def test_wilson_hilferty_is_close_for_many_degrees_of_freedom_only():
    for dof, lower, upper in KNOWN[3:]:
        assert wilson_hilferty_quantile(0.025, dof) == pytest.approx(lower, rel=1.5e-3)
        assert wilson_hilferty_quantile(0.975, dof) == pytest.approx(upper, rel=1e-4)
    assert abs(wilson_hilferty_quantile(0.025, 3) / 0.2157953 - 1) > 0.1  # why the quantile is refined


@pytest.mark.parametrize("probability, dof", [(0.0, 3), (1.0, 3), (0.5, 0), (0.5, -2)])
def test_bad_arguments(probability, dof):
    with pytest.raises(ValueError):
        chi_square_quantile(probability, dof)
