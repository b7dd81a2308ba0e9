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


# --- one PyTree mechanism and the nonlinear parts (issue 38 item 4) -------------------------------

TABLE_V = [-1.0, 0.0, 0.5, 1.0]
TABLE_F = [-900.0, 0.0, 400.0, 1500.0]


def test_flat_keys_read_and_give_the_parts():
    from ride_jax._vehicle.suspension import BumpStops, DamperTable, SemiActiveControl

    v = rj.paper_vehicle().replace(
        bump_stop_gap=[0.02, 0.02, 0.03, 0.03], bump_stop_k=2e5, tyre_lift_off=True
    )
    assert isinstance(v.bump_stops, BumpStops) and v.rebound_stops is None
    np.testing.assert_array_equal(v.bump_stops.gap, [0.02, 0.02, 0.03, 0.03])
    np.testing.assert_array_equal(v.bump_stop_k, [2e5] * 4)  # a scalar sets all four corners
    assert v.rebound_stop_gap is None and v.semi_active is None and v.c_sky is None
    # A part given whole is the vehicle its flat keys give.
    whole = rj.Vehicle(bump_stops=BumpStops(gap=[0.02, 0.02, 0.03, 0.03], k=2e5))
    assert whole == rj.Vehicle(bump_stop_gap=[0.02, 0.02, 0.03, 0.03], bump_stop_k=2e5)
    table = rj.Vehicle(damper_front=DamperTable(TABLE_V, TABLE_F))
    np.testing.assert_array_equal(table.damper_front_force, TABLE_F)
    assert table.damper_rear_velocity is None
    semi = rj.Vehicle(semi_active="skyhook", c_sky=1500.0, c_min=100.0, c_max=3000.0)
    assert isinstance(semi.semi_active_control, SemiActiveControl)
    assert semi.semi_active_control.law == "skyhook" and semi.c_ground is None
    # Flat keys change one value of a part; None removes it.
    w = v.replace(bump_stop_gap=0.05)
    np.testing.assert_array_equal(w.bump_stops.gap, [0.05] * 4)
    np.testing.assert_array_equal(w.bump_stops.k, [2e5] * 4)
    assert v.replace(bump_stops=None) == rj.paper_vehicle().replace(tyre_lift_off=True)
    assert v.replace(bump_stop_gap=None, bump_stop_k=None).bump_stops is None
    # A part given by hand is checked as its flat keys are.
    with pytest.raises(ValueError, match="bump_stop_k must be >= 0 N/m"):
        rj.Vehicle(bump_stops=BumpStops(gap=0.02, k=-1.0))
    with pytest.raises(ValueError, match="damper_front_velocity must be strictly increasing"):
        rj.Vehicle(damper_front=DamperTable([0.0, 0.0, 1.0, 2.0], [0.0, 0.0, 1.0, 2.0]))
    with pytest.raises(ValueError, match="bump_stops must be a BumpStops or None"):
        rj.Vehicle(bump_stops=(0.02, 2e5))


def test_leaves_are_the_flat_fields_in_order_and_configuration_is_static():
    from ride_jax._vehicle.vehicle import leaf_names

    v = rj.paper_vehicle().replace(
        bump_stop_gap=0.02,
        bump_stop_k=2e5,
        rebound_stop_gap=0.04,
        rebound_stop_k=1e5,
        semi_active="hybrid",
        c_sky=2000.0,
        c_ground=500.0,
        c_min=100.0,
        c_max=4000.0,
        tyre_lift_off=True,
    )
    order = [*rj.FIELD_NAMES, "bump_stop_gap", "bump_stop_k", "rebound_stop_gap"]
    order += ["rebound_stop_k", "c_sky", "c_ground", "c_min", "c_max"]
    assert leaf_names(v) == order
    for name, leaf in zip(order, jax.tree.leaves(v), strict=True):
        assert leaf is getattr(v, name)
    # Static: the law and the lift-off flag are in the tree structure, not the leaves.
    other = v.replace(semi_active="skyhook", c_ground=None)
    assert jax.tree.structure(other) != jax.tree.structure(v)
    assert jax.tree.structure(v.replace(tyre_lift_off=False)) != jax.tree.structure(v)
    assert len(jax.tree.leaves(rj.paper_vehicle())) == len(rj.FIELD_NAMES)


def test_jax_rebuilds_pass_unchecked_and_gradients_are_vehicles():
    v = rj.paper_vehicle().replace(bump_stop_gap=0.02, bump_stop_k=2e5)

    # Closed form: d/dk_susp of -sum(k_susp * bump_stop_k) is -bump_stop_k (negative: a
    # constructor would refuse it as a stiffness, a gradient must pass).
    def f(w):
        return -jnp.sum(w.k_susp * w.bump_stop_k) + 3.0 * w.m_sprung

    g = jax.grad(f)(v)
    assert isinstance(g, rj.Vehicle)
    np.testing.assert_array_equal(g.k_susp, [-2e5] * 4)
    np.testing.assert_array_equal(g.bump_stop_k, [-15000.0] * 4)
    assert float(g.m_sprung) == 3.0 and float(jnp.sum(g.c_susp)) == 0.0

    # A nonlinear function: closed form gap / (2 sqrt(m)) and a central difference (step
    # sqrt(eps) x scale) agree with the gradient a Vehicle carries.
    def f2(w):
        return jnp.sqrt(w.m_sprung) * jnp.sum(w.bump_stop_gap)

    g2 = float(jax.grad(f2)(v).m_sprung)
    assert g2 == pytest.approx(0.08 / (2 * np.sqrt(1513.0)), rel=1e-14)
    h = np.sqrt(np.finfo(float).eps) * 1513.0
    fd = (f2(v.replace(m_sprung=1513.0 + h)) - f2(v.replace(m_sprung=1513.0 - h))) / (2 * h)
    assert float(fd) == pytest.approx(g2, rel=1e-6)
    # Other rebuilds: zeros, JAX's placeholders, the ints of a tree.map.
    zeros = jax.tree.map(jnp.zeros_like, v)
    assert float(jnp.sum(zeros.k_susp)) == 0.0 and zeros.bump_stops.gap.shape == (4,)
    assert jax.tree.map(jnp.ndim, v).k_susp == 1
    assert type(jax.tree.map(lambda x: object(), v).bump_stop_gap) is object


def test_vmap_and_replace_with_traced_values():
    ks = jnp.array([1e4, 2e4, 3e4])

    def build(k):
        return rj.paper_vehicle().replace(k_susp=k, bump_stop_gap=k * 1e-6, bump_stop_k=1e5)

    batch = jax.vmap(build)(ks)
    assert batch.batch_shape == (3,) and batch.k_susp.shape == (3, 4)
    np.testing.assert_array_equal(batch.bump_stop_gap[:, 2], [0.01, 0.02, 0.03])
    for i, k in enumerate([1e4, 2e4, 3e4]):  # against a Python loop
        one = build(k)
        np.testing.assert_array_equal(batch.bump_stop_gap[i], one.bump_stop_gap)
        np.testing.assert_array_equal(batch.k_susp[i], one.k_susp)


def test_dataclasses_replace_checks_what_a_person_gives():
    import dataclasses

    v = rj.paper_vehicle().replace(bump_stop_gap=0.02, bump_stop_k=2e5)
    w = dataclasses.replace(v, k_susp=2e4, bump_stop_gap=0.03)
    np.testing.assert_array_equal(w.k_susp, [2e4] * 4)
    np.testing.assert_array_equal(w.bump_stop_gap, [0.03] * 4)
    assert w == v.replace(k_susp=2e4, bump_stop_gap=0.03)
    with pytest.raises(ValueError, match="k_susp must be > 0 N/m"):
        dataclasses.replace(v, k_susp=-5.0)
    with pytest.raises(ValueError, match="bump_stop_gap must be >= 0 m"):
        dataclasses.replace(v, bump_stop_gap=-0.01)
    with pytest.raises(TypeError, match="k_spring"):
        rj.Vehicle(k_spring=1.0)


def test_toml_file_text(tmp_path):
    v = rj.paper_vehicle().replace(
        bump_stop_gap=[0.02, 0.02, 0.03, 0.03], bump_stop_k=2e5, tyre_lift_off=True
    )
    path = tmp_path / "car.toml"
    rj.save_vehicle(v, path)
    lines = path.read_text().splitlines()
    assert lines[0] == (
        "# ride_jax vehicle (SI units). Corners: front left, front right, rear right, rear left."
    )
    assert lines[1] == "m_sprung = 1513.0  # kg; sprung mass (body) M_s"
    assert "k_susp = [15000.0, 15000.0, 15000.0, 15000.0]  # N/m; " in lines[5]
    expected_tail = [
        "bump_stop_gap = [0.02, 0.02, 0.03, 0.03]  # m; suspension compression from static "
        "equilibrium to bump-stop contact",
        "bump_stop_k = [200000.0, 200000.0, 200000.0, 200000.0]  # N/m; bump-stop stiffness "
        "beyond its gap",
        "tyre_lift_off = true  # ; true: the tyre cannot pull (total tyre load >= 0)",
    ]
    assert lines[-3:] == expected_tail
    assert len(lines) == 1 + len(rj.FIELD_NAMES) + 3
    assert rj.load_vehicle(path) == v


def test_parts_given_whole_simulate_as_their_flat_keys_and_stops_push_k_times_overlap():
    """The public parts (rj.BumpStops, rj.ReboundStops, issue 38 item 4): a vehicle composed of
    them simulates as the flat-key spelling does (the reference), and a bump stop's simulated
    force at every sample is the closed form k (x - gap) for compression x beyond gap, else 0."""
    gap, k = [0.01, 0.01, 0.015, 0.015], [1.0e5, 1.0e5, 2.0e5, 2.0e5]
    flat = rj.paper_vehicle().replace(
        bump_stop_gap=gap, bump_stop_k=k, rebound_stop_gap=0.03, rebound_stop_k=5.0e4
    )
    whole = rj.paper_vehicle().replace(
        bump_stops=rj.BumpStops(gap=gap, k=k), rebound_stops=rj.ReboundStops(gap=0.03, k=5.0e4)
    )
    road = rj.EventRoad(height=0.08, length=0.5, position=0.5)
    channels = (
        "seat_acc",
        *(f"susp_defl_{i}" for i in range(1, 5)),
        *(f"bump_stop_force_{i}" for i in range(1, 5)),
    )
    run = dict(speed=10.0, duration=1.5, dt=0.001, channels=channels)
    ref = rj.simulate(flat, road, **run)
    got = rj.simulate(whole, road, **run)
    for c in channels:
        np.testing.assert_array_equal(np.asarray(got[c]), np.asarray(ref[c]), err_msg=c)
    for i in range(4):
        x = -np.asarray(ref[f"susp_defl_{i + 1}"])  # compression from static equilibrium, m
        force = np.asarray(ref[f"bump_stop_force_{i + 1}"])
        assert np.max(x) > gap[i] + 0.005  # the bump engages every corner's stop
        expected = np.where(x > gap[i], k[i] * (x - gap[i]), 0.0)
        np.testing.assert_allclose(force, expected, rtol=1e-9, atol=1e-6 * k[i] * 1e-3)
