"""Occupied seat: transmissibility, resonance and SEAT against the dense numpy reference model."""

import jax
import numpy as np
import pytest
from helpers import (
    CHANNELS,
    central_difference,
    frequency_response_reference,
    lsim_reference,
    stationary_rms_reference,
)

import ride_jax as rj

SEAT, FLOOR = CHANNELS.index("seat_acc"), CHANNELS.index("floor_acc")


def _reference_ratio(v, f):
    """|seat_acc / floor_acc| of the full reference model, wheel-1 input (any input will do)."""
    h = frequency_response_reference(v, f)
    return np.abs(h[:, SEAT, 0] / h[:, FLOOR, 0]), np.abs(h[:, SEAT, 2] / h[:, FLOOR, 2])


def test_transmissibility_matches_full_model_ratio():
    v = rj.paper_vehicle().replace(c_seat=120.0)
    f = np.geomspace(0.05, 40.0, 300)
    front, rear = _reference_ratio(v, f)
    np.testing.assert_allclose(rj.seat_transmissibility(v, f), front, rtol=1e-9)
    np.testing.assert_allclose(front, rear, rtol=1e-9)  # a property of the chain alone
    assert float(rj.seat_transmissibility(v, 0.0)) == pytest.approx(1.0, abs=1e-12)


def test_resonance_is_the_dense_peak_of_the_paper_seat():
    """The paper's occupied seat resonates near 1.5 Hz with |T| about 14 (issue 13), not 9.43 Hz."""
    v = rj.paper_vehicle()
    f = np.linspace(1.4, 1.65, 25_001)  # 1e-5 Hz spacing
    ratio, _ = _reference_ratio(v, f)
    f_res, peak = (float(x) for x in rj.seat_resonance(v))
    assert f_res == pytest.approx(f[np.argmax(ratio)], abs=2e-5)
    assert peak == pytest.approx(ratio.max(), rel=1e-8)
    assert 1.4 < f_res < 1.6 and 13 < peak < 15


def test_resonance_gradient_matches_central_difference():
    v = rj.paper_vehicle()
    grad = jax.grad(lambda k: rj.seat_resonance(v.replace(k_body=k))[0])(13000.0)
    fd = central_difference(lambda k: float(rj.seat_resonance(v.replace(k_body=k))[0]), 13000.0)
    assert float(grad) == pytest.approx(fd, rel=1e-5)


def test_seat_factor_matches_dense_integral():
    v = rj.paper_vehicle()
    road = rj.iso8608_road("C")
    ref = stationary_rms_reference(v, road, 80 / 3.6, ("seat_acc", "floor_acc"), "Wk")
    m = rj.seat_metrics(v, road, speed=80 / 3.6)
    assert float(m.seat_aw) == pytest.approx(ref[0], rel=5e-3)
    assert float(m.floor_aw) == pytest.approx(ref[1], rel=5e-3)
    assert float(m.seat_factor) == pytest.approx(ref[0] / ref[1], rel=5e-3)
    assert float(rj.seat_factor(v, road, speed=80 / 3.6)) == pytest.approx(
        float(m.seat_factor), rel=1e-12
    )


def test_seat_factor_against_time_domain_ratio():
    """SEAT from a long lsim run of the reference model on a seeded road, Wk-weighted by scipy."""
    v = rj.paper_vehicle()
    speed = 80 / 3.6
    road = rj.iso8608_road("C")
    dt, duration = 0.002, 150.0
    t = np.arange(0.0, duration, dt)
    u = np.asarray(rj.wheel_inputs(road, v, speed=speed, t=t, key=jax.random.key(3)))
    y = lsim_reference(v, t, u, ("seat_acc", "floor_acc"))
    # Wk as a continuous filter, discretised by scipy (independent of ride_jax.weight_signal).
    from ride_jax._comfort.weighting import weighting

    f = np.fft.rfftfreq(len(t), dt)
    keep = t >= 10.0
    aw = []
    for i in range(2):
        spec = np.fft.rfft(y[:, i]) * np.asarray(weighting("Wk", f))
        aw.append(np.sqrt(np.mean(np.fft.irfft(spec, len(t))[keep] ** 2)))
    m = rj.seat_metrics(v, road, speed=speed)
    assert aw[0] / aw[1] == pytest.approx(float(m.seat_factor), rel=0.08)


@pytest.mark.parametrize("n, last", [(3, 2), (5, 1)])
def test_last_pivot_is_one_over_the_inverse_diagonal(n, last):
    """The resonance search's elementwise pivot against numpy's inverse (batches of
    complex symmetric, diagonally dominant matrices, as the chain's dynamic stiffness)."""
    from ride_jax._response.seat import _last_pivot

    rng = np.random.default_rng(n)
    a = rng.normal(size=(4, n, n)) + 1j * rng.normal(size=(4, n, n))
    z = a + np.swapaxes(a, -1, -2) + 4 * n * np.eye(n)
    expected = 1.0 / np.linalg.inv(z)[:, last, last]
    got = jax.jit(_last_pivot, static_argnums=1)(z, last)  # traced, as the search runs it
    np.testing.assert_allclose(np.asarray(got), expected, rtol=1e-13)


def test_bad_input():
    v = rj.paper_vehicle()
    with pytest.raises(ValueError, match="ISO8608Road"):
        rj.seat_factor(v, rj.SineRoad(), speed=20.0)
    with pytest.raises(ValueError, match="speed"):
        rj.seat_metrics(v, rj.iso8608_road("C"), speed=-1.0)
    with pytest.raises(ValueError):
        rj.seat_transmissibility(v, -1.0)


@pytest.mark.parametrize("c_seat", [50.0, 300.0, 2000.0])
def test_table_resonance_by_elimination_is_the_dense_peak(c_seat):
    # A table's resonance takes T by elimination in its Newton steps too (issue 41): the peak
    # of the full reference model's seat / floor ratio on a dense grid, and seat_resonance's.
    from ride_jax._model.assembly import as_model
    from ride_jax._response.seat import table_resonance

    v = rj.paper_vehicle().replace(c_seat=c_seat)
    f_res, peak = (float(x) for x in jax.jit(table_resonance)(as_model(v)))
    f = np.linspace(0.97 * f_res, 1.03 * f_res, 20_001)
    ratio, _ = _reference_ratio(v, f)
    assert f_res == pytest.approx(f[np.argmax(ratio)], abs=2 * (f[1] - f[0]))
    assert peak == pytest.approx(ratio.max(), rel=1e-8)
    solve_res, solve_peak = (float(x) for x in rj.seat_resonance(v))
    assert f_res == pytest.approx(solve_res, rel=1e-10)
    assert peak == pytest.approx(solve_peak, rel=1e-10)
