"""The paper's road test with the rear sine in phase (issue 13 §6), against scipy lsim."""

import numpy as np
import pytest
from helpers import lsim_reference

import ride_jax as rj
from ride_jax._app.reproduce import format_steady_state, steady_state


def test_in_phase_input_definition():
    v = rj.paper_vehicle()
    speed = 80 / 3.6
    delay = (1.2218 + 1.2886) / speed
    t = np.linspace(0.0, 2.0, 2001)
    u = np.asarray(rj.wheel_inputs(rj.SineRoad(rear="in_phase"), v, speed=speed, t=t))
    front = 0.001 * np.sin(2 * np.pi * 0.8 * t)
    np.testing.assert_allclose(u[:, 0], front, atol=1e-15)
    np.testing.assert_allclose(u[:, 3], np.where(t >= delay, front, 0.0), atol=1e-15)
    with pytest.raises(ValueError, match="rear must be one of"):
        rj.SineRoad(rear="sideways")


def test_in_phase_reproduces_the_paper_and_matches_lsim():
    values, response = steady_state(rear="in_phase")
    # Issue 13: seat 0.1216, bounce 3.99 mm, pitch 0.032 deg, roll 0.047 deg peak to peak.
    assert values["seat_acc_peak"] == pytest.approx(0.1216, abs=5e-4)
    assert values["bounce_peak_mm"] == pytest.approx(3.99, abs=0.01)
    assert values["pitch_pp_deg"] == pytest.approx(0.032, abs=1e-3)
    assert values["roll_pp_deg"] == pytest.approx(0.047, abs=1e-3)
    # Independent check: the reference model under lsim with the same input.
    v = rj.paper_vehicle()
    t = np.asarray(response.t)
    delay = (1.2218 + 1.2886) / (80 / 3.6)
    w = 2 * np.pi * 0.8
    front = 0.001 * np.sin(w * t)
    rear = np.where(t >= delay, front, 0.0)
    u = np.stack([front, front, rear, rear], axis=1)
    ud = np.stack(
        [0.001 * w * np.cos(w * t)] * 2
        + [np.where(t >= delay, 0.001 * w * np.cos(w * t), 0.0)] * 2,
        axis=1,
    )
    y = lsim_reference(v, t, u, ("pitch",), x0=np.zeros(20), Ud=ud)[:, 0]
    last = t >= t[-1] - 10.0
    pp = np.degrees(np.ptp(y[last]))
    assert values["pitch_pp_deg"] == pytest.approx(pp, rel=0.01)
    delayed, _ = steady_state()
    assert delayed["pitch_pp_deg"] == pytest.approx(0.090, abs=1e-3)  # the physical road
    text = format_steady_state(delayed, values)
    assert "in phase" in text and "physical" in text
