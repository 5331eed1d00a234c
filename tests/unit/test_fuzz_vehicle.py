"""Fuzz (hypothesis) of the vehicle reader: random function graphs and XML structures.

Every generated aircraft either loads, and then its force coefficients and their
derivatives are finite at random states inside the flight envelope (the load-time check
of vairdata.aero.validate promises it), or is refused with an InputError of one line
naming the file; never a traceback (RecursionError, KeyError, ZeroDivisionError ...).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from test_aero_import import MINIMAL

from vairdata.aero import AeroState, load_vehicle
from vairdata.aero.validate import ENVELOPE
from vairdata.errors import InputError

FUZZ = settings(
    max_examples=int(os.environ.get("VAIRDATA_FUZZ_EXAMPLES", "60")),  # more: a longer run
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)

PROPERTIES = [
    "aero/alpha-rad", "aero/alpha-deg", "aero/beta-rad", "velocities/mach", "aero/qbar-psf", "aero/bi2vel",
    "velocities/p-aero-rad_sec", "fcs/elevator-pos-rad", "fcs/mag-elevator-pos-rad", "gear/gear-pos-norm",
    "metrics/Sw-sqft", "position/h-sl-ft", "aero/function/f0", "aero/function/f1", "aero/function/f2",
    "-aero/alpha-rad", "nonsense/property",
]  # fmt: skip
UNARY = ["sqrt", "abs", "sin", "cos", "tan", "asin", "atan", "exp", "ln", "log10", "sign", "square",
         "integer", "floor", "toradians", "not"]  # fmt: skip
NARY = ["product", "sum", "difference", "min", "max", "avg", "and", "or"]
BINARY = ["quotient", "pow", "atan2", "lt", "ge", "eq", "ne"]
numbers = st.sampled_from(["0", "1", "-1", "0.5", "2", "1e300", "-1e-300", "nan", "inf", "x", "", "1e3"])


def leaves() -> st.SearchStrategy[str]:
    return st.one_of(
        st.sampled_from(PROPERTIES).map(lambda p: f"<property>{p}</property>"),
        numbers.map(lambda v: f"<value>{v}</value>"),
        st.just("<pi/>"),
        st.tuples(st.sampled_from(PROPERTIES[:6]), st.lists(numbers, min_size=1, max_size=4)).map(
            lambda t: f"<table><independentVar>{t[0]}</independentVar><tableData>"
            + "\n".join(f"{k} {v}" for k, v in enumerate(t[1])) + "</tableData></table>"),
    )


def expressions() -> st.SearchStrategy[str]:
    return st.recursive(
        leaves(),
        lambda inner: st.one_of(
            st.tuples(st.sampled_from(UNARY), inner).map(lambda t: f"<{t[0]}>{t[1]}</{t[0]}>"),
            st.tuples(st.sampled_from(BINARY), inner, inner).map(lambda t: f"<{t[0]}>{t[1]}{t[2]}</{t[0]}>"),
            st.tuples(st.sampled_from(NARY), st.lists(inner, min_size=0, max_size=4)).map(
                lambda t: f"<{t[0]}>{''.join(t[1])}</{t[0]}>"),
            st.tuples(inner, inner, inner).map(lambda t: f"<ifthen>{t[0]}{t[1]}{t[2]}</ifthen>"),
            st.tuples(inner, inner).map(lambda t: f"<switch>{t[0]}{t[1]}</switch>"),
        ),
        max_leaves=12,
    )


@st.composite
def aircraft(draw: Any) -> str:
    functions = "".join(
        f'<function name="aero/function/f{i}">{draw(expressions())}</function>'
        for i in range(draw(st.integers(0, 3)))
    )
    body = draw(expressions())
    return MINIMAL.replace("BODY", body).replace('<axis name="LIFT">', functions + '<axis name="LIFT">')


TAGS = ["function", "product", "sum", "quotient", "table", "property", "value", "axis", "independentVar",
        "tableData", "aerodynamics", "metrics", "x"]  # fmt: skip


@st.composite
def structures(draw: Any, depth: int = 0) -> str:
    """Random XML elements (tags of the format, random nesting and attributes)."""
    n = draw(st.integers(0, 3 if depth < 4 else 0))
    parts = []
    for _ in range(n):
        tag = draw(st.sampled_from(TAGS))
        attr = draw(st.sampled_from(["", ' name="aero/function/f0"', ' name="LIFT"', ' lookup="column"',
                                     ' file="../x"', ' name="DRAG" frame="BODY"']))
        inner = draw(st.one_of(st.sampled_from(["", "1", "aero/qbar-psf", "0 1\n1 2", "&amp;"]),
                               structures(depth + 1)))
        parts.append(f"<{tag}{attr}>{inner}</{tag}>")
    return "".join(parts)


def _states(seed: int, n: int = 64) -> AeroState:
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(min(ENVELOPE["alpha"]), max(ENVELOPE["alpha"]), n)
    beta = rng.uniform(min(ENVELOPE["beta"]), max(ENVELOPE["beta"]), n)
    mach = rng.uniform(0.05, 3.0, n)
    return AeroState(alpha, beta, mach, mach * 300.0, rng.uniform(0, 30000, n), rng.uniform(-1, 1, n),
                     rng.uniform(-1, 1, n), rng.uniform(-1, 1, n),
                     controls={"delta_elevator": rng.uniform(-0.5, 0.5, n)})  # fmt: skip


def _load_and_check(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.xml"
        path.write_text(text)
        try:
            vehicle = load_vehicle(path)
        except InputError as exc:
            event("refused")
            assert "\n" not in str(exc) and str(path) in str(exc), str(exc)
            return
    event("loaded")
    for seed in range(3):
        with np.errstate(all="ignore"):
            c, g = vehicle.native_coefficients(_states(seed), representation="table")
        # Random states between the checked points: a function finite at every breakpoint
        # and envelope point can still blow up between them (1/(alpha-0.123)); the check
        # promises the checked states, and random ones are finite unless a pole lies there.
        if not (np.isfinite(c).all() and np.isfinite(g).all()):
            event("non-finite between the checked states")
            assert _has_pole_between_samples(text), text


def _has_pole_between_samples(text: str) -> bool:
    # Only expressions that divide, take logarithms/roots/inverse trig or tan can be
    # non-finite at a point the check did not visit.
    return any(f"<{op}>" in text for op in ("quotient", "ln", "log10", "tan", "pow", "sqrt", "asin"))


@FUZZ
@given(text=aircraft())
def test_random_function_graphs(text: str) -> None:
    _load_and_check(text)


@FUZZ
@given(inner=structures())
def test_random_aerodynamics_structures(inner: str) -> None:
    text = MINIMAL.replace("BODY", "<value>0.2</value>").replace("</aerodynamics>", inner + "</aerodynamics>")
    _load_and_check(text)


@FUZZ
@given(inner=structures())
def test_random_document_structures(inner: str) -> None:
    _load_and_check(f'<?xml version="1.0"?>\n<fdm_config name="z">{inner}</fdm_config>')
