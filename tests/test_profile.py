"""Measured profiles: resampling, conditioning, Welch spatial PSD, ISO 8608 class, CLI."""

import json

import jax
import numpy as np
import pytest

import ride_jax as rj
from ride_jax._app.cli import main


def test_welch_psd_of_a_sine_on_a_line():
    """A sine on bin k0 of an N-sample segment, through the periodic Hann window, has three
    lines: X[k0] = a N / 4, X[k0 +- 1] = a N / 8 (the window's Fourier coefficients 1/2 and
    -1/4). With sum(w^2) = 3 N / 8, the one-sided density 2 |X|^2 / (fs sum(w^2)) is
    a^2 N / (3 fs) at k0 and a^2 N / (12 fs) beside it, 0 elsewhere, and integrates to a^2 / 2.
    Each segment's mean is removed, so a constant offset (per track) leaves no trace."""
    dx, nper, k0 = 0.1, 512, 40
    fs = 1.0 / dx
    x = np.arange(9 * nper // 2) * dx
    amplitude = np.array([0.003, 0.001])
    z = amplitude * np.sin(2 * np.pi * k0 * x[:, None] / (nper * dx) + 0.3) + [0.5, -0.2]
    n, psd = rj.profile_psd(x, z, segment_length=nper * dx)
    np.testing.assert_allclose(n, np.arange(nper // 2 + 1) / (nper * dx), rtol=1e-15)
    expected = np.zeros_like(psd)
    expected[k0] = amplitude**2 * nper / (3 * fs)
    expected[[k0 - 1, k0 + 1]] = amplitude**2 * nper / (12 * fs)
    np.testing.assert_allclose(psd, expected, rtol=1e-10, atol=1e-12 * expected.max())
    np.testing.assert_allclose(psd.sum(axis=0) * (n[1] - n[0]), amplitude**2 / 2, rtol=1e-10)


def test_resample_and_condition():
    x = np.sort(np.random.default_rng(1).uniform(0, 100, 3000))
    z = 0.002 * np.sin(2 * np.pi * x / 5.0) + 0.01 + 0.003 * x
    xn, zn = rj.resample_profile(x, z, 0.05)
    np.testing.assert_allclose(zn, np.interp(xn, x, z), atol=1e-15)
    assert xn[1] - xn[0] == pytest.approx(0.05) and xn[-1] <= x[-1]
    # Detrending removes the least-squares line exactly: a pure line becomes zero.
    line = 0.01 + 0.003 * xn
    np.testing.assert_allclose(rj.condition_profile(xn, line), 0.0, atol=1e-14)
    # The zero-phase Butterworth high-pass: |H|^2 = 1 / (1 + (n_c / n)^4) for order 2, so a sine
    # at the cut-off wavelength keeps half its amplitude, in phase; much shorter waves pass.
    xs = np.arange(8192) * 0.05  # 409.6 m: the test sines are periodic on it
    for wavelength, gain in ((51.2, 0.5), (3.2, 1 / (1 + (3.2 / 51.2) ** 4))):
        sine = np.sin(2 * np.pi * xs / wavelength)
        out = rj.condition_profile(xs, sine, detrend=False, highpass_wavelength=51.2)
        np.testing.assert_allclose(out, gain * sine, atol=1e-12)
    with pytest.raises(ValueError, match="highpass_wavelength must be > 2 dx"):
        rj.condition_profile(xs, xs, highpass_wavelength=0.01)


def full_period(road, seed):
    x, z = rj.iso8608_profile(road, length=1000.0, key=jax.random.key(seed))
    return np.asarray(x), np.asarray(z)


@pytest.mark.parametrize("road_class", ["A", "B", "C", "D", "E"])
def test_class_of_generated_iso8608_profiles(road_class):
    """Tolerances: the 3277 m profile gives Welch octave means within about +-10 % (see
    test_roads' estimator tolerance), so G_d(n0) within a factor 1.25 (a class spans 4x, +-2x
    about its centre) and w within 0.1."""
    road = rj.iso8608_road(road_class, tracks="isotropic", track_width=1.5)
    x, z = full_period(road, seed=ord(road_class))
    fit = rj.road_class(x, z)
    assert fit["class"] == [road_class, road_class]
    for track in (0, 1):
        assert fit["gd_n0_w2"][track] / rj.ISO8608_CLASSES[road_class] == pytest.approx(1, abs=0.25)
        assert fit["waviness"][track] == pytest.approx(2.0, abs=0.1)


@pytest.mark.parametrize("waviness", [1.5, 2.5, 3.0])
def test_waviness_is_recovered(waviness):
    road = rj.ISO8608Road(gd_n0=rj.ISO8608_CLASSES["C"], waviness=waviness)
    x, z = full_period(road, seed=3)
    fit = rj.road_class(x, z[:, 0])
    assert fit["waviness"] == pytest.approx(waviness, abs=0.1)
    assert fit["gd_n0"] / rj.ISO8608_CLASSES["C"] == pytest.approx(1, abs=0.25)


def test_cli_road_json_plot_and_iri(tmp_path, capsys):
    road = rj.iso8608_road("D", tracks="independent")
    x, z = rj.iso8608_profile(road, length=600.0, key=jax.random.key(9))
    x, z = np.asarray(x)[:48001], np.asarray(z)[:48001]  # 600 m
    path = tmp_path / "profile.csv"
    np.savetxt(path, np.column_stack([x, z]), delimiter=",", header="x,z_left,z_right",
               comments="")  # fmt: skip
    png = tmp_path / "psd.png"
    code = main(["road", "--profile", str(path), "--json", "--iri", "--plot", str(png)])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["class"] == ["D", "D"]
    assert png.stat().st_size > 1000
    xs, zs = rj.resample_profile(x, z, data["dx_m"])
    expected = rj.iri(xs, rj.condition_profile(xs, zs))
    np.testing.assert_allclose(data["iri_m_per_km"], expected, rtol=1e-9)
    assert 2.0 < min(data["iri_m_per_km"])  # class D at ISO 8608 is a poor road
    code = main(["road", "--profile", str(path)])
    assert code == 0 and "class D" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--profile", "missing.csv"], "cannot be read"),
        (["--plot", "x.svg"], "must end in .png"),
        (["--highpass-m", "0.001"], "--highpass-m must be > 2 x --dx = 0.1 m, got 0.001"),
    ],
)
def test_cli_road_errors(tmp_path, capsys, argv, needle):
    path = tmp_path / "p.csv"
    x = np.arange(4000) * 0.05
    np.savetxt(path, np.column_stack([x, 0.001 * np.sin(x)]), delimiter=",")
    code = main(["road", "--profile", str(path), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1
