import re

import pytest

from vag.errors import ParameterError
from vag.model.runs import MAX_NATURAL_PERIODS, MAX_SAMPLES, run_velocity

# Defaults at 5 mm/s: first break-away at x_b / v = 16.06 ms, limit cycle 6.921 ms.
T1_S, PERIOD_S = 0.01605561, 6.920918549587641e-3


@pytest.mark.parametrize(("duration_s", "rate_hz", "message"), [
    (0.01, 1.0, "duration 0.01 s at rate 1 Hz gives 1 sample per trajectory; need 2 to "
                f"{MAX_SAMPLES}"),
    (1e6, 20000.0, "duration 1e+06 s at rate 20000 Hz gives 2e+10 samples per trajectory"),
    (100.0, 1e308, "duration 100 s at rate 1e+308 Hz gives inf samples per trajectory"),
    (1e5, 1.0, f"is 2.19e+07 natural periods (at 219.4 Hz); the limit is "
               f"{MAX_NATURAL_PERIODS} periods (455.8 s)"),
    (0.0, 20000.0, "duration must be positive, got 0.0 s"),
])
def test_run_extent_limits(params, duration_s, rate_hz, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        run_velocity(params, 0.005, duration_s=duration_s, rate_hz=rate_hz)


def test_run_extent_bounds_are_inclusive(params):
    assert run_velocity(params, 0.005, duration_s=0.01, rate_hz=100.0).t_s.size == 2
    longest = 0.999 * MAX_NATURAL_PERIODS / params.natural_frequency_hz
    run = run_velocity(params, 0.005, duration_s=longest, rate_hz=1.0)
    assert run.n_cycles == pytest.approx((longest - T1_S) / PERIOD_S, abs=1)


@pytest.mark.parametrize(("velocity_m_s", "regime"), [(0.005, "stick-slip"),
                                                       (0.0087, "steady-sliding")])
def test_no_breakaway_has_no_amplitude(params, velocity_m_s, regime):
    run = run_velocity(params, velocity_m_s, duration_s=0.005)
    assert run.n_cycles == 0 and run.regime == regime   # the predicted regime
    assert run.amplitude_m is None
    assert run.amplitude_note.startswith("no break-away within 0.005 s;")
    entry = run.summary()
    assert entry["amplitude_m"] is None and entry["amplitude_note"] == run.amplitude_note


def test_amplitude_needs_one_whole_cycle_after_the_first_breakaway(params):
    reference = run_velocity(params, 0.005, duration_s=0.1).amplitude_m
    short = run_velocity(params, 0.005, duration_s=T1_S + 0.99 * PERIOD_S)
    assert short.breakaway_times_s[0] == pytest.approx(T1_S, rel=1e-6)
    assert short.n_cycles == 1 and short.amplitude_m is None
    assert "less than one cycle of 0.00692 s" in short.amplitude_note
    # just over one cycle: the limit cycle already, none of the initial loading
    just = run_velocity(params, 0.005, duration_s=T1_S + 1.01 * PERIOD_S)
    assert just.amplitude_note is None
    assert just.amplitude_m == pytest.approx(reference, rel=1e-5)   # 2001 points a cycle
    assert reference == pytest.approx(1.054e-5, rel=1e-3)


def test_amplitude_does_not_depend_on_the_output_rate(params):
    # steady sliding: the last damped period, which the old code took from the grid
    fine = run_velocity(params, 0.0087, duration_s=0.02, rate_hz=20000.0)
    coarse = run_velocity(params, 0.0087, duration_s=0.02, rate_hz=200.0)
    assert coarse.t_s.size == 5
    assert fine.amplitude_m == pytest.approx(7.38e-7, rel=1e-3)
    assert coarse.amplitude_m == pytest.approx(fine.amplitude_m, rel=1e-12)
