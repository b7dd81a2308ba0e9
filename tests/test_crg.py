"""OpenCRG roads: wheel inputs against pycrg's own surface evaluation, CLI wiring, user errors."""

import json
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ride_jax as rj
from ride_jax._app.cli import main

pycrg = pytest.importorskip("pycrg")

CAR = rj.paper_vehicle().replace(half_track=[0.75, 0.72, 0.7, 0.73])  # per-corner tracks
NU, DU, U0 = 1201, 0.05, 3.0  # 60 m of road from u = 3 m
V = np.array([-1.8, -1.1, -0.6, 0.0, 0.4, 0.9, 1.8])  # unequal long sections


def write_crg(path, kind, fmt):
    rng = np.random.default_rng(4)
    u = np.arange(NU) * DU
    z = 0.01 * np.sin(2 * np.pi * u / 7.0)[:, None] + 0.003 * rng.standard_normal((NU, V.size))
    extra = {
        "straight": {},
        "banked": {"banking": np.linspace(0.0, 0.06, NU)},
        "sloped": {"slope": 0.04},
    }[kind]
    pycrg.write(path, z, DU, V, u0=U0, fmt=fmt, mods={}, **extra)
    return path


def library_heights(path, car, speed, t):
    """(n, 4) heights pycrg evaluates under the tyres: rear axle from the file's first u, front
    axle a wheelbase ahead, left wheels at v = +half_track, right wheels at -half_track."""
    ht = np.asarray(car.half_track)
    rear = U0 + speed * np.asarray(t)
    front = rear + float(car.wheelbase)
    with pycrg.RoadSurface.open(path) as surface:
        return np.stack(
            [
                surface.uv_to_z_many(front, np.full_like(rear, +ht[0])),  # 1 front left
                surface.uv_to_z_many(front, np.full_like(rear, -ht[1])),  # 2 front right
                surface.uv_to_z_many(rear, np.full_like(rear, -ht[2])),  # 3 rear right
                surface.uv_to_z_many(rear, np.full_like(rear, +ht[3])),  # 4 rear left
            ],
            axis=1,
        )


@pytest.mark.parametrize("kind", ["straight", "banked", "sloped"])
@pytest.mark.parametrize("fmt", ["KRBI", "LDFI"])  # binary and ASCII payloads
def test_wheel_inputs_equal_the_library_surface(tmp_path, kind, fmt):
    path = write_crg(str(tmp_path / f"{kind}.crg"), kind, fmt)
    road = rj.crg_road(path)
    speed = 13.7
    t = np.linspace(0.0, 4.0, 777)
    u = np.asarray(rj.wheel_inputs(road, CAR, speed=speed, t=t))
    np.testing.assert_allclose(u, library_heights(path, CAR, speed, t), atol=1e-9, rtol=0)
    if kind != "straight":  # the slope and banking really reach the wheels
        assert np.ptp(u[:, 0] - u[:, 1]) > 1e-3 or np.ptp(u[:, 0]) > 0.1


def test_cli_simulate_and_time_domain_comfort_on_a_crg_road(tmp_path, capsys):
    path = write_crg(str(tmp_path / "road.crg"), "banked", "KRBI")
    out = tmp_path / "resp.csv"
    code = main(["simulate", "--road", f"crg:{path}", "--duration", "2", "--dt", "0.005",
                 "--speed-kmh", "36", "--out", str(out)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    table = np.genfromtxt(out, delimiter=",", names=True)
    vehicle = rj.paper_vehicle()
    expected = np.asarray(rj.wheel_inputs(rj.crg_road(path), vehicle, speed=10.0, t=table["t"]))
    np.testing.assert_allclose(table["road_1"], expected[:, 0], atol=1e-12)
    capsys.readouterr()
    code = main(["comfort", "--road", f"crg:{path}", "--method", "time", "--duration", "4",
                 "--dt", "0.005", "--t-start", "1", "--speed-kmh", "36", "--json"])  # fmt: skip
    assert code == 0
    assert json.loads(capsys.readouterr().out)["seat"]["aw"] > 0


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--duration", "60"], "the CRG road is 60 m long but the run needs"),
        (["--method", "frequency"], "--method time"),
    ],
)
def test_cli_user_errors(tmp_path, capsys, argv, needle):
    path = write_crg(str(tmp_path / "road.crg"), "straight", "KRBI")
    code = main(["comfort", "--road", f"crg:{path}", "--method", "time", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1


def test_nan_cells_under_a_tyre(tmp_path, capsys):
    z = np.zeros((NU, V.size))
    z[400, -1] = np.nan  # a border cell (pycrg allows NaN only at the borders)
    path = str(tmp_path / "nan.crg")
    pycrg.write(path, z, DU, V, mods={})
    road = rj.crg_road(path, half_track=1.5)  # the tyres run next to the outermost section
    with pytest.raises(ValueError, match="NaN cells under the tyres"):
        rj.simulate(CAR, road, speed=10.0, duration=2.0, dt=0.01)
    rj.crg_road(path, half_track=0.5)  # narrower: fine
    code = main(["simulate", "--road", f"crg:{path}", "--set", "half_track=1.5",
                 "--duration", "2", "--out", str(tmp_path / "r.csv")])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert "NaN cells" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.csv").exists()


def test_missing_extra_and_unreadable_file(tmp_path, monkeypatch, capsys):
    bad = tmp_path / "bad.crg"
    bad.write_text("not a crg file\n")
    with pytest.raises(ValueError, match="cannot be read"):
        rj.crg_road(str(bad))
    monkeypatch.setitem(sys.modules, "pycrg", None)  # import pycrg now raises ImportError
    code = main(["simulate", "--road", f"crg:{bad}", "--out", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "pip install 'ride-jax[crg]'" in err
    assert len(err.strip().splitlines()) == 1


# --- the rest of the pipeline: simulate, design problems, optimise, sweep -----------------------


def test_simulate_takes_the_vehicles_track(crg_problem):
    """A CRG road built without half_track is driven at the vehicle's: the same response as with
    the track given explicitly, and the wheel inputs are pycrg's surface at the tyres. (Two
    designs on the fixture's banked file: the program test_cli_sweep_on_a_crg_road reuses.)"""
    path = crg_problem[0]
    designs = CAR.replace(c_susp=np.repeat([[900.0], [1500.0]], 4, axis=1))
    run = dict(speed=10.0, duration=RUN["duration"], dt=RUN["dt"], channels=SWEPT)
    free = rj.simulate(designs, rj.crg_road(path), **run)
    fixed = rj.simulate(designs, rj.crg_road(path, half_track=CAR.half_track), **run)
    np.testing.assert_array_equal(np.asarray(free.road), np.asarray(fixed.road))
    np.testing.assert_array_equal(np.asarray(free["seat_acc"]), np.asarray(fixed["seat_acc"]))
    expected = library_heights(path, CAR, 10.0, free.t)
    for i in range(2):
        np.testing.assert_allclose(np.asarray(free.road[i]), expected, atol=1e-9, rtol=0)
    assert np.ptp(expected[:, 0] - expected[:, 1]) > 1e-3  # left and right differ (banking)
    # An explicit half_track still wins over the vehicle's.
    narrow = rj.simulate(designs, rj.crg_road(path, half_track=0.6), **run)
    expected = library_heights(path, CAR.replace(half_track=[0.6] * 4), 10.0, free.t)
    np.testing.assert_allclose(np.asarray(narrow.road[0]), expected, atol=1e-9, rtol=0)
    # One road for a batch: designs with different tracks are refused, not driven at one.
    batch = rj.sample(["half_track=0.6:0.8"], 2, method="grid", vehicle=CAR)
    with pytest.raises(ValueError, match="different half_track"):
        rj.simulate_metrics(batch, rj.crg_road(path), speed=12.0, duration=2.0, dt=0.01)


def test_traced_batch_with_different_tracks_gets_nan(tmp_path):
    """Inside jit a batch's tracks cannot be compared before tracing: one road for designs with
    different tracks is NaN (never another design's numbers); equal tracks pass through."""
    from ride_jax._road.crg import crg_for_vehicle

    road = rj.crg_road(write_crg(str(tmp_path / "a.crg"), "straight", "KRBI"))
    bind = jax.jit(lambda v: crg_for_vehicle(road, v).half_track)
    differ = rj.sample(["half_track=0.6:0.8"], 2, method="grid", vehicle=CAR)
    assert np.all(np.isnan(np.asarray(bind(differ))))
    same = CAR.replace(c_susp=np.repeat([[900.0], [1500.0]], 4, axis=1))
    np.testing.assert_array_equal(np.asarray(bind(same)), np.asarray(CAR.half_track))


def write_profile(path):
    x = np.arange(0.0, 80.0, 0.05)
    z = np.column_stack([0.006 * np.sin(2 * np.pi * x / 5.0), 0.004 * np.cos(2 * np.pi * x / 3.0)])
    np.savetxt(path, np.column_stack([x, z]), delimiter=",", header="x,z_left,z_right", comments="")
    return np.column_stack([x, z])


PROBLEM_TOML = """domain = "time"
[[variables]]
name = "c_susp"
lower = 300.0
upper = 3000.0
[[scenarios]]
road = "crg:roads/a.crg"
speed_kmh = 36.0
duration = 2.0
dt = 0.01
t_start = 0.5
[[scenarios]]
road = "profile:roads/b.csv"
speed_kmh = 54.0
duration = 2.0
dt = 0.01
"""


def test_problem_file_holds_crg_and_profile_roads(tmp_path, monkeypatch):
    """road = "crg:FILE" / "profile:FILE" in a time-domain problem file: read from the file's
    folder, the roads are the files' (pycrg's surface, the CSV's heights), and the problem
    round-trips through to_dict, TOML and JSON saved in another folder."""
    (tmp_path / "roads").mkdir()
    crg = write_crg(str(tmp_path / "roads" / "a.crg"), "sloped", "LDFI")
    table = write_profile(tmp_path / "roads" / "b.csv")
    (tmp_path / "p.toml").write_text(PROBLEM_TOML)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "moved").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")  # paths belong to the problem file, not the cwd
    problem = rj.load_problem(tmp_path / "p.toml")
    on_crg, on_profile = problem.scenarios
    assert isinstance(on_crg.road, rj.CRGRoad) and on_crg.road.half_track is None
    assert on_crg.label == "a.crg 36 km/h" and on_profile.label == "b.csv 54 km/h"
    t = np.linspace(0.0, 2.0, 201)
    u = rj.wheel_inputs(on_crg.road, CAR, speed=10.0, t=t)
    np.testing.assert_allclose(u, library_heights(crg, CAR, 10.0, t), atol=1e-9, rtol=0)
    u = np.asarray(rj.wheel_inputs(on_profile.road, CAR, speed=15.0, t=t))
    front = 15.0 * t + float(CAR.wheelbase)
    np.testing.assert_allclose(u[:, 0], np.interp(front, table[:, 0], table[:, 1]), atol=1e-15)
    np.testing.assert_allclose(u[:, 2], np.interp(15.0 * t, table[:, 0], table[:, 2]), atol=1e-15)

    assert rj.DesignProblem.from_dict(problem.to_dict()) == problem
    for name in ("moved/q.toml", "moved/q.json"):
        rj.save_problem(problem, tmp_path / name)
        text = (tmp_path / name).read_text()
        assert '"crg:../roads/a.crg"' in text and '"profile:../roads/b.csv"' in text
        again = rj.load_problem(tmp_path / name)
        assert again == problem and again.scenarios[1].t_start == 1.0
    # A profile made from arrays has no file to name.
    arrays = rj.Condition(road=rj.profile_road(table[:, 0], table[:, 1]), speed=10.0)
    with pytest.raises(ValueError, match="cannot hold this ProfileRoad"):
        arrays.to_dict()


def test_frequency_domain_refuses_a_crg_road(tmp_path, capsys):
    path = write_crg(str(tmp_path / "a.crg"), "straight", "KRBI")
    with pytest.raises(ValueError, match=r"road crg:.*a\.crg is a deterministic road.*time domain"):
        rj.DesignProblem(
            variables=(rj.Parameter("c_susp", 300.0, 3000.0),),
            scenarios=(rj.Condition.from_spec(f"crg:{path}", 36.0),),
        )
    problem = tmp_path / "p.toml"
    frequency = PROBLEM_TOML.replace('domain = "time"\n', "").replace("roads/", "")
    problem.write_text(frequency.split('[[scenarios]]\nroad = "profile')[0])
    for argv, needle in (
        (["--problem", str(problem)], "road crg:"),
        (["--road", f"crg:{path}"], "need --domain time"),
        (["--road", f"crg:{path}", "--duration", "2"], "need --domain time"),
    ):
        code = main(["optimise", *argv, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    code = main(["sweep", "--road", f"crg:{path}", "--vary", "half_track=0.6:0.8", "--n", "2",
                 "--duration", "2", "--out", str(tmp_path / "s.csv"), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "different half_track" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists() and not (tmp_path / "s.csv").exists()


RUN = dict(duration=0.6, dt=0.005, t_start=0.1)  # 6 m of road + a wheelbase at 36 km/h
SWEPT = ("seat_acc", "head_acc")


@pytest.fixture(scope="module")
def crg_problem(tmp_path_factory):
    """The problem `ride-jax optimise --domain time --road crg:FILE --vary half_track,k_susp`
    builds (the standard problem's limits; the track's bounds [0.5, 2] x the base 0.5 m), and its
    objective and constraints as one jitted value-and-gradient of ``f + sum(g)`` with ``(f, g)``
    beside it. The track moves the tyres across the CRG grid: its derivative runs through the
    surface interpolation."""
    path = write_crg(str(tmp_path_factory.mktemp("crg") / "road.crg"), "banked", "KRBI")
    problem = rj.DesignProblem(
        variables=(rj.Parameter("half_track", 0.25, 1.0), rj.Parameter("k_susp", 1e4, 6e4)),
        scenarios=(rj.Condition.from_spec(f"crg:{path}", 36.0, **RUN),),
        domain="time",
    )

    def total(x):
        f, g = problem.evaluate(problem.vehicle_from_design(x))
        return f + jnp.sum(g), (f, g)

    return path, problem, jax.jit(jax.value_and_grad(total, has_aux=True))


def test_time_domain_gradient_on_a_crg_road(crg_problem):
    """d/d(half_track, k_susp) of a time-domain objective plus constraints on a CRG road,
    through the surface and the simulation: central differences to rel 1e-6. The tyres
    (v = +-0.7 m) lie between long sections, where the surface is smooth.

    The step is eps^(1/3) x the value, the one that balances a central difference's truncation
    (h^2) against round-off (eps / h). With sqrt(eps) the k_susp difference carried round-off of
    1.5e-6 on an AMD EPYC (2e-9 with this step; the half-track one 4e-8 and 3e-11)."""
    _, problem, value_and_grad = crg_problem
    x0 = np.array([0.7, 22000.0])
    grad = np.asarray(value_and_grad(x0)[1])
    for i in range(2):
        h = np.finfo(float).eps ** (1 / 3) * x0[i]
        e = np.eye(2)[i] * h
        fd = (float(value_and_grad(x0 + e)[0][0]) - float(value_and_grad(x0 - e)[0][0])) / (2 * h)
        assert abs(fd) > 0
        assert grad[i] == pytest.approx(fd, rel=1e-6), i


def test_cli_optimise_and_sweep_on_a_crg_road(crg_problem, tmp_path, capsys):
    """`ride-jax optimise --domain time --road crg:FILE` improves the objective (both ends
    re-evaluated outside the optimiser's program)."""
    path, problem, value_and_grad = crg_problem
    out = tmp_path / "opt"
    code = main(["optimise", "--road", f"crg:{path}", "--domain", "time", "--speed-kmh", "36",
                 "--duration", "0.6", "--dt", "0.005", "--t-start", "0.1", "--vary",
                 "half_track,k_susp", "--starts", "1", "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    result = json.loads((out / "result.json").read_text())
    assert rj.DesignProblem.from_dict(result["problem"]) == problem
    x0 = np.array([result["design_initial"][n] for n in problem.variable_names])
    x1 = np.array([result["design"][n] for n in problem.variable_names])
    f0 = float(value_and_grad(x0)[0][1][0])
    f1 = float(value_and_grad(x1)[0][1][0])
    assert f0 == pytest.approx(result["objective_initial"], rel=1e-9)
    assert f1 == pytest.approx(result["objective"], rel=1e-9)
    assert f1 < 0.95 * f0


def test_cli_sweep_on_a_crg_road(crg_problem, tmp_path, capsys):
    """`ride-jax sweep --road crg:FILE` (streaming metrics of the linear model, the default
    columns on a deterministic road) gives the r.m.s. of the simulated histories."""
    path = crg_problem[0]
    table_path = tmp_path / "sweep.csv"
    code = main(["sweep", "--road", f"crg:{path}", "--vary", "c_susp=500:3000", "--n", "2",
                 "--method", "grid", "--speed-kmh", "36", "--duration", "0.6", "--dt", "0.005",
                 "--t-start", "0.1", "--out", str(table_path), "--quiet"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    table = np.genfromtxt(table_path, delimiter=",", names=True)
    designs = rj.paper_vehicle().replace(c_susp=np.repeat(table["c_susp"][:, None], 4, axis=1))
    run = dict(speed=10.0, duration=RUN["duration"], dt=RUN["dt"], channels=SWEPT)
    resp = rj.simulate(designs, rj.crg_road(path), **run)
    kept = resp.t >= RUN["t_start"] - 1e-12
    for name in SWEPT:
        rms = np.sqrt(np.mean(np.asarray(resp[name])[:, kept] ** 2, axis=1))
        np.testing.assert_allclose(table[f"{name}_rms"], rms, rtol=1e-9)
