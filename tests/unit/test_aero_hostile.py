"""Hostile vehicle files: entity expansion, quadratic parsing, recursion, bad models, paths.

Each case is refused as bad input (:class:`InputError`, one line naming the file and the
function or element), never a RecursionError, a hang or NaN coefficients
(docs/reliability.md, "Vehicle files"). The command-line side (exit status 2, one line,
nothing written) is in tests/integration/test_reliability_hostile.py.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from test_aero_import import MINIMAL

from vairdata.aero import AeroState, load_vehicle
from vairdata.aero.expr import MAX_DEPTH, Const, FuncRef, GraphError, Op, check_graph
from vairdata.aero.validate import check_finite, states
from vairdata.aero.xmlsource import MAX_XML_DEPTH, parse_xml
from vairdata.errors import InputError


def write(tmp_path: Path, body: str, functions: str = "", name: str = "mini.xml") -> Path:
    """MINIMAL with ``body`` in the LIFT product and ``functions`` before the LIFT axis."""
    text = MINIMAL.replace("BODY", body).replace('<axis name="LIFT">', functions + '<axis name="LIFT">')
    p = tmp_path / name
    p.write_text(text)
    return p


def refused(path: Path, *words: str) -> InputError:
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg, msg
    for w in words:
        assert w in msg, msg
    return info.value


def billion_laughs(levels: int = 9) -> str:
    text = '<?xml version="1.0"?>\n<!DOCTYPE fdm_config [\n <!ENTITY lol "lol">\n'
    for i in range(1, levels + 1):
        prev = "lol" if i == 1 else f"lol{i - 1}"
        text += f' <!ENTITY lol{i} "' + f"&{prev};" * 10 + '">\n'
    return text + ']>\n<fdm_config name="x"><metrics>&lol9;</metrics></fdm_config>\n'


# ------------------------------------------------------------------ the XML parser
def test_billion_laughs_refused_at_the_declaration(tmp_path: Path) -> None:
    p = tmp_path / "laughs.xml"
    p.write_text(billion_laughs())
    start = time.process_time()
    err = refused(p, "line 3", "entity 'lol'")
    assert time.process_time() - start < 1.0
    assert err.field is None


@pytest.mark.parametrize(
    "doctype, words",
    [
        ('<!DOCTYPE x [ <!ENTITY xxe SYSTEM "file:///etc/passwd"> ]>', ("entity 'xxe'",)),
        ('<!DOCTYPE x [ <!ENTITY % p SYSTEM "http://example.invalid/p.dtd"> %p; ]>',
         ("parameter entity 'p'",)),
        ('<!DOCTYPE x [ <!ENTITY u SYSTEM "x.bin" NDATA gif> ]>', ("entity 'u'",)),
    ],
)
def test_external_parameter_and_unparsed_entities_refused(
    tmp_path: Path, doctype: str, words: tuple[str, ...]
) -> None:
    p = tmp_path / "ent.xml"
    good = MINIMAL.replace("BODY", "<value>1</value>")
    p.write_text(good.replace("<fdm_config", doctype + "\n<fdm_config", 1))
    refused(p, *words)


def test_external_dtd_never_fetched(tmp_path: Path) -> None:
    """A DOCTYPE with an external subset (no entity declared) parses; the DTD is not read."""
    secret = tmp_path / "secret.dtd"
    secret.write_text('<!ENTITY leak "LEAKED">')
    p = tmp_path / "dtd.xml"
    p.write_text(MINIMAL.replace("BODY", "<value>1</value>").replace(
        "<fdm_config", f'<!DOCTYPE fdm_config SYSTEM "{secret}">\n<fdm_config', 1))
    v = load_vehicle(p)
    assert v.reference_area_m2 > 0


def test_parse_time_linear_in_size(tmp_path: Path) -> None:
    """The text of an element in many pieces (one per line) is joined once: 4x the lines take
    about 4x the time, not 16x (the quadratic ``text +=`` took 5.6 s / 49.7 s for 80k / 320k
    lines). Compared as a ratio of process times, not against a wall-clock figure."""

    def parse_seconds(n: int) -> float:
        p = tmp_path / f"lines{n}.xml"
        p.write_text("<fdm_config><metrics>" + "x\n" * n + "</metrics></fdm_config>")
        best = np.inf
        for _ in range(3):
            t = time.process_time()
            root = parse_xml(p)
            best = min(best, time.process_time() - t)
        assert len(root.find("metrics").text) == 2 * n  # type: ignore[union-attr]
        return best

    small, large = parse_seconds(100_000), parse_seconds(400_000)
    assert large < 10.0 * max(small, 1e-3)


def test_nesting_deeper_than_the_limit_refused(tmp_path: Path) -> None:
    p = tmp_path / "deep.xml"
    n = MAX_XML_DEPTH + 10
    p.write_text("<fdm_config>" + "<a>" * n + "</a>" * n + "</fdm_config>")
    refused(p, "nested deeper")


def test_special_and_missing_files(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.xml"
    os.mkfifo(fifo)
    start = time.monotonic()
    refused(fifo, "not a regular file")
    assert time.monotonic() - start < 5.0
    missing = tmp_path / "missing.xml"
    with pytest.raises(InputError):
        load_vehicle(missing)


# ------------------------------------------------------------------ file= references
AERO_FILE = MINIMAL.replace("<aerodynamics>", '<aerodynamics file="REF"/>\n<unused>').replace(
    "</aerodynamics>", "</unused>")


def test_aerodynamics_file_outside_the_folder_refused(tmp_path: Path) -> None:
    outside = tmp_path / "outside.xml"
    outside.write_text('<aerodynamics><axis name="LIFT"><function name="x"><product>'
                       "<property>aero/qbar-psf</property><value>1</value></product></function></axis>"
                       "</aerodynamics>")
    folder = tmp_path / "aircraft"
    folder.mkdir()
    for ref in ("../outside", "../outside.xml", str(outside)):
        p = folder / "mini.xml"
        p.write_text(AERO_FILE.replace("REF", ref))
        refused(p, "outside the aircraft's folder")


def test_missing_and_unreadable_aerodynamics_file_same_message(tmp_path: Path) -> None:
    p = tmp_path / "mini.xml"
    p.write_text(AERO_FILE.replace("REF", "aero"))
    missing = refused(p, "not found or not readable")
    (tmp_path / "aero.xml").mkdir()  # not a regular file: unreadable as XML
    unreadable = refused(p, "not found or not readable")
    assert missing.reason == unreadable.reason


def test_aerodynamics_file_inside_the_folder_read(tmp_path: Path) -> None:
    (tmp_path / "Systems").mkdir()
    (tmp_path / "Systems" / "aero.xml").write_text(
        '<aerodynamics><axis name="LIFT"><function name="aero/coefficient/CL"><product>'
        "<property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><value>0.3</value>"
        "</product></function></axis></aerodynamics>")
    p = tmp_path / "mini.xml"
    p.write_text(AERO_FILE.replace("REF", "Systems/aero"))
    v = load_vehicle(p)
    c, _ = v.native_coefficients(AeroState(*(np.zeros(1) + x for x in (0.1, 0, 0.5, 150, 1000, 0, 0, 0))),
                                 representation="table")
    assert c[0, 2] == pytest.approx(0.3)


# ------------------------------------------------------------------ the function graph
def test_self_reference_refused_naming_the_function(tmp_path: Path) -> None:
    p = write(tmp_path, "<property>aero/function/f</property>",
              '<function name="aero/function/f"><product><value>2</value>'
              "<property>aero/function/f</property></product></function>")
    err = refused(p, "'aero/function/f'", "refers to itself")
    assert err.field == "function"


def test_mutual_reference_refused(tmp_path: Path) -> None:
    p = write(tmp_path, "<property>aero/function/f</property>",
              '<function name="aero/function/f"><property>aero/function/g</property></function>'
              '<function name="aero/function/g"><sum><value>1</value><property>aero/function/f</property>'
              "</sum></function>")
    refused(p, "refers to itself", "aero/function/f -> aero/function/g -> aero/function/f")


def test_reference_through_a_table_input_cycle_refused(tmp_path: Path) -> None:
    p = write(tmp_path, "<property>aero/function/f</property>",
              '<function name="aero/function/f"><table><independentVar>aero/function/f</independentVar>'
              "<tableData>0 1\n1 2</tableData></table></function>")
    refused(p, "refers to itself")


def test_deep_operation_nesting_refused(tmp_path: Path) -> None:
    n = MAX_DEPTH + 20
    p = write(tmp_path, "<sum>" * n + "<value>1</value>" + "</sum>" * n)
    refused(p, "nested deeper than", "aero/coefficient/CL")


def test_long_reference_chain_refused(tmp_path: Path) -> None:
    n = 3 * MAX_DEPTH
    chain = "".join(f'<function name="aero/function/f{i}"><property>aero/function/f{i + 1}</property>'
                    "</function>" for i in range(n))
    chain += f'<function name="aero/function/f{n}"><value>1</value></function>'
    p = write(tmp_path, "<property>aero/function/f0</property>", chain)
    refused(p, "nested deeper than", "aero/function/f")


def test_moderate_depth_accepted(tmp_path: Path) -> None:
    chain = "".join(f'<function name="aero/function/f{i}"><sum><value>0.01</value>'
                    f"<property>aero/function/f{i + 1}</property></sum></function>" for i in range(20))
    chain += '<function name="aero/function/f20"><value>0.1</value></function>'
    p = write(tmp_path, "<property>aero/function/f0</property>", chain)
    v = load_vehicle(p)
    c, _ = v.native_coefficients(AeroState(*(np.zeros(1) + x for x in (0.1, 0, 0.5, 150, 1000, 0, 0, 0))),
                                 representation="table")
    assert c[0, 2] == pytest.approx(0.3)


def test_check_graph_depths_and_errors() -> None:
    fs = {"a": Op("sum", (Const(1.0), FuncRef("b"))), "b": Const(2.0)}
    assert check_graph(fs, {}) == {"b": 1, "a": 3}  # sum -> reference -> constant
    with pytest.raises(GraphError, match=r"'c'.*not defined"):
        check_graph({"a": FuncRef("c")}, {})
    with pytest.raises(GraphError) as info:
        check_graph({"a": FuncRef("b"), "b": FuncRef("a")}, {})
    assert info.value.function in ("a", "b")


# ------------------------------------------------------------------ non-finite models
@pytest.mark.parametrize(
    "body, where",
    [
        ("<quotient><value>1</value><value>0</value></quotient>", ""),  # a constant zero
        ("<quotient><value>1</value><property>aero/alpha-deg</property></quotient>", "alpha=0 deg"),
        ("<quotient><value>1</value><property>fcs/elevator-pos-rad</property></quotient>",
         "delta_elevator=0"),
        ("<ln><property>aero/alpha-rad</property></ln>", "alpha="),
        ("<sqrt><property>aero/beta-rad</property></sqrt>", "beta="),
        ("<value>nan</value>", ""),
        ("<value>1e400</value>", ""),
        ("<pow><property>velocities/mach</property><value>-3000</value></pow>", "mach="),
        ("<table><independentVar>aero/alpha-rad</independentVar><tableData>0 1\n1 nan</tableData></table>",
         ""),
    ],
)
def test_non_finite_model_is_bad_input(tmp_path: Path, body: str, where: str) -> None:
    p = write(tmp_path, body)
    err = refused(p, where)
    assert ("not finite" in err.reason) or ("non-finite" in err.reason), err.reason


def test_non_finite_model_named_by_the_innermost_function(tmp_path: Path) -> None:
    p = write(tmp_path, "<property>aero/function/ratio</property>",
              '<function name="aero/function/ratio"><quotient><value>1</value>'
              "<difference><property>velocities/mach</property><value>1.2</value></difference>"
              "</quotient></function>")
    err = refused(p, "mach=1.2")
    assert err.field == "aero/function/ratio"


def test_states_cover_table_breakpoints_and_zero(tmp_path: Path) -> None:
    p = write(tmp_path, "<table><independentVar>aero/alpha-deg</independentVar>"
              "<tableData>-7 1\n3 2\n33 1</tableData></table>")
    v = load_vehicle(p)
    st = states(v)
    for deg in (-7.0, -2.0, 0.0, 3.0, 33.0):
        assert np.any(np.isclose(st["alpha"], np.deg2rad(deg)))
    assert np.all(st["mach"] > 0) and np.all(np.isfinite(st["tas"]))
    check_finite(v, p)  # a good model passes


def test_bundled_x15_passes() -> None:
    load_vehicle("X15")
    load_vehicle("X15", use_bundled=False)


# ------------------------------------------------------------------ ADB files (.nc)
def _adb_file(tmp_path: Path, edit: Callable[[xr.Dataset], None]) -> Path:
    from vairdata.aero.adb_file import to_dataset

    v = load_vehicle(write(tmp_path, "<table><independentVar>aero/alpha-rad</independentVar>"
                                     "<tableData>0 1\n1 2</tableData></table>"))
    ds = to_dataset(v)
    edit(ds)
    path = tmp_path / "edited_adb.nc"
    ds.to_netcdf(path)
    return path


def test_adb_with_a_cycle_refused(tmp_path: Path) -> None:
    def cycle(ds: xr.Dataset) -> None:
        functions = json.loads(ds.attrs["functions"])
        name = next(iter(functions))
        functions[name] = {"op": "sum", "args": [1.0, {"ref": name}]}
        ds.attrs["functions"] = json.dumps(functions)

    path = _adb_file(tmp_path, cycle)
    with pytest.raises(InputError, match="refers to itself") as info:
        load_vehicle(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("levels", [MAX_DEPTH + 50, 3000])  # 3000: past json's own recursion limit
def test_adb_with_deep_expressions_refused(tmp_path: Path, levels: int) -> None:
    def deep(ds: xr.Dataset) -> None:
        name = next(iter(json.loads(ds.attrs["functions"])))
        nested = '{"op": "abs", "args": [' * levels + "1.0" + "]}" * levels
        ds.attrs["functions"] = json.dumps({name: 0.0}).replace("0.0", nested)

    path = _adb_file(tmp_path, deep)
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_adb_with_a_nan_table_value_refused(tmp_path: Path) -> None:
    def nan(ds: xr.Dataset) -> None:
        var = next(v for v in ds.data_vars if str(v).startswith("table_"))
        ds[var].values[...] = np.nan

    with pytest.raises(InputError, match="non-finite"):
        load_vehicle(_adb_file(tmp_path, nan))
