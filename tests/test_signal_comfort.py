"""ISO 2631-1 evaluation of recorded seat accelerations (issue 40 item 1): the library function
and ``ride-jax comfort --signal`` against an independent scipy implementation of Annex A, and
the refusals of a bad record."""

import json

import numpy as np
import pytest
import scipy.signal

import ride_jax as rj
from ride_jax._app.cli import main

# ISO 2631-1 (1997) Table A.2 (band limiting f1, f2; a-v transition f3, f4, Q4; upward step
# f5, Q5, f6, Q6), Hz; Q1 = Q2 = 1/sqrt(2). None: that filter is absent (f = infinity).
TABLE_A2 = {
    "Wk": (0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "Wd": (0.4, 100.0, 2.0, 2.0, 0.63, None, None, None, None),
}
Q1 = 1 / np.sqrt(2)


def annex_a_filter(name):
    """(b, a) of the analog weighting H(s) = Hh Hl Ht Hs built from Table A.2 (eqs. A.1-A.4)."""
    f1, f2, f3, f4, q4, f5, q5, f6, q6 = TABLE_A2[name]
    w1, w2, w3, w4 = (2 * np.pi * f for f in (f1, f2, f3, f4))
    parts = [
        ([1.0, 0.0, 0.0], [1.0, w1 / Q1, w1**2]),  # high-pass: s^2 / (s^2 + w1 s / Q1 + w1^2)
        ([w2**2], [1.0, w2 / Q1, w2**2]),  # low-pass
        # acceleration-velocity transition: (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)
        ([w4**2 / w3, w4**2], [1.0, w4 / q4, w4**2]),
    ]
    if f5 is not None:
        w5, w6 = 2 * np.pi * f5, 2 * np.pi * f6
        # upward step: (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2)
        parts.append(([1.0, w5 / q5, w5**2], [1.0, w6 / q6, w6**2]))
    b, a = np.array([1.0]), np.array([1.0])
    for pb, pa in parts:
        b, a = np.polymul(b, pb), np.polymul(a, pa)
    return b, a


def reference_weighting(signal, fs, name):
    """The analog filter discretised with scipy.signal.bilinear (fs >= 1 kHz: the warping at
    80 Hz is 2 %, below 20 Hz 0.1 %) and run from rest with lfilter."""
    b, a = annex_a_filter(name)
    bz, az = scipy.signal.bilinear(b, a, fs)
    return scipy.signal.lfilter(bz, az, signal)


def synthetic_record(fs=1000.0, seconds=60.0, seed=1):
    """Three axes of band-limited random vibration with a few shocks (crest factors 4-8)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fs)) / fs
    sos = scipy.signal.butter(4, [0.5, 40.0], btype="band", fs=fs, output="sos")
    axes = {}
    for axis, scale in (("x", 0.25), ("y", 0.2), ("z", 0.6)):
        a = scipy.signal.sosfilt(sos, rng.standard_normal(t.size)) * scale / 0.2
        for t0 in rng.uniform(5, seconds - 5, 3):  # shocks: 4 Hz half-sines
            a += 3 * scale * np.where(abs(t - t0) < 0.125, np.cos(4 * np.pi * (t - t0)), 0.0)
        axes[axis] = a
    return t, axes


def test_annex_a_reference_has_the_published_gains():
    """The test's own filters against the standards' tabulated gains (ISO 2631-1 Table 3: Wk
    0.482 at 1 Hz and 1.036 at 8 Hz; ISO 8041: Wd 0.1261 at 100 / (2 pi) Hz), so the reference
    is the standard's and not ride_jax's."""
    for name, f, gain in (("Wk", 1.0, 0.482), ("Wk", 8.0, 1.036),
                          ("Wd", 100 / (2 * np.pi), 0.1261)):  # fmt: skip
        _, h = scipy.signal.freqs(*annex_a_filter(name), worN=[2 * np.pi * f])
        assert abs(h[0]) == pytest.approx(gain, abs=6e-4)


def test_signal_comfort_matches_an_independent_annex_a_implementation():
    fs = 1000.0
    t, axes = synthetic_record(fs)
    report = rj.signal_comfort(t, **axes)
    seat = report["seat"]
    weightings = {"x": "Wd", "y": "Wd", "z": "Wk"}
    aw_ref = {}
    for axis, a in axes.items():
        w = reference_weighting(a, fs, weightings[axis])
        aw_ref[axis] = np.sqrt(np.mean(w**2))  # eq. 1
        vdv_ref = np.sum(w**4 / fs) ** 0.25  # eq. 3
        win = int(fs)  # eq. 2, tau = 1 s, linear
        mtvv_ref = np.sqrt(np.max(np.convolve(w**2, np.ones(win) / win, mode="valid")))
        got = seat if axis == "z" else seat[axis]
        assert seat[f"aw_{axis}"] == pytest.approx(aw_ref[axis], rel=0.01)
        assert got["aw"] == pytest.approx(aw_ref[axis], rel=0.01)
        assert got["vdv"] == pytest.approx(vdv_ref, rel=0.02)
        assert got["mtvv"] == pytest.approx(mtvv_ref, rel=0.02)
        assert got["crest_factor"] == pytest.approx(np.max(np.abs(w)) / aw_ref[axis], rel=0.03)
        assert report["exposure"]["vdv_axes"][axis] == pytest.approx(
            {"x": 1.4, "y": 1.4, "z": 1.0}[axis] * vdv_ref * (8 * 3600 / 60.0) ** 0.25, rel=0.02
        )
    total = np.sqrt(sum(v**2 for v in aw_ref.values()))  # clause 6.5, k = 1 (comfort)
    assert seat["total_value"] == pytest.approx(total, rel=0.01)
    assert seat["total_value_band"] == rj.comfort_band(seat["total_value"]).main
    # A(8): the highest k a_w sqrt(T / 8 h) with k = 1.4, 1.4, 1 (health), at T = 8 h
    a8 = max(k * aw_ref[a] for a, k in (("x", 1.4), ("y", 1.4), ("z", 1.0)))
    assert report["exposure"]["a8"] == pytest.approx(a8, rel=0.01)
    assert report["duration_s"] == pytest.approx(60.0)
    assert report["axes"] == ["x", "y", "z"]


def test_one_axis_and_the_library_pipeline():
    """z alone: its metrics are comfort_metrics of the Wk-weighted signal (the one pipeline),
    the total value is its a_w, the missing axes are None."""
    t, axes = synthetic_record(512.0, 20.0, seed=2)
    report = rj.signal_comfort(t, z=axes["z"])
    seat = report["seat"]
    m = rj.comfort_metrics(rj.weight_signal(axes["z"], 1 / 512.0, "Wk"), 1 / 512.0, weighting=None)
    assert seat["aw"] == pytest.approx(float(m.aw), rel=1e-12)
    assert seat["vdv"] == pytest.approx(float(m.vdv), rel=1e-12)
    assert seat["total_value"] == pytest.approx(seat["aw"], rel=1e-12)
    assert seat["aw_x"] is None and seat["aw_y"] is None and "x" not in seat
    assert report["exposure"]["msdv"] is not None
    assert "several minutes" in report["exposure"]["msdv_note"]


def write_csv(path, t, axes, header=None):
    cols = [t, *axes.values()]
    header = header or ",".join(["t", *axes])
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="")


def test_cli_signal_json_equals_the_library_and_writes_the_plot(tmp_path, capsys):
    t, axes = synthetic_record(500.0, 30.0, seed=3)
    path = tmp_path / "seat.csv"
    write_csv(path, t, axes)
    png = tmp_path / "seat.png"
    code = main(["comfort", "--signal", str(path), "--json", "--plot", str(png),
                 "--exposure-h", "4"])  # fmt: skip
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    ref = rj.signal_comfort(t, **axes, exposure_h=4.0)
    assert out["method"] == "signal" and out["signal"] == str(path)
    for key in ("aw", "vdv", "mtvv", "crest_factor", "total_value", "aw_x", "aw_y"):
        assert out["seat"][key] == pytest.approx(ref["seat"][key], rel=1e-9)
    assert out["seat"]["x"]["vdv"] == pytest.approx(ref["seat"]["x"]["vdv"], rel=1e-9)
    e = out["exposure"]
    assert e["exposure_h"] == 4.0
    for key in ("a8", "vdv", "msdv", "health_aw"):
        assert e[key] == pytest.approx(ref["exposure"][key], rel=1e-9)
    assert set(e["mtvv_exponential"]) == {"x", "y", "z"}
    assert png.stat().st_size > 10_000
    # NPZ with z only, and the text report
    npz = tmp_path / "seat.npz"
    np.savez(npz, t=t, z=axes["z"])
    assert main(["comfort", "--signal", str(npz)]) == 0
    text = capsys.readouterr().out
    assert "z (Wk) a_w" in text and "A(8)" in text and "x (Wd)" not in text


def _record(tmp_path, kind):
    t = np.arange(0, 10, 0.002)
    z = np.sin(2 * np.pi * 3 * t)
    header = "t,z"
    if kind == "unequal":
        t = t + 0.0002 * np.sin(np.arange(t.size))  # steps vary by up to 20 %
    elif kind == "gap":
        t, z = np.delete(t, range(1000, 1010)), np.delete(z, range(1000, 1010))
    elif kind == "nan":
        z = z.copy()
        z[1234] = np.nan
    elif kind == "no_t":
        header = "time,z"
    elif kind == "short":
        t, z = t[:1000], z[:1000]  # 2 s
    elif kind == "nyquist":
        t = np.arange(0, 10, 0.01)  # 100 Hz: Nyquist 50 Hz
        z = np.sin(2 * np.pi * 3 * t)
    path = tmp_path / f"{kind}.csv"
    np.savetxt(path, np.column_stack([t, z]), delimiter=",", header=header, comments="")
    return path


@pytest.mark.parametrize(
    ("kind", "needle"),
    [
        ("unequal", "column t is unequally spaced"),
        ("gap", "column t has a gap"),
        ("nan", "column z has a NaN"),
        ("no_t", "no column t"),
        ("short", "column t spans 2 s"),
        ("nyquist", "Nyquist frequency 50 Hz is below 80 Hz"),
    ],
)
def test_cli_refuses_a_bad_record_in_one_line(tmp_path, capsys, kind, needle):
    path = _record(tmp_path, kind)
    code = main(["comfort", "--signal", str(path), "--json"])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and str(path) in err, err
    assert len(err.strip().splitlines()) == 1


def test_library_refusals_name_the_column():
    t = np.arange(0, 5, 0.002)
    with pytest.raises(ValueError, match="at least one of the columns"):
        rj.signal_comfort(t)
    with pytest.raises(ValueError, match="signal: column y has a NaN"):
        rj.signal_comfort(t, y=np.where(t > 1, np.nan, 0.0))
    with pytest.raises(ValueError, match="column t must increase"):
        rj.signal_comfort(t[::-1], z=np.zeros_like(t))
