"""Regenerate the README's figure gallery as small PNGs in docs/figures/.

    python experiments/make_gallery.py [--out docs/figures] [--quick]

Every figure comes from the public API (``import ride_jax as rj``) or the ``ride-jax`` command
line, in the house style of ``ride_jax/_plot.py``. ``--quick`` uses fewer sweep designs and
optimiser starts (for a smoke test; the committed gallery is made without it). Takes about two
minutes on a laptop CPU, most of it compiling the optimiser.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import ride_jax as rj  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
KMH = 80.0


def cli(*args: str) -> None:
    """Run ``ride-jax ARGS`` in this interpreter's environment; fail loudly."""
    cmd = [sys.executable, "-m", "ride_jax", *args]
    print("$ ride-jax " + " ".join(args), flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "figures"), help="output folder")
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    car = rj.paper_vehicle()
    speed = KMH / 3.6
    road = rj.ISO8608Road(gd_n0=rj.ISO8608_CLASSES["C"])
    written = []

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # 1-2. The paper reproduced: Table 3, and the seat acceleration of Figs. 4-7.
        written.append(rj.plot_modes(car, paper=True, path=out / "table3.png"))
        cli("reproduce", "--out", str(tmp / "reproduce"))
        shutil.copyfile(
            tmp / "reproduce" / "fig04_07_head_seat_acceleration.png", out / "road_test.png"
        )
        written.append(out / "road_test.png")
        # 3. Fig. 14 with Table 5 marked.
        written.append(
            rj.plot_transmissibility(
                car, speed=speed, paper=True, path=out / "transmissibility.png"
            )
        )
        # 4. The standard tuning problem, solved from the command line.
        starts = "2" if args.quick else "6"
        cli("optimise", "--starts", starts, "--quiet", "--out", str(tmp / "optimise"))
        tuned = rj.load_vehicle(tmp / "optimise" / "optimised_vehicle.toml")
        shutil.copyfile(tmp / "optimise" / "history.png", out / "optimise_history.png")
        written.append(out / "optimise_history.png")
        both = {"paper car": car, "tuned (ride-jax optimise)": tuned}
        written.append(rj.plot_seat_psd(both, road, speed=speed, path=out / "seat_psd.png"))
        # 5. Where the two designs fall among the ISO 2631-1 comfort bands, classes A-D.
        rows = {}
        for cls in "ABCD":
            r = rj.ISO8608Road(gd_n0=rj.ISO8608_CLASSES[cls])
            rows[f"class {cls}, {KMH:g} km/h"] = {
                name: float(rj.ride_metrics(v, r, speed=speed).seat_aw) for name, v in both.items()
            }
        written.append(
            rj.plot_comfort(
                rows,
                title="Seat a_w among the ISO 2631-1 Annex C comfort bands",
                reference=("Griffin: 0.1-0.45 m/s$^2$ acceptable for 24 h", 0.1, 0.45),
                path=out / "comfort_bands.png",
            )
        )
        # 6. A design sweep in the comfort / road-holding plane.
        n = "400" if args.quick else "1000"
        cli(
            "sweep",
            "--n",
            n,
            "--vary",
            "k_susp=8000:60000:log",
            "--vary",
            "c_susp=200:6000:log",
            "--quiet",
            "--out",
            str(tmp / "sweep.csv"),
            "--plot",
        )
        shutil.copyfile(tmp / "sweep.png", out / "sweep.png")
        written.append(out / "sweep.png")

    for path in written:
        size = Path(path).stat().st_size
        print(f"{path}  {size / 1e3:.0f} kB" + ("  (over 150 kB)" if size > 150e3 else ""))
    print(
        "seat a_w on class C at 80 km/h: paper car "
        f"{float(rj.ride_metrics(car, road, speed=speed).seat_aw):.3f}, tuned "
        f"{float(rj.ride_metrics(tuned, road, speed=speed).seat_aw):.3f} m/s^2"
    )
    np.testing.assert_array_less(0.0, [Path(p).stat().st_size for p in written])
    return 0


if __name__ == "__main__":
    sys.exit(main())
