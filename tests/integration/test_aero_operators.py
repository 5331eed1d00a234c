"""Every function element the importer supports, checked against JSBSim itself.

A copy of the X15 gets an extra DRAG term built from the operators, property
forms and table shapes (1-D over degrees, 2-D, 3-D with sub-tables on different
breakpoints, a named pre-function); JSBSim's forces at random states are the
reference.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import jsbsim
import pytest

from vairdata.aero import load_vehicle
from vairdata.aero.jsbsim_check import compare_with_jsbsim

EXTRA_PRE_FUNCTION = """
        <function name="aero/function/kTest">
            <table>
                <independentVar>velocities/mach</independentVar>
                <tableData>
                    0.0  1.0
                    1.0  1.2
                    3.0  0.8
                </tableData>
            </table>
        </function>
"""

EXTRA_DRAG_TERM = """
            <function name="aero/coefficient/CDtest">
                <description>every supported element at once</description>
                <product>
                    <property>aero/qbar-psf</property>
                    <property>metrics/Sw-sqft</property>
                    <property>aero/function/kTest</property>
                    <sum>
                        <value>0.01</value>
                        <difference>
                            <abs><property>aero/beta-rad</property></abs>
                            <v>0.001</v>
                        </difference>
                        <quotient><property>aero/alpha-rad</property><value>7.0</value></quotient>
                        <product><v>0.002</v><pow><property>velocities/mach</property><v>1.5</v></pow></product>
                        <product>
                            <value>0.01</value>
                            <sin><property>aero/alpha-rad</property></sin>
                            <cos><property>aero/beta-rad</property></cos>
                        </product>
                        <product><v>0.01</v><tan><property>aero/alpha-rad</property></tan></product>
                        <min><property>aero/alpha-rad</property><value>0.05</value></min>
                        <max><property>aero/mag-beta-rad</property><value>0.02</value></max>
                        <ifthen>
                            <lt><property>aero/alpha-deg</property><value>5</value></lt>
                            <value>0.003</value>
                            <value>-0.002</value>
                        </ifthen>
                        <ifthen>
                            <and>
                                <gt><property>velocities/mach</property><value>1</value></gt>
                                <not><le><property>aero/beta-deg</property><value>-2</value></le></not>
                            </and>
                            <value>0.001</value>
                            <value>0.0</value>
                        </ifthen>
                        <product><v>0.001</v><or>
                            <ge><property>aero/alpha-rad</property><v>0.1</v></ge>
                            <eq><property>aero/alpha-rad</property><v>0.0</v></eq>
                        </or></product>
                        <table>
                            <independentVar>aero/alpha-deg</independentVar>
                            <tableData>
                                -10  0.01
                                  0  0.00
                                 10  0.02
                                 20  0.05
                            </tableData>
                        </table>
                        <t>
                            <independentVar lookup="row">aero/beta-deg</independentVar>
                            <independentVar lookup="column">velocities/mach</independentVar>
                            <tableData>
                                       0.5    2.0
                                -10    0.01   0.02
                                  0    0.00   0.005
                                 10    0.01   0.03
                            </tableData>
                        </t>
                        <table>
                            <independentVar lookup="row">aero/alpha-rad</independentVar>
                            <independentVar lookup="column">aero/beta-rad</independentVar>
                            <independentVar lookup="table">velocities/mach</independentVar>
                            <tableData breakPoint="0.5">
                                        -0.1    0.1
                                -0.1    0.001   0.002
                                 0.3    0.010   0.004
                            </tableData>
                            <tableData breakPoint="2.5">
                                        -0.05   0.0   0.08
                                 0.0    0.003   0.0   0.001
                                 0.1    0.006   0.002 0.003
                                 0.2    0.004   0.001 0.009
                            </tableData>
                        </table>
                        <product>
                            <property>fcs/elevator-pos-rad</property>
                            <property>aero/ci2vel</property>
                            <value>0.5</value>
                        </product>
                        <product><value>0.3</value><property>fcs/mag-rudder-pos-rad</property></product>
                        <todegrees><product><property>aero/beta-rad</property><value>0.001</value></product></todegrees>
                        <toradians><property>aero/alpha-deg</property></toradians>
                        <product><value>0.01</value><atan><property>aero/alpha-rad</property></atan></product>
                        <product><value>0.01</value><atan2>
                            <property>aero/beta-rad</property><property>aero/alpha-rad</property>
                        </atan2></product>
                        <product><value>0.001</value><sqrt><property>velocities/mach</property></sqrt></product>
                        <product><value>0.001</value><exp><property>aero/alpha-rad</property></exp></product>
                        <product><value>0.001</value><ln><property>velocities/mach</property></ln></product>
                        <product><value>0.001</value><property>velocities/vt-fps</property>
                            <property>aero/bi2vel</property></product>
                        <product><value>0.0001</value><property>velocities/q-rad_sec</property></product>
                        <interpolate1d>
                            <property>velocities/mach</property>
                            <value>0.5</value> <value>0.0</value>
                            <value>2.0</value> <value>0.01</value>
                        </interpolate1d>
                        <product><value>1e-7</value><property>position/h-sl-ft</property></product>
                        <product><value>0.002</value><property>-aero/alpha-rad</property></product>
                    </sum>
                </product>
            </function>
"""


@pytest.fixture(scope="module")
def ops_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A JSBSim root with an X15 copy carrying the extra functions."""
    real = Path(jsbsim.get_default_root_dir())
    root = tmp_path_factory.mktemp("jsbsim_root")
    for sub in ("engine", "systems", "scripts"):
        if (real / sub).exists():
            os.symlink(real / sub, root / sub)
    ac = root / "aircraft" / "X15ops"
    ac.mkdir(parents=True)
    for f in (real / "aircraft" / "X15").glob("*.xml"):
        if f.name != "X15.xml":
            shutil.copy(f, ac / f.name)
    text = (real / "aircraft" / "X15" / "X15.xml").read_text()
    text = text.replace("<aerodynamics>", "<aerodynamics>" + EXTRA_PRE_FUNCTION, 1)
    text = text.replace('<axis name="DRAG">', '<axis name="DRAG">' + EXTRA_DRAG_TERM, 1)
    (ac / "X15ops.xml").write_text(text)
    return root


def test_every_operator_reproduces_jsbsim(ops_root: Path) -> None:
    vehicle = load_vehicle(ops_root / "aircraft" / "X15ops" / "X15ops.xml")
    assert "aero/coefficient/CDtest" in {t["name"] for t in vehicle.terms}
    assert "delta_rudder" in vehicle.control_names
    res = compare_with_jsbsim(
        vehicle, "X15ops", n=300, seed=11, representations=("table",), root_dir=str(ops_root)
    )
    assert res["table"]["max_rel_error"] < 1e-6, res


def test_the_extra_term_matters(ops_root: Path) -> None:
    """The comparison above could not pass by ignoring the new term."""
    with_term = load_vehicle(ops_root / "aircraft" / "X15ops" / "X15ops.xml")
    without = load_vehicle("X15", use_bundled=False)
    res = compare_with_jsbsim(
        without, "X15ops", n=50, seed=11, representations=("table",), root_dir=str(ops_root)
    )
    assert res["table"]["max_rel_error"] > 1e-3
    assert len(with_term.tables) == len(without.tables) + 4  # kTest, 1-D, 2-D, 3-D
