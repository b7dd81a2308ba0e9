"""The design problem: design vector <-> vehicle, validation, files."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ride_jax as rj
from ride_jax._problem import (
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
