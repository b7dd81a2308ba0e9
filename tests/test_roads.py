"""Roads and wheel inputs: ISO 8608 spectra, coherence, rear delay, events, measured profiles."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.signal
import scipy.special

import ride_jax as rj
from ride_jax._road.iso8608 import profile_grid

CAR = rj.paper_vehicle()
SPEED = 80 / 3.6
DELAY = float(CAR.wheelbase) / SPEED  # 0.113 s, the paper's rear delay


def welch_band_tolerance(n, band, nperseg, n_total):
    """4 standard deviations of a band-averaged Welch PSD ratio for a sum of cosines with exact
    amplitudes and random phases: each segment's periodogram line scatters like a chi-square with
    2 degrees of freedom (relative variance 1); with K = 2 N / nperseg - 1 Hann segments at 50 %
    overlap the variance falls by about K / 1.9 (Welch 1967, Hann at 50 %), and the m lines of a
    band average with Hann's neighbour correlation to about m / 1.5 independent ones."""
    k = 2 * n_total // nperseg - 1
    m = max(int(np.sum(band)), 1)
    return 4.0 / np.sqrt((k / 1.9) * (m / 1.5))


def octave_checks(n, measured, expected, nperseg, n_total, lo=0.05, hi=5.0):
    edge = lo
    while edge < hi:
        band = (n >= edge) & (n < min(2 * edge, hi))
        ratio = measured[band].mean() / expected[band].mean()
        tol = welch_band_tolerance(n, band, nperseg, n_total)
        assert abs(ratio - 1) < tol, (edge, ratio, tol)
        edge *= 2


def one_period(road, key):
    """The whole period of a seeded road: (x, z) with N points."""
    grid = profile_grid(road)
    x, z = rj.iso8608_profile(road, length=grid.n_points * grid.dx * 0.5, key=key)
    return np.asarray(x[: grid.n_points]), np.asarray(z[: grid.n_points]), grid


def cell_power(road, k, dn):
    """Reference A_k^2 / 2: the PSD integrated over line k's cell within the band (scipy quad)."""
    lo = max((k - 0.5) * dn, float(road.n_min))
    hi = min((k + 0.5) * dn, float(road.n_max))
    if hi <= lo:
        return 0.0
    g = lambda n: float(road.gd_n0) * (n / 0.1) ** -float(road.waviness)  # noqa: E731
    return scipy.integrate.quad(g, lo, hi, epsabs=0, epsrel=1e-13)[0]


@pytest.mark.parametrize("road_class", ["A", "C", "E"])
def test_iso8608_welch_psd_matches_class_in_octave_bands(road_class):
    road = rj.iso8608_road(road_class, tracks="isotropic", track_width=1.5)
    x, z, grid = one_period(road, jax.random.key(7))
    n, psd = scipy.signal.welch(z, fs=1 / grid.dx, nperseg=2**14, axis=0)  # one-sided
    expected = np.asarray(rj.iso8608_psd(road, n))
    for track in (0, 1):
        octave_checks(n, psd[:, track], expected, 2**14, grid.n_points)


def test_line_amplitudes_are_exact_and_variance_is_the_psd_integral():
    road = rj.ISO8608Road(gd_n0=64e-6, waviness=2.5, n_min=0.05, n_max=2.0, tracks="coherent")
    x, z, grid = one_period(road, jax.random.key(1))
    assert grid.dx == pytest.approx(1 / 16)  # 8 points per shortest wave
    dn = 1.0 / (grid.n_points * grid.dx)
    spec = np.fft.rfft(z, axis=0) * 2 / grid.n_points  # A_k e^{i phi_k}
    lines = np.flatnonzero((np.arange(spec.shape[0]) + 0.5) * dn > 0.05)
    lines = lines[(lines - 0.5) * dn < 2.0]
    reference = np.array([np.sqrt(2 * cell_power(road, k, dn)) for k in lines[::97]])
    for track in (0, 1):  # every 97th line against quad; all lines against the library's own
        np.testing.assert_allclose(np.abs(spec[lines[::97], track]), reference, rtol=1e-9)
    np.testing.assert_allclose(
        np.abs(spec[:, 1]), np.asarray(rj.line_amplitudes(road, grid)), rtol=1e-9, atol=1e-15
    )
    # Variance over the period = the PSD integral over the band, exactly (up to round-off),
    # on both tracks: the right track has the left's amplitudes, so it cannot scatter.
    integral = scipy.integrate.quad(lambda n: 64e-6 * (n / 0.1) ** -2.5, 0.05, 2.0)[0]
    np.testing.assert_allclose(np.mean(z**2, axis=0), integral, rtol=1e-9)
    # Nothing outside the band.
    n = np.arange(spec.shape[0]) * dn
    assert np.abs(spec[n > 2.0 + dn]).max() < 1e-12 * np.abs(spec).max()


def test_short_roads_keep_the_lowest_line():
    """Issue 13: 100 m of road used to drop the 0.01 cycles/m line (-35 % variance). The road is
    now one long profile, so its first 100 m are part of a realisation with every line."""
    road = rj.iso8608_road("C")
    integral = 256e-6 * 0.1**2 * (1 / 0.01 - 1 / 10)  # int G0 (n/n0)^-2 over 0.01-10
    variances = []
    for seed in range(8):
        x, z, _ = one_period(road, jax.random.key(seed))
        variances.append(np.mean(z[:, 0] ** 2))
    np.testing.assert_allclose(variances, integral, rtol=1e-9)


@pytest.mark.parametrize("tracks", ["identical", "independent", "coherent", "isotropic"])
def test_cross_spectrum_on_every_line_is_gamma_times_psd(tracks):
    road = rj.iso8608_road("C", tracks=tracks, n_coherence=0.3, track_width=1.6)
    x, z, grid = one_period(road, jax.random.key(11))
    spec = np.fft.rfft(z, axis=0)
    n = np.arange(spec.shape[0]) / (grid.n_points * grid.dx)
    left, right = spec[:, 0], spec[:, 1]
    if tracks == "identical":
        gamma = np.ones_like(n)
    elif tracks == "independent":
        gamma = np.zeros_like(n)
    elif tracks == "coherent":
        gamma = np.exp(-n / 0.3)
    else:
        a = 2 * np.pi * n * 1.6
        with np.errstate(invalid="ignore"):
            gamma = np.where(a > 0, a * scipy.special.k1(a), 1.0)  # Dodds & Robson, w = 2
    live = np.abs(left) > 1e-6 * np.abs(left).max()
    np.testing.assert_allclose(np.abs(right[live]), np.abs(left[live]), rtol=1e-9)
    coherency = np.real(left * np.conj(right))[live] / np.abs(left[live]) ** 2
    np.testing.assert_allclose(coherency, gamma[live], atol=1e-9)
    if tracks == "identical":
        np.testing.assert_array_equal(z[:, 0], z[:, 1])
    # Welch estimates: the real cross-spectrum / PSD follows gamma band by band.
    fn, cross = scipy.signal.csd(z[:, 0], z[:, 1], fs=1 / grid.dx, nperseg=2**13)
    _, auto = scipy.signal.welch(z[:, 0], fs=1 / grid.dx, nperseg=2**13)
    g = np.interp(fn, n, gamma)
    for edge in (0.05, 0.1, 0.2, 0.4, 0.8):
        band = (fn >= edge) & (fn < 2 * edge)
        measured = np.real(cross[band]).sum() / auto[band].sum()
        target = (g[band] * auto[band]).sum() / auto[band].sum()
        assert measured == pytest.approx(target, abs=0.05), (edge, measured, target)


def test_same_key_same_road_at_any_duration_step_speed_and_wheelbase():
    road = rj.iso8608_road("C", tracks="isotropic", track_width=1.5)
    key = jax.random.key(3)
    wb = float(CAR.wheelbase)

    def heights(speed, dt, duration, vehicle=CAR):
        t = np.arange(int(round(duration / dt)) + 1) * dt
        u = np.asarray(rj.wheel_inputs(road, vehicle, speed=speed, t=t, key=key))
        return speed * t, u  # rear axle position; the front axle is a wheelbase ahead

    x1, u1 = heights(20.0, 0.001, 10.0)
    x2, u2 = heights(20.0, 0.0005, 20.0)  # finer and longer
    x3, u3 = heights(10.0, 0.002, 20.0)  # slower, same positions
    np.testing.assert_allclose(x2[::2][: len(x1)], x1, atol=1e-12)
    np.testing.assert_allclose(u2[::2][: len(u1)], u1, atol=1e-12)
    np.testing.assert_allclose(x3, x1, atol=1e-12)
    np.testing.assert_allclose(u3, u1, atol=1e-12)
    # Another wheelbase: the rear wheels see the same road, the front wheels the same road
    # a different distance ahead.
    long_car = CAR.replace(l_front=float(CAR.l_front) + 0.4)
    _, u4 = heights(20.0, 0.001, 10.0, long_car)
    np.testing.assert_allclose(u4[:, 2:], u1[:, 2:], atol=1e-12)
    shift = int(round(0.4 / (20.0 * 0.001)))
    np.testing.assert_allclose(u4[:-shift, :2], u1[shift:, :2], atol=1e-12)
    # And iso8608_profile is the same road: the rear left wheel reads its left track.
    x, z = rj.iso8608_profile(road, length=300.0, key=key)
    np.testing.assert_allclose(
        np.interp(x1, np.asarray(x), np.asarray(z[:, 0])), u1[:, 3], atol=1e-12
    )
    np.testing.assert_allclose(
        np.interp(x1 + wb, np.asarray(x), np.asarray(z[:, 1])), u1[:, 1], atol=1e-12
    )


def test_simulated_runs_share_the_road():
    """simulate: a longer run with a finer step starts with the same wheel inputs."""
    road = rj.iso8608_road("D", tracks="isotropic", track_width=1.5)
    a = rj.simulate(CAR, road, speed=15.0, duration=2.0, dt=0.002, key=jax.random.key(5))
    b = rj.simulate(CAR, road, speed=15.0, duration=4.0, dt=0.001, key=jax.random.key(5))
    np.testing.assert_allclose(np.asarray(b.road)[::2][:1001], np.asarray(a.road), atol=1e-12)


def test_same_key_same_road_other_key_other_road():
    road = rj.iso8608_road("C")
    _, a = rj.iso8608_profile(road, length=200.0, key=jax.random.key(0))
    _, b = rj.iso8608_profile(road, length=200.0, key=jax.random.key(0))
    _, c = rj.iso8608_profile(road, length=200.0, key=jax.random.key(1))
    np.testing.assert_array_equal(a, b)
    assert np.corrcoef(np.asarray(a[:, 0]), np.asarray(c[:, 0]))[0, 1] < 0.5


@pytest.mark.parametrize("waviness", [1.0, 1.5, 2.0, 2.5, 3.0])
def test_isotropic_coherence_is_dodds_and_robson(waviness):
    n = np.geomspace(1e-4, 30.0, 300)
    got = np.asarray(rj.isotropic_coherence(n, 1.5, waviness))
    a, nu = 2 * np.pi * n * 1.5, waviness / 2
    reference = 2 ** (1 - nu) / scipy.special.gamma(nu) * a**nu * scipy.special.kv(nu, a)
    if waviness == 2.0:
        np.testing.assert_allclose(reference, a * scipy.special.k1(a), rtol=1e-12)
    np.testing.assert_allclose(got, reference, atol=1e-13)
    # Far below any road band (a from 1e-6 to 1e-3), the documented 3e-9.
    a_tiny = np.geomspace(1e-6, 1e-3, 50)
    np.testing.assert_allclose(
        np.asarray(rj.isotropic_coherence(a_tiny / (2 * np.pi * 1.5), 1.5, waviness)),
        2 ** (1 - nu) / scipy.special.gamma(nu) * a_tiny**nu * scipy.special.kv(nu, a_tiny),
        atol=3e-9,
    )
    assert float(rj.isotropic_coherence(0.0, 1.5, waviness)) == 1.0
    # Differentiable in the track width: d/dB [a K1(a)] = -a^2 K0(a) / B for w = 2, and
    # d2/dB2 = (a / B)^2 (a K1(a) - K0(a)) (the derivative rule differentiated again).
    if waviness == 2.0:
        grad = jax.grad(lambda b: rj.isotropic_coherence(0.3, b, 2.0))(1.5)
        a = 2 * np.pi * 0.3 * 1.5
        assert float(grad) == pytest.approx(-(a**2) * scipy.special.k0(a) / 1.5, rel=1e-10)
        curvature = jax.grad(jax.grad(lambda b: rj.isotropic_coherence(0.3, b, 2.0)))(1.5)
        reference = (a / 1.5) ** 2 * (a * scipy.special.k1(a) - scipy.special.k0(a))
        assert float(curvature) == pytest.approx(reference, rel=1e-10)


@pytest.mark.parametrize("waviness", [1.0, 2.0])
def test_isotropic_coherence_derivative_in_the_waviness(waviness):
    # d gamma / dw = (1/2) dg/dnu, g = 2^(1-nu)/Gamma(nu) a^nu K_nu(a), in closed form where
    # dK_nu/dnu is (DLMF 10.38.6-7): nu = 1/2, sqrt(pi / 2a) E1(2a) e^a, so
    # dg/dnu = e^-a (ln 2a + gamma_E) + e^a E1(2a); nu = 1, K0(a) / a, so
    # dg/dnu = a K1(a) (ln(a / 2) + gamma_E) + K0(a).
    n = np.geomspace(1e-4, 30.0, 60)
    a = 2 * np.pi * n * 1.5
    got = np.asarray(
        jax.vmap(jax.grad(lambda w, x: rj.isotropic_coherence(x, 1.5, w)))(
            np.full_like(n, waviness), n
        )
    )
    euler = np.euler_gamma
    if waviness == 1.0:
        dg = np.exp(-a) * (np.log(2 * a) + euler) + np.exp(a) * scipy.special.exp1(2 * a)
    else:
        dg = a * scipy.special.k1(a) * (np.log(a / 2) + euler) + scipy.special.k0(a)
    np.testing.assert_allclose(got, dg / 2, atol=1e-13)


def test_isotropic_stationary_response_against_a_dense_integral():
    """ride_jax's quadrature with isotropic tracks at the vehicle's track width against a dense
    trapezoid of |a|^2 + |b|^2 + 2 gamma Re(a b*) with gamma from scipy's K1."""
    speed = 20.0
    road = rj.iso8608_road("C", tracks="isotropic")
    width = float(np.sum(np.asarray(CAR.half_track))) / 2
    got = rj.stationary_rms(CAR, road, speed=speed, channels=("bounce", "roll", "susp_defl_1"))
    f = np.geomspace(0.01 * speed, 10 * speed, 20001)
    h = np.asarray(
        rj.track_response(
            CAR, f, speed=speed, channels=("bounce", "roll", "susp_defl_1"), tracks="independent"
        )
    )
    a_, b_ = h[..., 0], h[..., 1]
    arg = 2 * np.pi * (f / speed) * width
    gamma = (arg * scipy.special.k1(arg))[:, None]
    g = (256e-6 * (f / speed / 0.1) ** -2 / speed)[:, None]
    psd = g * (np.abs(a_) ** 2 + np.abs(b_) ** 2 + 2 * gamma * np.real(a_ * np.conj(b_)))
    reference = np.sqrt(np.trapezoid(psd, f, axis=0))
    np.testing.assert_allclose(np.asarray(got), reference, rtol=5e-3)
    fixed = rj.iso8608_road("C", tracks="isotropic", track_width=width)
    np.testing.assert_allclose(
        np.asarray(rj.stationary_rms(CAR, fixed, speed=speed, channels=("roll",))),
        np.asarray(got)[1:2],
        rtol=1e-12,
    )


def test_isotropic_needs_a_track_width_in_the_time_domain():
    road = rj.iso8608_road("C", tracks="isotropic")
    with pytest.raises(ValueError, match="track_width is required"):
        rj.simulate(CAR, road, speed=10.0, duration=1.0, dt=0.01, key=jax.random.key(0))
    t = np.linspace(0, 1, 11)  # wheel_inputs takes the vehicle's
    u = rj.wheel_inputs(road, CAR, speed=10.0, t=t, key=jax.random.key(0))
    bound = rj.for_vehicle(road, CAR)
    assert float(bound.track_width) == pytest.approx(float(np.sum(CAR.half_track)) / 2)
    v = rj.wheel_inputs(bound, CAR, speed=10.0, t=t, key=jax.random.key(0))
    np.testing.assert_array_equal(u, v)
    with pytest.raises(ValueError, match="track_width must be > 0"):
        rj.iso8608_road("C", tracks="isotropic", track_width=-1.0)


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


@pytest.mark.parametrize(
    "road",
    [
        rj.iso8608_road("D", tracks="coherent"),
        rj.SineRoad(),
        rj.EventRoad(height=0.05),
        rj.profile_road(np.linspace(0.0, 10.0, 11), np.linspace(0.0, 0.01, 11)),
    ],
    ids=lambda r: type(r).__name__,
)
def test_a_road_argument_can_be_lowered_ahead_of_time(road):
    # Lowering (jax.jit(...).lower, jax.export) rebuilds the argument tree with placeholders and
    # abstract values: the road's own checks must let them pass (they raised TypeError).
    leaves = jax.tree.leaves(road)
    total = lambda r: sum(jax.numpy.sum(x) for x in jax.tree.leaves(r))  # noqa: E731
    lowered = jax.jit(total).lower(road)
    assert type(lowered.in_avals[0][0]) is type(road)
    assert float(lowered.compile()(road)) == pytest.approx(sum(float(np.sum(x)) for x in leaves))


@pytest.mark.parametrize("command", ["comfort", "simulate", "sweep"])
def test_cli_defaults_to_isotropic_tracks(command, capsys):
    from ride_jax._app.cli import build_parser

    parser = build_parser()
    extra = ["--n", "2"] if command == "sweep" else []
    assert parser.parse_args([command, *extra]).tracks == "isotropic"
    assert parser.parse_args([command, *extra, "--tracks", "identical"]).tracks == "identical"
    with pytest.raises(SystemExit):
        parser.parse_args([command, "--help"])
    assert "default isotropic" in " ".join(capsys.readouterr().out.split())


# -- a road kind of the user's own ------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TwoToneRoad(rj.Road):
    """Two sines under the front wheels from t = 0, the same delayed by wheelbase / speed under
    the rear ones (flat before), left and right identical: a road kind ride_jax does not have."""

    a1: float = 1e-3
    f1: float = 1.3
    a2: float = 4e-4
    f2: float = 4.1

    def tones(self, s):
        return self.a1 * jnp.sin(2 * jnp.pi * self.f1 * s) + self.a2 * jnp.sin(
            2 * jnp.pi * self.f2 * s
        )

    def corner_heights(self, wheelbase, speed, t):
        delay = wheelbase / speed
        front, rear = self.tones(t), jnp.where(t >= delay, self.tones(t - delay), 0.0)
        return front, front, rear, rear

    @property
    def paired(self) -> bool:
        return True


def test_a_road_kind_defined_here_drives_simulate():
    """The steady state of the linear model on two tones is the sum of each tone through the
    frequency response: y(t) = sum_j a_j Im[G(f_j) e^(i w_j t)], G = H_1 + H_2 + (H_3 + H_4)
    e^(-i w_j L / v) (rj.frequency_response, complex, per wheel). The car's dampers are raised
    (every mode's damping ratio >= 0.099, time constants < 0.7 s) so that the start transient
    has decayed to e^-12 by t = 8 s; what is left is the first-order hold between samples,
    (w dt)^2 / 12 = 5.5e-5 of the 4.1 Hz tone at dt = 1 ms: tolerance 1.5e-4 of the peak."""
    road, speed, dt, duration = TwoToneRoad(), 15.0, 0.001, 10.0
    car = CAR.replace(c_susp=3000.0, c_seat=600.0)
    assert np.min(np.asarray(rj.modes(car).damping_ratio)) > 0.09
    channels = ("bounce", "pitch", "seat_acc")
    resp = rj.simulate(car, road, speed=speed, duration=duration, dt=dt, channels=channels)
    t = np.asarray(resp.t)
    delay = float(car.wheelbase) / speed
    late = t >= 8.0
    h = np.asarray(rj.frequency_response(car, np.array([road.f1, road.f2]), channels=channels))
    for i, c in enumerate(channels):
        ref = np.zeros_like(t)
        for j, (a, f) in enumerate(((road.a1, road.f1), (road.a2, road.f2))):
            w = 2 * np.pi * f
            g = h[j, i, 0] + h[j, i, 1] + (h[j, i, 2] + h[j, i, 3]) * np.exp(-1j * w * delay)
            ref += a * np.imag(g * np.exp(1j * w * t))
        y = np.asarray(resp.channels[c])
        np.testing.assert_allclose(y[late], ref[late], atol=1.5e-4 * np.abs(ref).max())
    # The r.m.s. accumulated in the scan (dense steps, modal blocks on one input per axle:
    # Road.paired) is the history's.
    for method in ("dense", "modal"):
        m = rj.simulate_metrics(
            car, road, speed=speed, duration=duration, dt=dt, channels=channels, t_start=8.0,
            method=method,
        )  # fmt: skip
        for c in channels:
            rms = np.sqrt(np.mean(np.asarray(resp.channels[c])[late] ** 2))
            np.testing.assert_allclose(float(m.rms[c]), rms, rtol=1e-9)
    # The wheel inputs are the road's own closed form, the rear one wheelbase / speed later.
    ts = np.linspace(0.0, 1.0, 101)
    u = np.asarray(rj.wheel_inputs(road, CAR, speed=speed, t=ts))
    np.testing.assert_allclose(u[:, 0], np.asarray(road.tones(ts)), atol=1e-15)
    np.testing.assert_allclose(
        u[:, 3], np.where(ts >= delay, np.asarray(road.tones(ts - delay)), 0.0), atol=1e-15
    )
    # Heights and rates for a simulator stepping in Python (mujoco_simulate): by default the
    # road's own heights and their forward-mode derivative, here against the closed form.
    motion = road.wheel_motion(float(car.wheelbase), speed)
    for t_now in (0.05, 0.4, 2.0):
        u_now, rate = motion(t_now)
        w1, w2 = 2 * np.pi * road.f1, 2 * np.pi * road.f2
        front = road.a1 * w1 * np.cos(w1 * t_now) + road.a2 * w2 * np.cos(w2 * t_now)
        np.testing.assert_allclose(u_now[:2], float(road.tones(t_now)), rtol=1e-13)
        np.testing.assert_allclose(rate[:2], front, rtol=1e-12)
        sine = rj.SineRoad(amplitude=0.002, frequency_hz=1.7)  # its closed form, the default's
        closed = sine.wheel_motion(float(car.wheelbase), speed)(t_now)
        generic = rj.Road.wheel_motion(sine, float(car.wheelbase), speed)(t_now)
        np.testing.assert_allclose(closed, generic, rtol=1e-12, atol=1e-17)
    # Not stationary, no SPEC: the frequency domain and a problem file say so.
    with pytest.raises(ValueError, match="needs an ISO8608Road"):
        rj.stationary_rms(CAR, road, speed=speed, channels=("seat_acc",))
    with pytest.raises(ValueError, match="cannot hold this TwoToneRoad"):
        rj.Condition(road=road, speed=speed).to_dict()
    assert rj.Condition(road=road, speed=speed).label == "TwoToneRoad 54 km/h"


@pytest.mark.parametrize(
    "road",
    [
        rj.SineRoad(amplitude=0.002, frequency_hz=1.5),
        rj.SineRoad(rear="in_phase"),
        rj.EventRoad(height=0.04, length=0.3, kind="pothole"),
        rj.EventRoad(height=0.02, length=0.0, kind="step"),
        rj.iso8608_road("E"),
    ],
)
def test_each_road_kinds_spec_builds_it_again(road):
    spec = road.spec()
    again, seed = rj.parse_road_spec(spec)
    assert (again, seed) == (road, 0)
    assert rj.Condition(road=road).to_dict()["road"] == spec
    # Off what a SPEC can say (an event 2 m ahead, a waviness of 2.5): no SPEC.
    off = {rj.EventRoad: {"position": 2.0}, rj.ISO8608Road: {"waviness": 2.5}}.get(type(road))
    if off is not None:
        assert dataclasses.replace(road, **off).spec() is None
