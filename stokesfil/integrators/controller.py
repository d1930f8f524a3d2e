"""Step-size control of the adaptive native methods (an elementary integral controller).

After an accepted step of scaled error ``err`` (<= 1 accepts) from a method whose embedded
estimate has order q, the next step is ``h * factor`` with

    factor = clip(SAFETY * err^(-1/(q + 1)), FACTOR_MIN, FACTOR_MAX)

A method that can keep its LU of W = I - gamma h A across steps (one that reuses A) holds h
for factors in [HOLD_LOW, HOLD_HIGH], so that the LU stays; a method that forms A at every
step gains nothing from holding and takes the factor as it is (4 % fewer steps on the pair
at M_b = 3, reports/benchmarks.md). A step that failed outright (non-finite or inadmissible
state) is retried with REJECT_FACTOR. Gustafsson's PI controller (exponents 0.7/k, 0.4/k)
was measured in place of this one and took 36 % more steps on that pair: with 8 rejected
steps in 29,000 there are no rejections for it to save. Kept apart from the driver, as
diffrax keeps its ``PIDController``, so another controller is one new function here.
"""

from __future__ import annotations

from numba import njit

from .. import _numba_cache  # noqa: F401 - installs the cache locator before the njit below

SAFETY = 0.9
FACTOR_MIN = 0.2
FACTOR_MAX = 5.0
#: accepted-step factors in [HOLD_LOW, HOLD_HIGH] keep h (the LU of W = I - gamma h A stays)
HOLD_LOW = 1.0
HOLD_HIGH = 1.2
REJECT_FACTOR = 0.25


@njit(cache=True)
def factor_after_accept(err, exponent, hold):
    """Step factor after an accepted step; exponent = -1 / (q + 1); hold: the method can
    keep its LU while h is unchanged."""
    if err == 0.0:
        return FACTOR_MAX
    fac = min(FACTOR_MAX, max(FACTOR_MIN, SAFETY * err ** exponent))
    if hold and HOLD_LOW <= fac <= HOLD_HIGH:
        return 1.0
    return fac


@njit(cache=True)
def factor_after_reject(err, exponent, state_ok):
    """Step factor after a rejected step (state_ok False: the step failed outright)."""
    if state_ok and err < 1e300:
        return max(FACTOR_MIN, SAFETY * err ** exponent)
    return REJECT_FACTOR
