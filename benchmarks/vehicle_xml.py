"""Time and memory of reading hostile or large vehicle XML files (issue 25).

Each case runs ``load_vehicle`` in a fresh child process and reports its wall time and
the growth of the child's peak resident memory (after the imports):

* a billion-laughs file (nine levels of ten entities): refused at the first declaration;
* vehicles of 80 k, 240 k (2.6 MB, the issue's case) and 320 k short lines: parse time
  in proportion to the size;
* the X15 bundled with JSBSim, for scale.

    .venv/bin/python benchmarks/vehicle_xml.py [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

PROBE = r"""
import json, resource, sys, time
from vairdata.aero import load_vehicle
from vairdata.errors import InputError
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
try:
    load_vehicle(sys.argv[1], use_bundled=False)
    outcome = "read"
except InputError as exc:
    outcome = "refused: " + str(exc).split(": ", 1)[-1]
print(json.dumps({"seconds": time.perf_counter() - t, "memory_mb":
      (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024, "outcome": outcome}))
"""

VEHICLE = """<?xml version="1.0"?>
<fdm_config name="big">
  <metrics><wingarea unit="M2"> 10 </wingarea><wingspan unit="M"> 5 </wingspan>
    <chord unit="M"> 2 </chord></metrics>
  <mass_balance><emptywt unit="KG"> 500 </emptywt></mass_balance>
  <aerodynamics>
    <axis name="LIFT"><function name="aero/coefficient/CL"><description>
FILLER</description><product>
      <property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><value>0.3</value>
    </product></function></axis>
  </aerodynamics>
</fdm_config>
"""


def laughs() -> str:
    text = '<?xml version="1.0"?>\n<!DOCTYPE fdm_config [\n <!ENTITY lol "lol">\n'
    for i in range(1, 10):
        text += f' <!ENTITY lol{i} "' + f"&{'lol' if i == 1 else f'lol{i - 1}'};" * 10 + '">\n'
    return text + ']>\n<fdm_config name="x"><metrics>&lol9;</metrics></fdm_config>\n'


def run(path: str) -> dict[str, object]:
    out = subprocess.run([sys.executable, "-c", PROBE, path], capture_output=True, text=True, check=True)
    return dict(json.loads(out.stdout))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows: dict[str, dict[str, object]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "laughs.xml"
        p.write_text(laughs())
        rows["billion laughs"] = run(str(p))
        for n in (80_000, 240_000, 320_000):
            p = Path(tmp) / f"lines{n}.xml"
            p.write_text(VEHICLE.replace("FILLER", "a short line\n" * n))
            rows[f"{n // 1000} k lines ({p.stat().st_size / 1e6:.1f} MB)"] = run(str(p))
    rows["X15 (JSBSim)"] = run("X15")
    for name, r in rows.items():
        print(f"{name:28s} {float(r['seconds']):7.3f} s {float(r['memory_mb']):7.1f} MB  {r['outcome']}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
