"""Roads and wheel inputs: ISO 8608 spectra, coherence, rear delay, events, measured profiles."""

import jax
import numpy as np
import pytest
import scipy.signal

import ride_jax as rj

CAR = rj.paper_vehicle()
SPEED = 80 / 3.6
DELAY = float(CAR.wheelbase) / SPEED  # 0.113 s, the paper's rear delay


def octave_band_ratios(n, measured, expected, lo=0.05, hi=5.0):
    """Mean measured / mean expected PSD in octave bands [lo 2^k, lo 2^(k+1)] up to ``hi``."""
    ratios = []
    edge = lo
    while edge < hi:
        band = (n >= edge) & (n < min(2 * edge, hi))
        ratios.append(measured[band].mean() / expected[band].mean())
        edge *= 2
    return np.array(ratios)


@pytest.mark.parametrize("road_class", ["A", "C", "E"])
def test_iso8608_welch_psd_matches_class_in_octave_bands(road_class):
    road = rj.iso8608_road(road_class)
    x, z = rj.iso8608_profile(road, length=3000.0, key=jax.random.key(7))
    dx = float(x[1] - x[0])
    n, psd = scipy.signal.welch(np.asarray(z), fs=1 / dx, nperseg=2**14, axis=0)  # one-sided
    expected = np.asarray(rj.iso8608_psd(road, n))
    for track in (0, 1):
        ratios = octave_band_ratios(n, psd[:, track], expected)
        assert np.all(np.abs(ratios - 1) < 0.10), ratios


def test_waviness_and_band_are_honoured():
    road = rj.ISO8608Road(gd_n0=64e-6, waviness=2.5, n_min=0.05, n_max=2.0)
    x, z = rj.iso8608_profile(road, length=3000.0, key=jax.random.key(1))
    dx = float(x[1] - x[0])
    assert dx == pytest.approx(1 / 16)  # 8 points per shortest wave
    n, psd = scipy.signal.welch(np.asarray(z[:, 0]), fs=1 / dx, nperseg=2**13)
    with np.errstate(divide="ignore"):
        expected = 64e-6 * (n / 0.1) ** -2.5
    ratios = octave_band_ratios(n, psd, expected, lo=0.1, hi=2.0)
    assert np.all(np.abs(ratios - 1) < 0.10), ratios
    # Nothing outside the band: the power above n_max is round-off.
    assert psd[n > 3.0].max() < 1e-12 * psd[(n > 0.1) & (n < 2.0)].max()


@pytest.mark.parametrize("tracks", ["identical", "independent", "coherent"])
def test_left_right_coherence_follows_track_coherence(tracks):
    road = rj.iso8608_road("C", tracks=tracks, n_coherence=0.3)
    x, z = rj.iso8608_profile(road, length=4000.0, key=jax.random.key(11))
    dx = float(x[1] - x[0])
    z = np.asarray(z)
    n, cross = scipy.signal.csd(z[:, 0], z[:, 1], fs=1 / dx, nperseg=2**13)
    _, left = scipy.signal.welch(z[:, 0], fs=1 / dx, nperseg=2**13)
    gamma = np.asarray(rj.track_coherence(road, n))
    # Band-averaged Re(cross-spectrum) / auto-spectrum against gamma(n) weighted the same way.
    measured = octave_band_ratios(n, np.real(cross), left, lo=0.05, hi=2.0)
    target = octave_band_ratios(n, gamma * left, left, lo=0.05, hi=2.0)
    np.testing.assert_allclose(measured, target, atol=0.1)
    if tracks == "identical":
        np.testing.assert_array_equal(z[:, 0], z[:, 1])


def test_same_key_same_road_other_key_other_road():
    road = rj.iso8608_road("C")
    _, a = rj.iso8608_profile(road, length=200.0, key=jax.random.key(0))
    _, b = rj.iso8608_profile(road, length=200.0, key=jax.random.key(0))
    _, c = rj.iso8608_profile(road, length=200.0, key=jax.random.key(1))
    np.testing.assert_array_equal(a, b)
    assert np.corrcoef(np.asarray(a[:, 0]), np.asarray(c[:, 0]))[0, 1] < 0.5


def test_sine_rear_wheels_are_delayed_and_see_nothing_before():
    t = np.linspace(0.0, 2.0, 2001)
    u = np.asarray(rj.wheel_inputs(rj.SineRoad(), CAR, speed=SPEED, t=t))
    front = 0.001 * np.sin(2 * np.pi * 0.8 * t)
    rear = np.where(t >= DELAY, 0.001 * np.sin(2 * np.pi * 0.8 * (t - DELAY)), 0.0)
    np.testing.assert_allclose(u[:, 0], front, atol=1e-15)
    np.testing.assert_allclose(u[:, 1], front, atol=1e-15)
    np.testing.assert_allclose(u[:, 2], rear, atol=1e-15)
    np.testing.assert_allclose(u[:, 3], rear, atol=1e-15)
    assert np.all(u[t < DELAY, 2:] == 0.0)
    assert DELAY == pytest.approx(0.113, abs=5e-4)  # NOTES.md


@pytest.mark.parametrize("kind, sign", [("bump", 1.0), ("pothole", -1.0)])
def test_half_sine_event_under_each_wheel(kind, sign):
    road = rj.EventRoad(height=0.04, length=0.5, position=2.0, kind=kind)
    t = np.linspace(0.0, 0.5, 5001)
    u = np.asarray(rj.wheel_inputs(road, CAR, speed=10.0, t=t))
    s_front = 10.0 * t - 2.0
    expected = (
        sign * 0.04 * np.where((s_front >= 0) & (s_front <= 0.5), np.sin(np.pi * s_front / 0.5), 0)
    )
    np.testing.assert_allclose(u[:, 0], expected, atol=1e-12)
    s_rear = s_front - float(CAR.wheelbase)
    expected = (
        sign * 0.04 * np.where((s_rear >= 0) & (s_rear <= 0.5), np.sin(np.pi * s_rear / 0.5), 0)
    )
    np.testing.assert_allclose(u[:, 3], expected, atol=1e-12)
    assert sign * u[:, 0].max() <= 0.04 + 1e-15


def test_step_event():
    road = rj.EventRoad(height=0.02, length=0.0, position=1.0, kind="step")
    t = np.array([0.0, 0.099, 0.101, 1.0])
    u = np.asarray(rj.wheel_inputs(road, CAR, speed=10.0, t=t))
    np.testing.assert_allclose(u[:, 0], [0, 0, 0.02, 0.02])
    np.testing.assert_allclose(u[:, 2], [0, 0, 0, 0.02])  # rear wheel reaches it after 0.351 s


def test_measured_profile_under_the_wheels(tmp_path):
    x = np.linspace(10.0, 110.0, 1001)  # any origin: the rear wheels start at x[0]
    z = np.stack([0.01 * np.sin(x), 0.02 * np.cos(x)], axis=1)
    path = tmp_path / "road.csv"
    np.savetxt(path, np.column_stack([x, z]), delimiter=",", header="x,z_left,z_right", comments="")
    road = rj.load_profile(str(path))
    t = np.linspace(0.0, 3.0, 31)
    u = np.asarray(rj.wheel_inputs(road, CAR, speed=20.0, t=t))
    wb = float(CAR.wheelbase)
    xr, xf = 10.0 + 20.0 * t, 10.0 + 20.0 * t + wb
    np.testing.assert_allclose(u[:, 0], np.interp(xf, x, z[:, 0]), atol=1e-15)  # front left
    np.testing.assert_allclose(u[:, 1], np.interp(xf, x, z[:, 1]), atol=1e-15)  # front right
    np.testing.assert_allclose(u[:, 2], np.interp(xr, x, z[:, 1]), atol=1e-15)  # rear right
    np.testing.assert_allclose(u[:, 3], np.interp(xr, x, z[:, 0]), atol=1e-15)  # rear left
    with pytest.raises(ValueError, match="needs speed \\* duration \\+ wheelbase"):
        rj.wheel_inputs(road, CAR, speed=40.0, t=t)


def test_bad_wheel_input_arguments():
    t = np.linspace(0, 1, 11)
    with pytest.raises(ValueError, match="speed must be > 0"):
        rj.wheel_inputs(rj.SineRoad(), CAR, speed=0.0, t=t)
    with pytest.raises(ValueError, match="key is required"):
        rj.wheel_inputs(rj.iso8608_road("B"), CAR, speed=10.0, t=t)
    with pytest.raises(ValueError, match="length must be > 0"):
        rj.iso8608_profile(rj.iso8608_road("B"), length=0.0, key=jax.random.key(0))
    with pytest.raises(ValueError, match="height must be > 0"):
        rj.EventRoad(height=-0.01)
    with pytest.raises(ValueError, match="unknown road kind"):
        rj.parse_road_spec("gravel:1")
    with pytest.raises(ValueError, match="unknown ISO 8608 road class"):
        rj.parse_road_spec("iso8608:Q")
