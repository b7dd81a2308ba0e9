"""The paper's published numbers, as printed, for side-by-side comparison.

Source: "Validation of a numerical vehicle model with 10 degrees of freedom using the analytical
model" (see docs/model.md for the errata); values here are as printed, with the erratum noted
where one applies.
"""

from __future__ import annotations

__all__ = ["TABLE3", "TABLE4_ERROR", "TABLE5", "STEADY_STATE", "SCENARIO", "match_table3"]

# Table 3: natural frequencies, Hz, as (label, MATLAB, ADAMS/View). The paper lists the four
# unsprung modes without saying which corner is which: compare them as a sorted set.
TABLE3: tuple[tuple[str, float, float], ...] = (
    ("head", 8.0433, 8.043270),
    ("body", 1.5850, 1.585240),
    ("seat", 9.4309, 9.430940),
    ("bounce", 0.9127, 0.916406),
    ("pitch", 0.9507, 0.946100),
    ("roll", 0.7354, 0.733586),
    ("wheel", 9.1478, 9.147820),
    ("wheel", 9.1457, 9.145720),
    ("wheel", 9.1427, 9.142760),
    ("wheel", 9.1476, 9.147570),
)

# Table 4: relative difference of steady-state peaks, MATLAB against ADAMS/View.
TABLE4_ERROR: dict[str, float] = {
    "head_acc": 0.1249,
    "seat_acc": 0.1185,
    "bounce": -0.1372,
    "pitch": 0.0788,
    "roll": 0.0625,
}

# Table 5: steady-state vertical amplitudes on the 1 mm, 0.8 Hz road: (name, natural frequency
# in Hz, gain as printed, MATLAB amplitude mm, ADAMS amplitude mm).
TABLE5: tuple[tuple[str, float, float, float, float], ...] = (
    ("left front wheel", 9.1476, 1.1, 1.31, 1.25),
    ("right front wheel", 9.1457, 1.1, 1.31, 1.25),
    ("left rear wheel", 9.1428, 1.1, 1.31, 1.25),
    ("right rear wheel", 9.1478, 1.1, 1.31, 1.25),
    ("bounce", 0.9127, 4.18, 3.928, 3.3986),
)

# Steady-state values quoted in the text (read from plots: expect ~10 % agreement at best).
STEADY_STATE: dict[str, float] = {
    "seat_acc_peak": 0.121,  # m/s^2
    "pitch_pp_deg": 0.03,  # "approximately 0.03 degrees peak-to-peak"
    "roll_pp_deg": 0.04,  # "about 0.04 degrees"
    "bounce_peak_mm": 3.928,  # Table 5, MATLAB
    "wheel_peak_mm": 1.31,  # Table 5, MATLAB, every wheel
}

# The paper's road test. The printed "5.0265 Hz" is 5.0265 rad/s = 0.8 Hz (erratum).
SCENARIO: dict[str, float] = {
    "speed_kmh": 80.0,
    "amplitude_m": 0.001,
    "frequency_hz": 0.8,
    "duration_s": 30.0,
}


def match_table3(frequency_by_label: dict[str, float]) -> list[tuple[str, float, float, float]]:
    """Pair ride_jax's mode frequencies with Table 3's rows: ``(label, ours, MATLAB, ADAMS)``.

    Modes are matched by label; the four wheel modes, which the paper does not assign to corners,
    are matched as sorted sets. Rows follow the paper's order (wheels last, ascending).
    """
    ours_wheels = sorted(
        (f, lab) for lab, f in frequency_by_label.items() if lab.startswith("wheel")
    )
    paper_wheels = sorted((mat, adams) for lab, mat, adams in TABLE3 if lab == "wheel")
    rows = [
        (label, frequency_by_label[label], mat, adams)
        for label, mat, adams in TABLE3
        if label != "wheel"
    ]
    for (f, lab), (mat, adams) in zip(ours_wheels, paper_wheels, strict=True):
        rows.append((lab, f, mat, adams))
    return rows
