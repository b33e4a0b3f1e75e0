"""continuation.events.locate_zero on test functions that never meet the tolerance: one
whose noise (a corrector's) is above it, and one that jumps across zero without a zero."""
import numpy as np

from continuation.events import locate_zero


def test_a_noisy_test_function_is_located_once_the_bracket_is_tiny():
    """g = 100 (s - s0) + noise of 1e-9 to 3e-9 with a random sign (the size of the noise a
    corrector's tolerance leaves in a test function), tolerance 1e-10: |g| never meets the
    tolerance.  The locator stops when the bracket is BRACKET_RTOL of the first and reports
    the zero located (|g| within 100 tolerances), to that bracket."""
    s0, calls = 215.44100367360, []

    def evaluate(s):                  # noise of 1e-9 - 3e-9, random sign, a fixed function of s
        calls.append(s)
        r = np.random.default_rng(int(np.float64(s).view(np.int64)) % 2**32)
        return 100.0 * (s - s0) + r.choice([-1.0, 1.0]) * (1e-9 + 2e-9 * r.random()), None
    s, g, _, evaluations, converged = locate_zero(evaluate, 210.0, 100 * (210.0 - s0), 220.0,
                                                  100 * (220.0 - s0), 1e-10)
    # 3 evaluations; the rule before (stop at |g| <= tolerance or a bracket at rounding
    # level) took 10 here, and all 40 on the Hopf curve on dynamic
    assert converged and evaluations <= 5 and len(calls) == evaluations
    assert abs(s - s0) <= 1e-10 * 10.0 + 1e-10      # BRACKET_RTOL of the first bracket (10)


def test_a_jump_is_not_a_zero():
    """g = sign(s - s0) (two eigenvalues swapping places): the bracket shrinks onto s0, but
    |g| stays 1, so the locator reports no zero (callers then drop the event)."""
    s0 = 1.2345

    def evaluate(s):
        return (1.0 if s > s0 else -1.0), None
    s, g, _, evaluations, converged = locate_zero(evaluate, 1.0, -1.0, 2.0, 1.0, 1e-10)
    assert not converged and abs(g) == 1.0
