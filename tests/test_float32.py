"""The float32 lane: JAX's default dtype (x64 off) gives the main results within 1e-4 of float64.

Runs in a subprocess because tests/conftest.py turns x64 on for the whole session.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import ride_jax as rj

# Stated accuracy of the float32 lane (docs/model.md, "Precision"): measured ~2e-7 on a_w and
# ~2e-5 on the frequencies for the paper car.
FLOAT32_RTOL = 1e-4

_SCRIPT = """
import json
import ride_jax as rj
v = rj.paper_vehicle()
m = rj.ride_metrics(v, rj.iso8608_road("C"), speed=80 / 3.6)
print(json.dumps({
    "dtype": str(m.seat_aw.dtype),
    "seat_aw": float(m.seat_aw),
    "head_aw": float(m.head_aw),
    "frequencies": [float(x) for x in rj.labelled_frequencies(v)],
}))
"""


def test_float32_main_metrics_and_table3_frequencies_match_float64():
    env = {**os.environ, "JAX_ENABLE_X64": "0", "PYTHONPATH": str(Path(__file__).parents[1])}
    out = subprocess.run(
        [sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, check=True
    )
    f32 = json.loads(out.stdout.strip().splitlines()[-1])
    assert f32["dtype"] == "float32"
    v = rj.paper_vehicle()
    m = rj.ride_metrics(v, rj.iso8608_road("C"), speed=80 / 3.6)
    assert m.seat_aw.dtype == np.float64
    np.testing.assert_allclose(f32["seat_aw"], float(m.seat_aw), rtol=FLOAT32_RTOL)
    np.testing.assert_allclose(f32["head_aw"], float(m.head_aw), rtol=FLOAT32_RTOL)
    np.testing.assert_allclose(f32["frequencies"], rj.labelled_frequencies(v), rtol=FLOAT32_RTOL)


_OPTIMISE = """
import warnings
import ride_jax as rj
warnings.simplefilter("error", UserWarning)  # the warning stops a run before it starts
for run in (rj.optimise, rj.optimise_pareto_front):
    try:
        run(rj.standard_problem())
    except UserWarning as w:
        print("warned:", w)
"""


def test_optimise_warns_in_float32():
    # Its tolerances are float64's: in float32 the standard problem took about 15x as long.
    env = {**os.environ, "JAX_ENABLE_X64": "0", "PYTHONPATH": str(Path(__file__).parents[1])}
    out = subprocess.run(
        [sys.executable, "-c", _OPTIMISE], env=env, capture_output=True, text=True, check=True
    )
    lines = out.stdout.strip().splitlines()[-2:]
    for line in lines:  # rj.optimise, then rj.optimise_pareto_front
        assert line.startswith("warned: the optimiser runs in float32"), out.stdout + out.stderr
        assert "jax_enable_x64" in line
