"""The last lines of `make test`: what ran and how much passed. Only a run
whose every step passed gets here (make stops at the first failure)."""
from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def pytest_totals(xml: Path) -> str:
    suites = ET.parse(xml).getroot()
    suite = suites if suites.tag == "testsuite" else suites.find("testsuite")
    assert suite is not None
    n = {k: int(suite.get(k, 0)) for k in ("tests", "failures", "errors", "skipped")}
    passed = n["tests"] - n["failures"] - n["errors"] - n["skipped"]
    skipped = f", {n['skipped']} skipped" if n["skipped"] else ""
    return f"{passed} pytest tests passed{skipped} in {float(suite.get('time', 0)):.0f} s"


def main(build: str, mcu: str) -> int:
    b = Path(build)
    lines = [(b / "test-c.txt").read_text().strip(), pytest_totals(b / "pytest.xml"),
             "MCU: budgets, symbols and the qemu scenario checked" if mcu == "mcu"
             else "MCU: skipped (no arm-none-eabi-gcc; CI=true makes this an error)"]
    print("== make test passed")
    for line in lines:
        print("   " + line)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
