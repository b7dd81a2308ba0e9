"""The design problem: design vector <-> vehicle, validation, files."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ride_jax as rj
from ride_jax._design.problem import (
    DesignProblem,
    DesignVariable,
    Scenario,
    load_problem,
    mode_frequency,
    problem_with,
    save_problem,
    standard_problem,
)


def test_standard_problem_matches_the_issue():
    p = standard_problem()
    assert p.variable_names == ("k_susp", "c_susp", "k_seat", "c_seat")
    np.testing.assert_array_equal(p.lower, [10_000, 200, 10_000, 50])
    np.testing.assert_array_equal(p.upper, [60_000, 6000, 100_000, 2000])
    (s,) = p.scenarios
    assert s.gd_n0 == 256e-6 and s.waviness == 2.0 and (s.n_min, s.n_max) == (0.01, 10.0)
    assert s.speed == pytest.approx(80 / 3.6) and s.tracks == "identical"
    assert p.max_susp_defl_rms == 0.020 and p.max_tyre_load_ratio == pytest.approx(1 / 3)
    assert p.vehicle == rj.paper_vehicle()
    assert len(p.constraint_names) == 8
    # The paper's design is the base design (c_susp and c_seat sit on the lower bounds).
    np.testing.assert_array_equal(p.initial_design(), [15000, 200, 13000, 50])


def test_design_vector_round_trip_and_front_rear():
    p = DesignProblem(
        variables=(
            DesignVariable("k_susp", 1e4, 6e4, corners="front"),
            DesignVariable("k_susp", 1e4, 6e4, corners="rear"),
            DesignVariable("c_seat", 50, 2000),
        )
    )
    assert p.variable_names == ("k_susp_front", "k_susp_rear", "c_seat")
    v = p.vehicle_from_design(jnp.array([20_000.0, 30_000.0, 400.0]))
    np.testing.assert_array_equal(v.k_susp, [20_000, 20_000, 30_000, 30_000])
    assert float(v.c_seat) == 400.0
    assert float(v.m_sprung) == 1513.0  # untouched fields keep the base vehicle's value
    np.testing.assert_allclose(p.design_from_vehicle(v), [20_000, 30_000, 400])
    # vmap over designs equals a loop.
    xs = jnp.array([[2e4, 3e4, 100.0], [4e4, 1.5e4, 900.0]])
    batch = jax.vmap(p.vehicle_from_design)(xs)
    for i in range(2):
        np.testing.assert_array_equal(batch.k_susp[i], p.vehicle_from_design(xs[i]).k_susp)
    np.testing.assert_allclose(jax.vmap(p.design_from_vehicle)(batch), xs)


def test_problem_file_round_trip(tmp_path):
    p = standard_problem().replace(
        scenarios=(Scenario.from_class("C", 80.0), Scenario.from_class("B", 110.0, weight=2.0)),
        frequency_band_hz=(0.5, 4.0),
        max_tyre_load_ratio=None,
        vehicle=rj.paper_vehicle().replace(k_arb_front=1000.0),
    )
    for suffix in (".toml", ".json"):
        path = tmp_path / f"problem{suffix}"
        save_problem(p, path)
        q = load_problem(path)
        assert q == p
        assert hash(q) == hash(p)
        assert q.max_tyre_load_ratio is None and q.frequency_band_hz == (0.5, 4.0)
        assert q.constraint_names == p.constraint_names
        assert "@class B 110 km/h" in q.constraint_names[-2]


def test_known_scenario_metrics_are_used_as_given():
    p = rj.standard_problem()
    v = p.vehicle
    given = rj.ride_metrics(v, rj.iso8608_road("D"), speed=10.0)  # not the scenario's own
    (m,) = p.scenario_metrics(v, known={0: given})
    assert m is given
    with pytest.raises(ValueError, match="frequency domain only"):
        p.replace(domain="time").scenario_metrics(v, known={0: given})


def test_fingerprint_only_where_the_data_determines_the_programs():
    """The key of a traced program kept on disk: a frequency-domain DesignProblem's dict; None
    for a time-domain problem (road files) and for a subclass (its own methods, its parent's
    dict: two subclasses of test_optimise shared a program when it was their dict)."""
    p = standard_problem()
    assert p.fingerprint() == p.to_dict()
    assert p.replace(domain="time").fingerprint() is None

    class Mine(rj.DesignProblem):
        pass

    mine = Mine(**{f.name: getattr(p, f.name) for f in dataclasses.fields(p)})
    assert mine.to_dict() == p.to_dict() and mine.fingerprint() is None


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(name="k_susp", lower=6e4, upper=1e4), "lower < upper"),
        (dict(name="k_susp", lower=1e4, upper=1e4), "lower < upper"),
        (dict(name="k_spring", lower=1, upper=2), "not a vehicle field"),
        (dict(name="k_susp", lower=-1.0, upper=2.0), "k_susp must be > 0"),
        (dict(name="k_seat", lower=1, upper=2, corners="front"), "per-corner field"),
        (dict(name="k_susp", lower=1, upper=2, corners="middle"), "corners"),
        (dict(name="x_seat", lower=-0.1, upper=0.2, scale="log"), "needs lower > 0"),
        (dict(name="k_susp", lower=float("nan"), upper=2.0), "finite"),
    ],
)
def test_bad_design_variable(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DesignVariable(**kwargs)


def test_bad_problem():
    var = DesignVariable("k_susp", 1e4, 6e4)
    with pytest.raises(ValueError, match="at least one design variable"):
        DesignProblem(variables=())
    with pytest.raises(ValueError, match="appears twice"):
        DesignProblem(variables=(var, var))
    with pytest.raises(ValueError, match="both for all corners and per axle"):
        DesignProblem(variables=(var, DesignVariable("k_susp", 1e4, 6e4, corners="rear")))
    with pytest.raises(ValueError, match="objective must be one of"):
        DesignProblem(variables=(var,), objective_kind="speed")
    with pytest.raises(ValueError, match="max_susp_defl_rms must be > 0"):
        DesignProblem(variables=(var,), max_susp_defl_rms=-0.02)
    with pytest.raises(ValueError, match="low < high"):
        DesignProblem(variables=(var,), frequency_band_hz=(4.0, 0.5))
    with pytest.raises(ValueError, match="scenario speed_kmh must be > 0"):
        Scenario(speed_kmh=0.0)
    with pytest.raises(ValueError, match=r"k_susp must be in \[10000, 60000\]"):
        standard_problem().check_design([5000, 300, 2e4, 100])


def test_bad_problem_file(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[[variables]]\nname = "k_spring"\nlower = 1.0\nupper = 2.0\n')
    with pytest.raises(ValueError, match="not a vehicle field.*p.toml"):
        load_problem(path)
    path.write_text('objectiv = "comfort"\n')
    with pytest.raises(ValueError, match="unknown problem key 'objectiv'"):
        load_problem(path)
    with pytest.raises(ValueError, match="cannot be read"):
        load_problem(tmp_path / "missing.toml")


def test_problem_with_cli_options():
    p = problem_with(standard_problem(), vary=["k_susp_front", "k_susp_rear", "k_tyre"])
    assert p.variable_names == ("k_susp_front", "k_susp_rear", "k_tyre")
    assert p.variables[0].lower == 10_000 and p.variables[2].lower == 75_000
    q = problem_with(standard_problem(), road_class="D", speed_kmh=50.0)
    assert q.scenarios[0].gd_n0 == 1024e-6 and q.scenarios[0].speed_kmh == 50.0
    with pytest.raises(ValueError, match="not a vehicle field"):
        problem_with(standard_problem(), vary=["k_spring"])


def test_mode_frequency_matches_modes():
    v = rj.paper_vehicle().replace(k_seat=30_000.0)
    m = rj.modes(v)
    for label in ("seat", "body", "bounce"):
        expected = float(m.frequency_hz[m.labels.index(label)])
        assert float(mode_frequency(v, label)) == pytest.approx(expected, rel=1e-12)


def test_problem_is_a_frozen_dataclass():
    p = standard_problem()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.target_aw = 1.0


# -- the design vocabulary ------------------------------------------------------------------------


def test_one_parameter_spelling_everywhere(tmp_path):
    from ride_jax._design.space import from_design, to_design, unit_to_value

    expected = rj.Parameter("k_susp_front", 8000.0, 60000.0, "log")
    assert rj.parse_parameter("k_susp_front=8000:60000:log") == expected
    assert rj.parse_range("k_susp_front=8000:60000:log") == expected
    assert rj.ParameterRange("k_susp_front", 8000, 60000, "log") == expected
    assert DesignVariable("k_susp", 8000, 60000, corners="front") == expected
    assert isinstance(expected, rj.ParameterRange) and isinstance(expected, DesignVariable)
    assert (expected.field, expected.corners, expected.corner_index) == ("k_susp", "front", (0, 1))
    assert rj.Parameter("k_susp_3", 1.0, 2.0).corner_index == (2,)
    # The same spelling in a problem file, and the historical name + corners tables load too.
    path = tmp_path / "p.toml"
    path.write_text(
        '[[variables]]\nname = "k_susp_front"\nlower = 8000.0\nupper = 60000.0\n'
        '[[variables]]\nname = "k_susp"\ncorners = "rear"\nlower = 8000.0\nupper = 60000.0\n'
        '[[scenarios]]\nroad = "iso8608:D"\nspeed_kmh = 50.0\n'
        "[[scenarios]]\ngd_n0 = 0.000256\nspeed_kmh = 80.0\nweight = 3.0\n"
    )
    p = load_problem(path)
    assert p.variables[0] == expected and p.variable_names == ("k_susp_front", "k_susp_rear")
    assert p.scenarios[0] == rj.Condition.from_spec("iso8608:D", 50.0)
    assert p.scenarios[1].label == "class C 80 km/h" and p.scenarios[1].weight == 3.0
    # One condition type: Drive, Scenario and Condition are the same thing.
    c = rj.Condition.from_spec("iso8608:C", 80.0)
    assert rj.Drive.from_spec("iso8608:C", 80.0) == c == Scenario.from_class("C", 80.0)
    assert isinstance(c, Scenario) and rj.Drive is rj.Condition
    assert c.speed == pytest.approx(80 / 3.6) and c.gd_n0 == 256e-6
    # The bounded transform: closed form and round trip.
    lo, hi = np.array([10.0, -1.0]), np.array([1000.0, 3.0])
    log = np.array([True, False])
    np.testing.assert_allclose(unit_to_value(0.5, lo, hi, log), [100.0, 1.0], rtol=1e-14)
    x = np.array([37.0, 2.2])
    np.testing.assert_allclose(to_design(from_design(x, lo, hi, log), lo, hi, log), x, rtol=1e-12)


# -- objective and constraints against hand computations -------------------------------------------


@pytest.fixture(scope="module")
def two_scenarios():
    """A target-band problem on two weighted scenarios with every constraint on, its vehicle
    and the metrics computed here from ride_metrics directly."""
    scen = (Scenario.from_class("C", 80.0), Scenario.from_class("B", 110.0, weight=3.0))
    p = DesignProblem(
        variables=(DesignVariable("k_susp", 1e4, 6e4), DesignVariable("c_seat", 50, 2000)),
        scenarios=scen,
        objective_kind="target_band",
        target_aw=0.5,
        frequency_band_hz=(0.5, 4.0),
        frequency_band_mode="seat",
    )
    v = rj.paper_vehicle().replace(k_susp=25_000.0, c_susp=1500.0, c_seat=600.0)
    ms = [
        rj.ride_metrics(v, iso, speed=s)
        for iso, s in ((rj.iso8608_road("C"), 80 / 3.6), (rj.iso8608_road("B"), 110 / 3.6))
    ]
    return p, v, ms


def _rms(a):
    return float(np.sqrt(np.mean(np.asarray(a) ** 2)))


def test_target_band_objective_both_choices(two_scenarios):
    p, v, ms = two_scenarios
    w = np.array([1.0, 3.0]) / 4.0
    tyre = w[0] * _rms(ms[0].tyre_load_ratio) + w[1] * _rms(ms[1].tyre_load_ratio)
    travel = w[0] * _rms(ms[0].susp_defl_rms) + w[1] * _rms(ms[1].susp_defl_rms)
    assert float(p.objective(v)) == pytest.approx(tyre, rel=1e-12)
    assert float(p.replace(minimise="susp_travel").objective(v)) == pytest.approx(travel, rel=1e-12)
    j = [np.sqrt((float(m.seat_aw) ** 2 + float(m.head_aw) ** 2) / 2) for m in ms]
    comfort = p.replace(objective_kind="comfort")
    assert float(comfort.objective(v)) == pytest.approx(w @ j, rel=1e-12)


def test_constraint_names_aligned_with_hand_values(two_scenarios):
    p, v, ms = two_scenarios
    expected = {}
    for m, label in zip(ms, ("class C 80 km/h", "class B 110 km/h"), strict=True):
        for c in range(4):
            expected[f"susp_defl_rms_{c + 1}@{label}"] = float(m.susp_defl_rms[c]) / 0.020 - 1
            expected[f"tyre_load_ratio_{c + 1}@{label}"] = float(m.tyre_load_ratio[c]) * 3 - 1
        j = np.sqrt((float(m.seat_aw) ** 2 + float(m.head_aw) ** 2) / 2)
        expected[f"comfort@{label}"] = j / 0.5 - 1
    modes = rj.modes(v)
    f_seat = float(modes.frequency_hz[modes.labels.index("seat")])
    expected["seat_frequency"] = min(f_seat / 0.5 - 1, 1 - f_seat / 4.0)
    got = dict(zip(p.constraint_names, map(float, p.constraint_values(v)), strict=True))
    assert tuple(got) == p.constraint_names and set(got) == set(expected)
    assert p.constraint_names_of(ms) == p.constraint_names  # from metrics in hand (optimise's)
    for name, value in expected.items():
        assert got[name] == pytest.approx(value, rel=1e-10, abs=1e-12), name


def test_mode_band_constraint_sign():
    from ride_jax._design.problem import mode_band_margin

    # Hand values: 3 Hz inside (2, 5): min(0.5, 0.4) = +0.4; 1 Hz below: -0.5; 10 Hz above: -1.
    assert float(mode_band_margin(3.0, (2.0, 5.0))) == pytest.approx(0.4)
    assert float(mode_band_margin(1.0, (2.0, 5.0))) == pytest.approx(-0.5)
    assert float(mode_band_margin(10.0, (2.0, 5.0))) == pytest.approx(-1.0)


def test_limits_are_constraint_objects_with_hand_values():
    """Every limit that is set is one Constraint (name, metric, bound, kind), in constraint order,
    and its values are ``quantity / bound - 1`` from ride_metrics computed here by hand."""
    from ride_jax._design.problem import Constraint

    p = standard_problem().replace(
        max_susp_defl_rms=None, max_lift_off_probability=0.05, frequency_band_hz=(0.5, 4.0)
    )
    assert p.constraints == (
        Constraint("max_tyre_load_ratio", "tyre_load_ratio", pytest.approx(1 / 3)),
        Constraint("max_lift_off_probability", "lift_off_probability", 0.05),
        Constraint("frequency_band_hz", "seat", (0.5, 4.0), "outside_band"),
    )
    vehicle = p.vehicle
    (s,) = p.scenarios
    m = rj.ride_metrics(vehicle, s.road, speed=s.speed)
    ratio = np.asarray(m.tyre_load_ratio)
    # Phi(-1 / r), the Gaussian probability that the tyre force exceeds the static load
    from scipy.stats import norm

    lift = norm.cdf(-1.0 / ratio)
    f = float(mode_frequency(vehicle, "seat"))
    expected = [*(ratio * 3.0 - 1.0), *(lift / 0.05 - 1.0), min(f / 0.5 - 1.0, 1.0 - f / 4.0)]
    names = [f"tyre_load_ratio_{c}" for c in range(1, 5)]
    names += [f"lift_off_probability_{c}" for c in range(1, 5)] + ["seat_frequency"]
    assert p.constraint_names == tuple(names)
    np.testing.assert_allclose(p.constraint_values(vehicle), expected, rtol=1e-9, atol=1e-12)
