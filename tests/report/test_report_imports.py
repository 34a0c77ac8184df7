"""The report reads results; it does not reach into the campaign (issue 13, item 4).

Every module of :mod:`demcal.report` must import without importing :mod:`demcal.calibrate`
(nor anything that imports it): the direction is calibrate -> results <- report.
"""

from __future__ import annotations

import json
import subprocess
import sys

_PROBE = """
import importlib, json, pkgutil, sys
import demcal.report
mods = ["demcal.report"]
for info in pkgutil.walk_packages(demcal.report.__path__, "demcal.report."):
    importlib.import_module(info.name)
    mods.append(info.name)
bad = sorted(m for m in sys.modules if m == "demcal.calibrate" or m.startswith("demcal.calibrate."))
print(json.dumps({"modules": mods, "calibrate": bad}))
"""


def test_every_report_module_imports_without_demcal_calibrate() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "demcal.report.html" in out["modules"] and "demcal.report.tables" in out["modules"]
    assert out["calibrate"] == [], f"demcal.report imports {out['calibrate']}"


def test_results_package_imports_without_demcal_calibrate() -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, demcal.results; "
            "print(sorted(m for m in sys.modules if m.startswith('demcal.calibrate')))",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
