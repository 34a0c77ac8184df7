"""The report's validation table (the paper's Table 9): one row per validation test, simulated
and measured value ("—" where none was given), unit, relative error in % where a measured value
exists (issue 13, item 3)."""

from __future__ import annotations

import json
import math

import pytest

from demcal.report.html import write_report
from demcal.report.tables import validation_table

from .conftest import VALIDATION


def test_one_row_per_validation_test_in_the_written_report(campaign_dir) -> None:
    paths = write_report(campaign_dir)
    doc = json.loads((paths["tables"] / "table9_validation.json").read_text())
    rows = doc["rows"]
    assert [r["test"] for r in rows] == list(VALIDATION)
    for r in rows:
        sim, meas = VALIDATION[r["test"]]
        assert r["simulated"] == pytest.approx(sim)
        assert r["unit"] == "N"
        if meas is None:
            assert r["measured"] is None and r["relative_error_percent"] is None
        else:
            assert r["measured"] == pytest.approx(meas)
            assert r["relative_error_percent"] == pytest.approx(100 * abs(sim - meas) / meas)
    assert "shear_arc" in doc["note"]  # the test without a measured value is named
    # the compression details are their own table, not extra rows of Table 9
    det = json.loads((paths["tables"] / "table9_compression_details.json").read_text())["rows"]
    assert [r["quantity"] for r in det] == [
        "virtual_elastic_modulus_MPa (lab Eq. 2)",
        "deformation_at_rupture_mm",
    ]
    assert det[1]["measured"] is None and det[1]["relative_error_percent"] is None
    # HTML: the missing measured value and its relative error are shown as "—"
    html = paths["html"].read_text()
    table = html[html.index('id="table9_validation"') :]
    table = table[: table.index("</table>")]
    arc = table[table.index('<td class="t">shear_arc</td>') :]
    arc = arc[: arc.index("</tr>")]
    assert arc.count("<td>—</td>") == 2 and "<td>30.2</td>" in arc
    assert table.count("<tr>") == 1 + len(VALIDATION)  # header + one row per test
    # the stored curves are still drawn (Figs. 13, 15, 17) beside the table
    assert (paths["figures"] / "fig13_shear.png").is_file()
    assert (paths["figures"] / "fig15_compression.png").is_file()


def test_validation_table_from_a_decision() -> None:
    decision = {
        "tests": {
            "shear_flat": {
                "simulated": 40.0,
                "measured": 38.0,
                "rel_error": 2 / 38,
                "index": "max_force_N",
            },
            "shear_arc": {
                "simulated": 33.0,
                "measured": None,
                "rel_error": None,
                "index": "max_force_N",
            },
            "compression": {
                "simulated": None,
                "measured": 110.0,
                "rel_error": None,
                "index": "rupture_force_N",
            },
            "shear_oblique": {"simulated": 50.0, "measured": 40.0, "index": "max_force_N"},
        }
    }
    t = validation_table(decision)
    df = t.frame
    # the paper's order (a stored decision has its keys sorted), whatever the given order
    assert list(df["test"]) == ["shear_flat", "shear_arc", "shear_oblique", "compression"]
    assert list(df.columns) == [
        "test",
        "index",
        "simulated",
        "measured",
        "unit",
        "relative_error_percent",
    ]
    err = dict(zip(df["test"], df["relative_error_percent"]))
    assert err["shear_flat"] == pytest.approx(100 * 2 / 38)
    assert err["shear_oblique"] == pytest.approx(25.0)  # computed when the decision has none
    assert err["shear_arc"] is None or math.isnan(err["shear_arc"])  # no measured value
    assert err["compression"] is None or math.isnan(err["compression"])  # failed run
    assert validation_table({"tests": {}}).frame.empty
