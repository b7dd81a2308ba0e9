"""International Roughness Index: the ASTM E1926 golden car against independent references."""

import numpy as np
import pytest
import scipy.signal

import ride_jax as rj

K1, K2, C, MU, V = 653.0, 63.3, 6.0, 0.15, 80 / 3.6


def relative_gain(omega):
    """|zs - zu| / |road| of the golden car, from its equations of motion (per unit sprung mass):
    zs'' = -K2 (zs - zu) - C (zs' - zu'), MU zu'' = K2 (zs - zu) + C (zs' - zu') - K1 (zu - y)."""
    s = 1j * omega
    m = np.array(
        [[s * s + C * s + K2, -(C * s + K2)], [-(C * s + K2), MU * s * s + C * s + K2 + K1]]
    )
    zs, zu = np.linalg.solve(m, [0.0, K1])
    return abs(zs - zu)


@pytest.mark.parametrize("wavelength", [1.0, 2.5, 10.0, 20.0])
def test_sine_iri_is_slope_amplitude_times_rectified_gain(wavelength):
    """For y = a sin(2 pi x / L) the suspension rate is a sine, so IRI = (2 / pi) * slope
    amplitude * |H_rel(2 pi v / L)| * the 250 mm moving average's gain sinc(0.25 / L)."""
    dx, a = 0.05, 0.002
    x = np.arange(0.0, 2000.0, dx)
    y = a * np.sin(2 * np.pi * x / wavelength)
    expected = (
        1000 * (2 / np.pi) * (2 * np.pi * a / wavelength)
        * np.sinc(0.25 / wavelength) * relative_gain(2 * np.pi * V / wavelength)
    )  # fmt: skip
    # 1 %: the start transient (11 m initial slope, decaying over ~20 m) on 2 km of road.
    assert rj.iri(x, y) == pytest.approx(expected, rel=0.01)


def test_state_transition_equals_a_continuous_simulation():
    """scipy's lsim of the golden car's height equations on the 250 mm moving average (linear
    between samples, as the standard's slope input implies), started as the standard starts."""
    rng = np.random.default_rng(2)
    dx = 0.25 / 4
    x = np.arange(0, 300.0, dx)
    z = np.cumsum(rng.standard_normal((x.size, 2)), axis=0) * 2e-4
    got = rj.iri(x, z)
    k = 4
    a = np.array(
        [[0, 1, 0, 0], [-K2, -C, K2, C], [0, 0, 0, 1], [K2 / MU, C / MU, -(K1 + K2) / MU, -C / MU]]
    )
    b = np.array([[0], [0], [0], [K1 / MU]])
    system = scipy.signal.StateSpace(a, b, np.array([[0, 1, 0, -1]]), np.zeros((1, 1)))
    i11 = int(round(11.0 / dx))
    for track in (0, 1):
        smooth = np.convolve(z[:, track], np.ones(k) / k, mode="valid")
        slope0 = (z[i11, track] - z[0, track]) / 11.0
        t = np.arange(smooth.size) * dx / V
        x0 = [smooth[0], V * slope0, smooth[0], V * slope0]
        _, rate, _ = scipy.signal.lsim(system, smooth, t, X0=x0)
        reference = 1000 * np.mean(np.abs(rate[1:])) / V
        assert got[track] == pytest.approx(reference, rel=1e-6)


def test_iri_errors_and_scale():
    x = np.arange(0, 100, 0.25)
    assert rj.iri(x, np.zeros_like(x)) == 0.0
    assert rj.iri(x, 0.01 * x) == pytest.approx(0.0, abs=1e-9)  # a constant grade: no roughness
    with pytest.raises(ValueError, match="strictly increasing"):  # unequal spacing: issue 40
        rj.iri(x[::-1], x)
    with pytest.raises(ValueError, match="needs >= 11.25 m"):
        rj.iri(x[:20], x[:20])
    with pytest.raises(ValueError, match="NaN"):
        rj.iri(x, np.full_like(x, np.nan))


def test_iri_of_a_random_iso8608_road_matches_the_gaussian_formula():
    """For a Gaussian road the mean rectified relative slope is sqrt(2 / pi) times its r.m.s.,
    sigma^2 = int G_d(n) (2 pi n)^2 sinc^2(0.25 n) |H_rel(2 pi n v)|^2 dn (a dense trapezoid with
    the transfer function of relative_gain). 2 %: the sampling scatter of 3.3 km of a
    near-Gaussian sum of cosines (0.14 % for this seed, class C and D alike)."""
    import jax

    road = rj.iso8608_road("C")
    x, z = rj.iso8608_profile(road, length=1000.0, key=jax.random.key(4))
    x, z = np.asarray(x)[::2], np.asarray(z)[::2, 0]  # dx = 0.025 m
    n = np.geomspace(0.01, 10.0, 20001)
    gain = np.array([relative_gain(2 * np.pi * f * V) for f in n])
    psd = 256e-6 * (n / 0.1) ** -2 * (2 * np.pi * n) ** 2 * np.sinc(0.25 * n) ** 2 * gain**2
    expected = 1000 * np.sqrt(2 / np.pi) * np.sqrt(np.trapezoid(psd, n))
    assert rj.iri(x, z) == pytest.approx(expected, rel=0.02)


# --- IRI by segment and irregular sampling (issue 40 item 2) ------------------------------------


def astm_e1926_rectified_slope(dx, heights):
    """ASTM E1926's recursion written from the standard: the 250 mm moving average of the slope
    between points, the state transition ST = expm(A dx / v) and PR = A^-1 (ST - I) B of the
    golden car (K1, K2, C, MU, 80 km/h typed above), states started at the average slope over
    the first 11 m, one rectified slope |Z1 - Z3| per step. Returns (steps, tracks)."""
    import scipy.linalg

    a = np.array(
        [[0, 1, 0, 0], [-K2, -C, K2, C], [0, 0, 0, 1], [K2 / MU, C / MU, -(K1 + K2) / MU, -C / MU]]
    )
    b = np.array([0.0, 0.0, 0.0, K1 / MU])
    st = scipy.linalg.expm(a * dx / V)
    pr = np.linalg.inv(a) @ (st - np.eye(4)) @ b
    k = max(1, round(0.25 / dx))
    out = []
    for y in heights.T:
        point_slope = np.diff(y) / dx
        smooth = np.convolve(point_slope, np.ones(k) / k, mode="valid")
        i11 = round(11.0 / dx)
        z = np.array([(y[i11] - y[0]) / 11.0, 0.0, (y[i11] - y[0]) / 11.0, 0.0])
        rs = []
        for u in smooth:
            z = st @ z + pr * u
            rs.append(abs(z[0] - z[2]))
        out.append(rs)
    return np.array(out).T


def measured_like_profile(length=600.0, dx=0.25):
    """A profilometer-like run: an ISO 8608 class C road (two tracks, 0.25 m sampling) with a
    joint, a patch and a slow grade, as a measured profile has."""
    import jax

    road = rj.iso8608_road("C", tracks="independent")
    x, z = rj.iso8608_profile(road, length=length, key=jax.random.key(7))
    x, z = np.asarray(x), np.asarray(z)
    step = max(1, round(dx / float(x[1] - x[0])))
    x, z = x[::step] - x[0], z[::step].copy()
    x, z = x[x <= length], z[x <= length]  # the generator returns a whole period
    z += 0.004 * np.exp(-(((x - 150.0) / 0.4) ** 2))[:, None]  # a joint
    z[(x > 320) & (x < 326)] -= 0.006  # a patch
    z += 0.02 * (x / length)[:, None]  # grade
    return x, z


@pytest.mark.parametrize("segment", [20.0, 100.0])
def test_iri_segments_match_astm_e1926_with_state_carried(segment):
    x, z = measured_like_profile()
    dx = float(x[1] - x[0])
    rs = astm_e1926_rectified_slope(dx, z)
    rows = rj.iri_segments(x, z, segment)
    index = np.floor(np.arange(rs.shape[0]) * dx / segment + 1e-9).astype(int)
    assert len(rows) == index.max() + 1
    for j, row in enumerate(rows):
        expected = 1000 * rs[index == j].mean(axis=0)
        assert row["start_m"] == pytest.approx(j * segment)
        np.testing.assert_allclose(row["iri_m_per_km"], expected, rtol=5e-3)
        np.testing.assert_allclose(row["iri_m_per_km"], expected, rtol=1e-9)  # in fact exact
    assert rows[-1]["end_m"] == pytest.approx(x[-1] - 0.25 + dx)
    # The length-weighted mean of the segments is the whole profile's IRI.
    w = np.array([r["end_m"] - r["start_m"] for r in rows])
    whole = np.array([r["iri_m_per_km"] for r in rows]).T @ w / w.sum()
    np.testing.assert_allclose(whole, rj.iri(x, z), rtol=1e-9)
    # A car restarted per segment is a different (wrong) answer on short segments.
    if segment == 20.0:
        restarted = [rj.iri(x[(x >= r["start_m"]) & (x <= r["end_m"] + 0.25)],
                            z[(x >= r["start_m"]) & (x <= r["end_m"] + 0.25)])
                     for r in rows[:-1]]  # fmt: skip
        change = np.abs(np.array(restarted) / [r["iri_m_per_km"] for r in rows[:-1]] - 1)
        assert change.max() > 0.02


def test_one_track_gives_one_value_per_segment():
    x, z = measured_like_profile(length=200.0)
    rows = rj.iri_segments(x, z[:, 0], 50.0)
    assert all(isinstance(r["iri_m_per_km"], float) for r in rows)
    both = rj.iri_segments(x, z, 50.0)
    assert [r["iri_m_per_km"] for r in rows] == pytest.approx(
        [r["iri_m_per_km"][0] for r in both], rel=1e-12
    )
    with pytest.raises(ValueError, match="segment_m"):
        rj.iri_segments(x, z, 0.0)


def test_irregular_profile_is_the_exact_piecewise_linear_answer():
    """Measured points at random spacings (mean 0.2 m): the exact piecewise-linear IRI against a
    dense (5 mm) uniform resampling of the same piecewise-linear profile through the standard."""
    rng = np.random.default_rng(3)
    x = np.sort(np.concatenate([[0.0, 400.0], rng.uniform(0.0, 400.0, 1999)]))
    z = np.cumsum(rng.standard_normal((x.size, 2)), axis=0) * 4e-4
    dense = np.arange(0.0, 400.0 + 1e-9, 0.005)
    zd = np.stack([np.interp(dense, x, c) for c in z.T], axis=-1)
    rs = astm_e1926_rectified_slope(0.005, zd)
    reference = 1000 * rs.mean(axis=0)
    np.testing.assert_allclose(rj.iri(x, z), reference, rtol=0.01)
    np.testing.assert_allclose(rj.iri(x, z), reference, rtol=2e-3)
    rows = rj.iri_segments(x, z, 100.0)
    index = np.floor(np.arange(rs.shape[0]) * 0.005 / 100.0 + 1e-9).astype(int)
    for j, row in enumerate(rows):
        np.testing.assert_allclose(
            row["iri_m_per_km"], 1000 * rs[index == j].mean(axis=0), rtol=0.01
        )


def test_cli_road_segments_json_csv_and_plot(tmp_path, capsys):
    """``road --segment-m``: iri_segments equal to the library on the command's profile, the
    --out table equal to the JSON, the figure written; one height column gives one track."""
    import json

    from ride_jax._app.cli import main

    x, z = measured_like_profile(length=300.0)
    path = tmp_path / "run.csv"
    np.savetxt(path, np.column_stack([x, z]), delimiter=",", header="x,z_left,z_right",
               comments="")  # fmt: skip
    table, png = tmp_path / "segments.csv", tmp_path / "road.png"
    argv = ["road", "--profile", str(path), "--segment-m", "100", "--json"]
    assert main([*argv, "--out", str(table), "--plot", str(png)]) == 0
    data = json.loads(capsys.readouterr().out)
    xs, zs = rj.resample_profile(x, z, data["dx_m"])
    expected = rj.iri_segments(xs, rj.condition_profile(xs, zs), 100.0)
    assert [r["start_m"] for r in data["iri_segments"]] == [0.0, 100.0, 200.0]
    for got, ref in zip(data["iri_segments"], expected, strict=True):
        np.testing.assert_allclose(got["iri_m_per_km"], ref["iri_m_per_km"], rtol=1e-12)
    assert data["iri_tracks"] == ["left", "right"] and data["iri_sampling"] == "equally spaced"
    rows = np.loadtxt(table, delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 2:], [r["iri_m_per_km"] for r in expected], rtol=1e-15)
    assert png.stat().st_size > 10_000
    # One height column, irregular points: one track, the exact piecewise-linear IRI.
    rng = np.random.default_rng(5)
    keep = np.sort(rng.choice(x.size, x.size // 2, replace=False))
    keep[0], keep[-1] = 0, x.size - 1
    one = tmp_path / "one.csv"
    np.savetxt(one, np.column_stack([x[keep], z[keep, 0]]), delimiter=",", header="x,z",
               comments="")  # fmt: skip
    assert main(["road", "--profile", str(one), "--segment-m", "100", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["iri_tracks"] == ["left"] and data["iri_sampling"].startswith("irregular")
    ref = rj.iri_segments(x[keep], rj.condition_profile(x[keep], z[keep, 0]), 100.0)
    assert [r["iri_m_per_km"][0] for r in data["iri_segments"]] == pytest.approx(
        [r["iri_m_per_km"] for r in ref], rel=1e-12
    )
    assert main(["road", "--profile", str(one), "--out", str(table)]) == 2
    assert "give --segment-m" in capsys.readouterr().err
