"""Vehicle parameters: construction, validation, replace, files, batching."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ride_jax as rj


def test_paper_values_from_tables_1_and_2():
    v = rj.paper_vehicle()
    assert float(v.m_sprung) == 1513.0
    assert float(v.I_roll) == 637.26 and float(v.I_pitch) == 2443.26
    np.testing.assert_array_equal(v.k_susp, [15000.0] * 4)
    np.testing.assert_array_equal(v.half_track, [0.5] * 4)
    assert float(v.wheelbase) == pytest.approx(1.2218 + 1.2886, rel=1e-15)
    assert float(v.k_arb_front) == 0.0 and np.all(np.asarray(v.c_tyre) == 0.0)


def test_scalar_sets_all_corners_and_replace_copies():
    v = rj.paper_vehicle()
    w = v.replace(k_susp=20000.0, c_susp=[1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(w.k_susp, [20000.0] * 4)
    np.testing.assert_array_equal(w.c_susp, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(v.k_susp, [15000.0] * 4)  # original untouched


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("m_sprung", 0.0, "m_sprung must be > 0 kg"),
        ("m_head", -1.0, "m_head must be > 0 kg"),
        ("I_pitch", -3.0, "I_pitch must be > 0"),
        ("k_tyre", [1.0, 2.0, -3.0, 4.0], "k_tyre must be > 0 N/m"),
        ("k_seat", 0.0, "k_seat must be > 0 N/m"),
        ("c_susp", -5.0, "c_susp must be >= 0 N s/m"),
        ("c_head", float("nan"), "c_head must be >= 0"),
        ("k_body", float("inf"), "k_body must be > 0 N/m and finite"),
        ("x_seat", float("nan"), "x_seat must be finite"),
        ("k_susp", [1.0, 2.0], "give 1 or 4 values"),
    ],
)
def test_invalid_values_are_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        rj.paper_vehicle().replace(**{field: value})


def test_unknown_field_is_refused():
    with pytest.raises(ValueError, match="unknown vehicle field 'k_spring'"):
        rj.paper_vehicle().replace(k_spring=1.0)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_file_round_trip(tmp_path, suffix):
    v = rj.paper_vehicle().replace(k_susp=[1e4, 2e4, 3e4, 4e4], c_seat=123.456, y_seat=-0.1)
    path = tmp_path / f"car{suffix}"
    rj.save_vehicle(v, path)
    assert rj.load_vehicle(path) == v


def test_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("k_susp = = 3\n")
    with pytest.raises(ValueError, match="does not parse"):
        rj.load_vehicle(bad)
    unknown = tmp_path / "unknown.json"
    unknown.write_text(json.dumps({"k_susp": 1.0, "wings": 2}))
    with pytest.raises(ValueError, match="unknown vehicle field 'wings'"):
        rj.load_vehicle(unknown)
    three = tmp_path / "three.json"
    three.write_text(json.dumps({"k_susp": [1.0, 2.0, 3.0]}))
    with pytest.raises(ValueError, match="k_susp .* takes 1 or 4 values, got 3"):
        rj.load_vehicle(three)
    negative = tmp_path / "neg.toml"
    negative.write_text("m_seat = -2.0\n")
    with pytest.raises(ValueError, match="m_seat must be > 0 kg"):
        rj.load_vehicle(negative)
    with pytest.raises(ValueError, match="cannot be read"):
        rj.load_vehicle(tmp_path / "missing.toml")


def test_partial_file_takes_paper_defaults(tmp_path):
    path = tmp_path / "partial.toml"
    path.write_text("k_seat = 20000.0\n")
    assert rj.load_vehicle(path) == rj.paper_vehicle().replace(k_seat=20000.0)


def test_stacked_vehicles_are_a_batch():
    vs = [rj.paper_vehicle().replace(k_susp=1e4 + i) for i in range(3)]
    batch = jax.tree.map(lambda *x: jnp.stack(x), *vs)
    assert isinstance(batch, rj.Vehicle)
    assert batch.batch_shape == (3,)
    assert batch.k_susp.shape == (3, 4)
    np.testing.assert_array_equal(batch.k_susp[:, 0], [1e4, 1e4 + 1, 1e4 + 2])
