"""Chi-square quantiles without scipy: the Wilson-Hilferty approximation, refined to the exact quantile.

Used for the NEES consistency band of the Monte Carlo study: the mean of m
independent NEES terms of d degrees of freedom each is chi-square with m d
degrees of freedom, divided by m.
"""

from __future__ import annotations

import math
from statistics import NormalDist

from drake_inspect.validation import require_positive

_MAX_TERMS = 100_000
_RELATIVE_TOLERANCE = 1e-13


def wilson_hilferty_quantile(probability: float, dof: float) -> float:
    """x with P(chi2_dof <= x) ~ probability: dof (1 - 2/(9 dof) + z sqrt(2/(9 dof)))^3.

    Relative error below 1e-3 from dof = 20 on for the 2.5% and 97.5% points,
    about 16% at the 2.5% point of dof = 3.
    """
    _check(probability, dof)
    c = 2.0 / (9.0 * dof)
    z = NormalDist().inv_cdf(probability)
    return dof * max(1.0 - c + z * math.sqrt(c), 0.0) ** 3


def chi_square_cdf(x: float, dof: float) -> float:
    """P(chi2_dof <= x), the regularized lower incomplete gamma P(dof/2, x/2)."""
    require_positive("dof", dof)
    if x <= 0:
        return 0.0
    a, y = 0.5 * dof, 0.5 * x
    log_prefactor = -y + a * math.log(y) - math.lgamma(a)
    if y < a + 1.0:
        # Series: P = e^-y y^a / Gamma(a) sum_n y^n / (a (a+1) ... (a+n)).
        term = total = 1.0 / a
        for n in range(1, _MAX_TERMS):
            term *= y / (a + n)
            total += term
            if abs(term) < abs(total) * 1e-16:
                return min(1.0, math.exp(log_prefactor) * total)
        raise RuntimeError(f"chi_square_cdf: series did not converge (x = {x}, dof = {dof})")
    # Continued fraction for Q = 1 - P (modified Lentz).
    tiny = 1e-300
    b = y + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for n in range(1, _MAX_TERMS):
        an = -n * (n - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-16:
            return max(0.0, 1.0 - math.exp(log_prefactor) * h)
    raise RuntimeError(f"chi_square_cdf: continued fraction did not converge (x = {x}, dof = {dof})")


def chi_square_quantile(probability: float, dof: float) -> float:
    """x with P(chi2_dof <= x) = probability: Newton's method on the CDF from the Wilson-Hilferty guess."""
    _check(probability, dof)
    a = 0.5 * dof
    x = max(wilson_hilferty_quantile(probability, dof), 1e-8 * dof)
    for _ in range(100):
        log_density = (a - 1.0) * math.log(x) - 0.5 * x - a * math.log(2.0) - math.lgamma(a)
        step = (chi_square_cdf(x, dof) - probability) / math.exp(log_density)
        # Newton, kept positive (halve towards 0 instead of stepping past it).
        new = x - step if x - step > 0 else 0.5 * x
        if abs(new - x) <= _RELATIVE_TOLERANCE * x:
            return new
        x = new
    raise RuntimeError(f"chi_square_quantile: no convergence (probability = {probability}, dof = {dof})")


def _check(probability: float, dof: float) -> None:
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability must be in (0, 1), got {probability!r}")
    require_positive("dof", dof)
