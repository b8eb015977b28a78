"""Credit in time (voicereward.rl.credit): a feedback's weights over the recent steps sum to 1,
fall inside the delay window, do not depend on the clock's origin, and match the window's
distribution."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy import stats

from voicereward.errors import UserError
from voicereward.rl.credit import (
    DEEP_TAMER_WINDOW,
    DEFAULT_SPEECH_WINDOW,
    TAMER_WINDOW,
    CreditWindow,
    speech_start,
)

WINDOWS = {
    "speech": DEFAULT_SPEECH_WINDOW,
    "tamer": TAMER_WINDOW,
    "deep-tamer": DEEP_TAMER_WINDOW,
    "gamma-cut": CreditWindow("gamma", 0.3, 1.2, 2.0, 0.25),
}


@st.composite
def step_grids(draw):
    """Contiguous steps of random lengths from a random origin, and a feedback time near them."""
    durations = draw(st.lists(st.floats(0.05, 2.0), min_size=1, max_size=12))
    origin = draw(st.floats(-100.0, 100.0))
    edges = origin + np.concatenate([[0.0], np.cumsum(durations)])
    time = draw(st.floats(edges[0] - 1.0, edges[-1] + 5.0))
    return edges[:-1], edges[1:], time


def overlap(starts, ends, low, high):
    """Length of each step's overlap with the interval [low, high]."""
    return np.clip(np.minimum(ends, high) - np.maximum(starts, low), 0.0, None)


@pytest.mark.parametrize("name", WINDOWS)
@settings(max_examples=150, deadline=None)
@given(grid=step_grids(), shift=st.floats(-1000.0, 1000.0))
def test_weights_sum_to_one_inside_the_window_and_ignore_the_origin(name, grid, shift):
    window = WINDOWS[name]
    starts, ends, time = grid
    weights = window.weights(starts, ends, time)
    assert weights.shape == starts.shape and weights.dtype == np.float64
    assert np.all(weights >= 0)
    # the events the feedback can be about happened in [time - high, time - low]
    inside = overlap(starts, ends, time - window.high, time - window.low)
    # wholly outside the window: no credit (up to the rounding of a shared boundary)
    assert np.all(weights[inside == 0] <= 1e-9)
    if np.any(inside > 1e-3):
        assert weights.sum() == pytest.approx(1.0)
        assert np.all(weights[inside > 1e-3] > 0)  # inside it: some credit
        shifted = window.weights(starts + shift, ends + shift, time + shift)
        np.testing.assert_allclose(shifted, weights, atol=1e-6)
    elif not np.any(inside > 0):
        assert np.all(weights == 0)  # no step overlaps: the feedback credits nothing


@pytest.mark.parametrize("name", WINDOWS)
@settings(max_examples=150, deadline=None)
@given(grid=step_grids(), shift=st.floats(-1000.0, 1000.0))
def test_event_weights_sum_to_one_fall_inside_the_window_and_ignore_the_origin(name, grid, shift):
    """The teaching loop's form: each step credited at its end, when its outcome shows."""
    window = WINDOWS[name]
    _, ends, time = grid
    delays = time - ends
    # a delay on a bound is inside or out by the last bit: the origin shift rounds it
    assume(
        np.all(np.abs(delays - window.low) > 1e-9) and np.all(np.abs(delays - window.high) > 1e-9)
    )
    weights = window.event_weights(ends, time)
    inside = (delays >= window.low) & (delays <= window.high)
    assert np.all(weights >= 0) and np.all(weights[~inside] == 0)
    if np.any(window.density(delays) > 0):
        assert weights.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(
            window.event_weights(ends + shift, time + shift), weights, atol=1e-6
        )
    else:
        assert np.all(weights == 0)
    # the density is the derivative of the distribution function inside the window
    mid = (window.low + window.high) / 2
    numeric = (window.cdf(mid + 1e-5) - window.cdf(mid - 1e-5)) / 2e-5
    assert float(window.density(mid)) == pytest.approx(float(numeric), rel=1e-3)


def test_uniform_credit_is_the_share_of_the_window_each_step_covers():
    window = CreditWindow("uniform", 0.25, 1.75)
    starts, ends = np.arange(5.0), np.arange(1.0, 6.0)
    # feedback at 3.0: events in [1.25, 2.75]: half in step 1, half in step 2
    np.testing.assert_allclose(window.weights(starts, ends, 3.0), [0, 0.5, 0.5, 0, 0])
    # feedback at 2.5: events in [0.75, 2.25]: 0.25, 1 and 0.25 of 1.5 s
    np.testing.assert_allclose(window.weights(starts, ends, 2.5), [1 / 6, 2 / 3, 1 / 6, 0, 0])
    # before any step, or long after all of them: nothing
    assert not window.weights(starts, ends, 0.1).any()
    assert not window.weights(starts, ends, 5.0 + window.horizon + 0.01).any()
    # only part of the window covered: what is covered is normalised to 1
    np.testing.assert_allclose(window.weights(starts[:2], ends[:2], 3.0), [0, 1])


@pytest.mark.parametrize("window", [TAMER_WINDOW, WINDOWS["gamma-cut"]])
def test_gamma_credit_is_the_truncated_gammas_mass_on_each_step(window):
    starts, ends = np.arange(0.0, 6.0, 0.3), np.arange(0.3, 6.3, 0.3)
    time = 5.0
    gamma = stats.gamma(window.shape, scale=window.scale)
    mass = gamma.cdf(window.high) - gamma.cdf(window.low)

    def cdf(delay):
        delay = np.clip(delay, window.low, window.high)
        return (gamma.cdf(delay) - gamma.cdf(window.low)) / mass

    expected = cdf(time - starts) - cdf(time - ends)
    weights = window.weights(starts, ends, time)
    np.testing.assert_allclose(weights, expected / expected.sum(), atol=1e-12)
    assert weights.sum() == pytest.approx(1.0)
    if window == TAMER_WINDOW:  # the most credit goes to the step around the mode, 0.28 s back
        mode = time - (window.shape - 1) * window.scale
        assert starts[np.argmax(weights)] <= mode < ends[np.argmax(weights)]


def test_gamma_credit_matches_sampled_delays():
    window = TAMER_WINDOW
    rng = np.random.default_rng(0)
    delays = rng.gamma(window.shape, window.scale, 200_000)
    delays = delays[(delays >= window.low) & (delays <= window.high)]
    starts, ends = np.arange(0.0, 4.0, 0.25), np.arange(0.25, 4.25, 0.25)
    events = 4.0 - delays
    sampled = np.histogram(events, bins=np.append(starts, ends[-1]))[0] / len(events)
    np.testing.assert_allclose(window.weights(starts, ends, 4.0), sampled, atol=5e-3)


def test_the_named_windows_and_the_horizon():
    assert DEFAULT_SPEECH_WINDOW == CreditWindow("gamma", 0.2, 2.5, 4.0, 0.2)
    assert abs(DEFAULT_SPEECH_WINDOW.shape * DEFAULT_SPEECH_WINDOW.scale - 0.8) < 1e-9  # mean 0.8 s
    assert TAMER_WINDOW == CreditWindow("gamma", 0.0, 4.0, 2.0, 0.28)
    assert DEEP_TAMER_WINDOW == CreditWindow("uniform", 0.2, 4.0)
    for window in WINDOWS.values():
        assert window.horizon == window.high
    # a step that ended just beyond the horizon gets nothing, one just inside does
    weights = DEEP_TAMER_WINDOW.weights(np.array([0.0, 1.0]), np.array([1.0, 2.0]), 5.1)
    assert weights[0] == 0 and weights[1] == 1


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kind": "triangle"},
        {"low": -0.1},
        {"low": 1.0, "high": 1.0},
        {"low": 2.0, "high": 1.0},
        {"high": float("inf")},
        {"kind": "gamma", "shape": 0.0},
        {"kind": "gamma", "scale": -1.0},
        {"kind": "gamma", "low": 60.0, "high": 61.0},  # no mass of Gamma(2, 0.28) there
    ],
)
def test_a_bad_window_is_refused(kwargs):
    with pytest.raises(UserError):
        CreditWindow(**kwargs)


def test_bad_step_times_are_refused():
    with pytest.raises(UserError, match="same length"):
        DEFAULT_SPEECH_WINDOW.weights(np.zeros(2), np.ones(3), 1.0)
    with pytest.raises(UserError, match="end before"):
        DEFAULT_SPEECH_WINDOW.weights(np.ones(2), np.zeros(2), 1.0)


def test_speech_start_moves_an_arrival_back_by_speech_and_recognition():
    assert speech_start(10.0, 1.2, 0.3) == pytest.approx(8.5)
    with pytest.raises(UserError):
        speech_start(10.0, -1.0, 0.3)
    # a transcript stamped at its arrival would credit later steps than the one meant
    starts, ends = np.arange(10.0), np.arange(1.0, 11.0)
    meant = 5.5 + 0.8  # speech started 0.8 s after the middle of step 5 and lasted 1.2 s
    arrival = meant + 1.2 + 0.3
    weights = DEFAULT_SPEECH_WINDOW.weights(starts, ends, speech_start(arrival, 1.2, 0.3))
    assert np.argmax(weights) == 5
    assert np.argmax(DEFAULT_SPEECH_WINDOW.weights(starts, ends, arrival)) > 5
