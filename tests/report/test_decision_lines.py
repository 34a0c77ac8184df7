"""The stage lines state the replicate noise the campaign measured."""

from __future__ import annotations

from demcal.results.decisions import decision_line


def test_optimisation_line_gives_the_interval_and_the_noise_band():
    d = {
        "calibrated": {},
        "predicted_N": 37.6,
        "simulated_N": 38.0,
        "relative_error": 0.4 / 37.6,
        "confirmation_scatter": {"n": 3, "ci95": [35.0, 41.0]},
        "noise": {
            "source": "box_behnken centre replicates",
            "std_N": 1.0,
            "least_difference_N": 2.828,
            "target_band_N": 1.155,
            "n_confirm": 3,
        },
    }
    line = decision_line("optimization", d)
    assert "E = 1.06 %" in line
    assert "95 % interval of the mean of 3 packings 35 to 41 N" in line
    assert "below 2.828 N" in line and "± 1.155 N" in line


def test_box_behnken_line_gives_the_centre_scatter():
    d = {"kind": "Box–Behnken", "fit": {"fit": {"r2": 0.9, "std_dev": 2.0}}}
    d["replicate_scatter"] = {"n": 3, "cv_percent": 4.25}
    assert decision_line("box_behnken", d).endswith("centre replicates CV 4.2 % (n = 3)")
