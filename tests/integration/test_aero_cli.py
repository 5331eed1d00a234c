"""`vairdata adb build` and `vairdata adb check`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vairdata.cli.main import main

AIRCRAFT = """<?xml version="1.0"?>
<fdm_config name="tiny">
  <metrics>
    <wingarea unit="FT2"> 100 </wingarea>
    <wingspan unit="FT"> 20 </wingspan>
    <chord unit="FT"> 5 </chord>
  </metrics>
  <mass_balance><emptywt unit="LBS"> 1000 </emptywt></mass_balance>
  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/coefficient/CLa">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/alpha-rad</property>
          <table>
            <independentVar>velocities/mach</independentVar>
            <tableData>
              0.0 4.0
              0.5 4.2
              0.9 5.0
              1.2 3.0
            </tableData>
          </table>
        </product>
      </function>
    </axis>
    <axis name="DRAG">
      <function name="aero/coefficient/CD0">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <value>0.03</value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
"""


def _run(argv: list[str]) -> int:
    try:
        main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_build_then_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    xml = tmp_path / "tiny.xml"
    xml.write_text(AIRCRAFT)
    out = tmp_path / "tiny.nc"
    assert _run(["adb", "build", "--vehicle", str(xml), "--out", str(out)]) == 0
    assert out.is_file()
    assert "CLa" in capsys.readouterr().out
    assert _run(["adb", "check", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["vehicle"] == "tiny"
    assert res["within_target"] and res["worst_rms"] <= 0.01
    assert [r["table"] for r in res["surrogate"]] == ["CLa"]
    assert "jsbsim" not in res  # not a JSBSim aircraft tree
    # refusing to overwrite is bad input (exit 2)
    assert _run(["adb", "build", "--vehicle", str(xml), "--out", str(out)]) == 2


def test_check_compares_with_jsbsim(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from vairdata.aero import bundled_adb_path

    shipped = bundled_adb_path("X15")
    if not shipped.is_file():
        pytest.skip("shipped X15 ADB not built")
    assert _run(["adb", "check", str(shipped), "--json", "--states", "40"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["jsbsim"]["table"]["max_rel_error"] < 1e-6
    assert set(res["jsbsim"]) >= {"table", "spline", "surrogate"}
    assert _run(["adb", "check", str(shipped), "--states", "5"]) == 0
    text = capsys.readouterr().out
    assert "worst tables" in text and "agreement with JSBSim" in text


def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(["adb", "check", str(tmp_path / "missing.nc")]) == 2
    bad = tmp_path / "bad.xml"
    bad.write_text(AIRCRAFT.replace("<value>0.03</value>", "<banana/>"))
    assert _run(["adb", "build", "--vehicle", str(bad), "--out", str(tmp_path / "b.nc")]) == 2
    err = capsys.readouterr().err
    assert "banana" in err and "bad.xml" in err and "line" in err
    assert _run(["adb", "build", "--vehicle", "NoSuchPlane", "--out", str(tmp_path / "c.nc")]) == 2
