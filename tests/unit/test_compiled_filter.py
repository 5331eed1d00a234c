"""The compiled filter against the numpy oracle (tests/oracle) and FilterPy, at run time.

Every comparison runs the reference code *now* (the oracle's ``VadEkf`` / ``run_ekf``,
``Vehicle.force_coefficients``, FilterPy's ``ExtendedKalmanFilter``): a change of the
compiled step that the oracle does not follow fails here. Tolerances: states to 1e-9 of
max(|x|, sigma), covariances to 1e-9 of sqrt(P_ii P_jj) (relative to the scale of each entry).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from oracle.filter import VadEkf
from oracle.filter import run_ekf as run_oracle
from oracle.model import VehicleAero, step_inputs
from vairdata.aero import AeroState, load_vehicle
from vairdata.aero.expr import Const, FuncRef, Leaf, Op, TableRef
from vairdata.aero.tables import GridTable
from vairdata.aero.vehicle import TableEntry, vehicle_from_parts
from vairdata.errors import InputError
from vairdata.estimation.aero_program import compile_vehicle, force_coefficients
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.inputs import FlightInputs, prepare_inputs
from vairdata.estimation.run import CompiledModel, EkfRun, input_matrix, prior, run_filter

TOL = 1e-9
BASELINE = Path(__file__).resolve().parents[2] / "benchmarks" / "filterpy_baseline.py"


@pytest.fixture(scope="module")
def flight() -> Any:
    from vairdata.simulation.simulate import simulate

    return simulate("dtft1", seed=1)


@pytest.fixture(scope="module")
def vehicle() -> Any:
    return load_vehicle("X15")


@pytest.fixture(scope="module")
def forecast(flight: Any) -> Any:
    from vairdata.atmosphere.forecast_field import GridForecastField

    return GridForecastField.from_grid(flight.forecast_grid)


def _central_difference(x: np.ndarray, out: np.ndarray, force: Any, *fargs: Any) -> np.ndarray:
    """Central differences of a compiled force ``force(x, *fargs)`` that writes its value into
    ``out``: the (3, n) Jacobian, step ``1e-5 max(1, |x_j|)``."""
    num = np.empty((out.shape[0], x.shape[0]))
    for j in range(x.shape[0]):
        h = 1e-5 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        force(xp, *fargs)
        f_plus = out.copy()
        force(xm, *fargs)
        num[:, j] = (f_plus - out) / (2 * h)
    return num


def _inputs(flight: Any, forecast: Any, vehicle: Any, cfg: FilterConfig) -> FlightInputs:
    return prepare_inputs(flight.flight, forecast, vehicle, cfg)


def _max_errors(run: EkfRun, ref: EkfRun) -> tuple[float, float]:
    return _errors(run.x, run.P, ref.x, ref.P)


def _errors(x: np.ndarray, P: np.ndarray, x_ref: np.ndarray, P_ref: np.ndarray) -> tuple[float, float]:
    var = np.clip(np.diagonal(P_ref, axis1=1, axis2=2), 1e-300, None)
    sd = np.sqrt(var)
    ex = np.abs(x - x_ref) / np.maximum(np.abs(x_ref), sd)
    eP = np.abs(P - P_ref) / np.sqrt(var[:, :, None] * var[:, None, :])
    return float(ex.max()), float(eP.max())


def _both(
    flight: Any, forecast: Any, vehicle: Any, cfg: FilterConfig, n: int | None = None, edit: Any = None,
    keep: bool = False,
) -> tuple[EkfRun, EkfRun]:  # fmt: skip
    """(compiled, oracle) forward passes over the first n samples, measurements edited by ``edit``."""
    inp = _inputs(flight, forecast, vehicle, cfg)
    sl = slice(0, n)
    v_meas, f_meas = inp.v_meas[sl].copy(), inp.f_meas[sl].copy()
    if edit is not None:
        edit(v_meas, f_meas)
    ekf = VadEkf(cfg, VehicleAero(vehicle, cfg.representation), inp.wind_sigma, inp.wind_scale_m)
    ref = run_oracle(ekf, inp.time[sl], step_inputs(inp)[sl], v_meas, f_meas, inp.turb_sigma[sl], keep)
    model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
    U = input_matrix(inp, model.control_names)[sl]
    fast = run_filter(model, inp.time[sl], U, v_meas, f_meas, keep)
    return fast, ref


def _assert_same(fast: EkfRun, ref: EkfRun) -> None:
    ex, eP = _max_errors(fast, ref)
    assert ex < TOL and eP < TOL, (ex, eP)
    np.testing.assert_array_equal(fast.quality, ref.quality)
    np.testing.assert_allclose(fast.nis, ref.nis, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(fast.innovation, ref.innovation, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("representation", ["table", "surrogate"])
def test_aero_program_reproduces_vehicle(vehicle: Any, representation: str, rng: np.random.Generator) -> None:
    prog = compile_vehicle(vehicle, representation)
    n = 60
    a, b, m = rng.uniform(-0.3, 0.5, n), rng.uniform(-0.1, 0.1, n), rng.uniform(0.05, 3.0, n)
    alt = rng.uniform(-500, 35000, n)
    ctl = rng.uniform(-0.4, 0.4, (n, len(vehicle.control_names)))
    s = AeroState(
        alpha=a,
        beta=b,
        mach=m,
        tas=m * 300,
        altitude=alt,
        p=rng.normal(0, 0.1, n),
        q=rng.normal(0, 0.1, n),
        r=rng.normal(0, 0.1, n),
        controls={c: ctl[:, j] for j, c in enumerate(vehicle.control_names)},
    )
    co = vehicle.force_coefficients(s, representation)
    for k in range(n):
        out = force_coefficients(prog, a[k], b[k], m[k], m[k] * 300, alt[k], s.p[k], s.q[k], s.r[k], ctl[k])
        ref = np.stack([co.c_body[k], co.d_alpha[k], co.d_beta[k], co.d_mach[k], co.d_tas[k]])
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def _operator_vehicle(frame: str) -> Any:
    """A small ADB exercising the operators, tables of 1-3 inputs and the C_L^2 feedback."""
    rng = np.random.default_rng(3)
    bp_m = np.array([0.2, 0.8, 1.0, 1.2, 2.0])
    bp_a = np.radians([-10.0, 0.0, 10.0, 20.0])
    bp_h = np.array([0.0, 10000.0, 20000.0])
    tables = {
        "t1": TableEntry((Leaf("mach"),), GridTable([bp_m], rng.normal(size=5)), "t", ["mach"]),
        "t2": TableEntry(
            (Leaf("alpha"), Leaf("mach")),
            GridTable([bp_a, bp_m], rng.normal(size=(4, 5))),
            "t",
            ["alpha", "mach"],
        ),
        "t3": TableEntry(
            (Leaf("alpha"), Leaf("ctrl:delta_elevator"), Leaf("altitude")),
            GridTable([bp_a, np.array([-0.3, 0.0, 0.3]), bp_h], rng.normal(size=(4, 3, 3))),
            "t",
            ["alpha", "delta_elevator", "altitude"],
        ),
    }
    q = Leaf("qbar")

    def op(name: str, *args: Any) -> Op:
        return Op(name, tuple(args))

    lift = op(
        "sum",
        TableRef("t2"),
        op("product", Leaf("alpha"), op("sin", Leaf("mach"))),
        op("quotient", Leaf("ci2vel"), Const(3.0)),
    )
    lift2 = op(
        "ifthen", op("lt", Leaf("mach"), Const(1.0)), TableRef("t3"), op("pow", Leaf("mach"), Const(0.5))
    )
    drag = op(
        "product", op("max", TableRef("t1"), op("square", Leaf("beta"))), op("sum", Const(1.0), Leaf("clsq"))
    )
    drag2 = op(
        "product",
        op(
            "interpolate1d",
            Leaf("mach"),
            Const(0.5),
            Const(0.1),
            Const(1.5),
            Leaf("alpha"),
            Const(2.5),
            Const(0.3),
        ),
        op("abs", Leaf("w_aero", 0.01)),
    )
    side = op(
        "product",
        op(
            "difference",
            Leaf("beta", -1.2),
            op("atan2", Leaf("v_aero"), Leaf("u_aero")),
            op("min", Leaf("ctrl:delta_rudder"), Const(0.1)),
        ),
        op("exp", op("product", Leaf("bi2vel"), Leaf("p"))),
    )
    side2 = op(
        "avg",
        op("cos", Leaf("alpha")),
        op("sqrt", Leaf("mach")),
        op("switch", op("gt", Leaf("altitude"), Const(5000.0)), Const(0.2), Leaf("mach")),
    )
    functions = {
        "lift": op("product", q, Const(0.5), lift),
        "lift2": op("product", q, lift2),
        "drag": op("product", q, drag),
        "drag2": op("product", q, drag2),
        "side": op("product", q, side),
        "side2": op("product", q, FuncRef("aux")),
        "aux": side2,
    }
    terms = [
        {"name": "lift", "axis": 2},
        {"name": "lift2", "axis": 2},
        {"name": "drag", "axis": 0},
        {"name": "drag2", "axis": 0},
        {"name": "side", "axis": 1},
        {"name": "side2", "axis": 1},
    ]
    parts = {
        "name": "ops",
        "reference_area_m2": 2.0,
        "span_m": 3.0,
        "chord_m": 1.0,
        "mass_kg": 500.0,
        "force_frame": frame,
        "term_scale": 0.5,
        "terms": terms,
        "functions": functions,
        "controls": {"delta_elevator": "fcs/elevator-pos-rad", "delta_rudder": "fcs/rudder-pos-rad"},
        "others": {},
    }
    return vehicle_from_parts(parts, tables)


@pytest.mark.parametrize("frame", ["wind", "stability", "body", "axial_normal"])
def test_aero_program_operators_and_frames(frame: str, rng: np.random.Generator) -> None:
    v = _operator_vehicle(frame)
    assert v.uses_cl_squared
    for representation in ("table",):  # (the surrogate path: bundled X15 nets, above; no training here)
        prog = compile_vehicle(v, representation)
        for _ in range(25):
            a, b, m = rng.uniform(-0.3, 0.45), rng.uniform(-0.2, 0.2), rng.uniform(0.1, 2.2)
            alt, ctl = rng.uniform(0, 25000), rng.uniform(-0.4, 0.4, 2)
            p, q, r = rng.normal(0, 0.2, 3)
            s = AeroState(
                alpha=a,
                beta=b,
                mach=m,
                tas=m * 290,
                altitude=alt,
                p=p,
                q=q,
                r=r,
                controls={"delta_elevator": ctl[0], "delta_rudder": ctl[1]},
            )
            co = v.force_coefficients(s, representation)
            ref = np.stack([co.c_body[0], co.d_alpha[0], co.d_beta[0], co.d_mach[0], co.d_tas[0]])
            out = force_coefficients(prog, a, b, m, m * 290, alt, p, q, r, ctl)
            np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())


def test_compiled_filter_matches_oracle_on_dtft1(flight: Any, forecast: Any, vehicle: Any) -> None:
    """Default configuration (19 states, consider aero errors, table ADB), the whole flight."""
    fast, ref = _both(flight, forecast, vehicle, FilterConfig())
    _assert_same(fast, ref)
    assert fast.x.shape == ref.x.shape == (flight.flight.sizes["time"], 19)


@pytest.mark.parametrize(
    "changes",
    [
        {"aero_error": False, "representation": "surrogate"},
        {"representation": "surrogate"},
        {"aero_error_mode": "estimate", "coriolis": False},
        {"aero_error_mode": "consider", "aero_error_induced_drag": False},
        {"turbulence_severity": "light", "gate_probability": 0.0},
        {"jacobian_lowpass_s": 0.0},
        {"jacobian_lowpass_s": 0.05, "aero_error_mode": "estimate"},
        {"aero_error_mode": "partial,consider,partial", "aero_partial_weight": (0.3, 0.2, 0.3)},
        {"aero_error_mode": "estimate,consider,estimate", "wind_error_inflation": 1.4, "aero_scale_rw": 1e-3},
        {"linearise_at_prior": True},
        {"linearise_at_prior": True, "aero_error_mode": "estimate,consider,estimate",
         "jacobian_lowpass_s": 0.0},
    ],
)
def test_compiled_filter_matches_oracle_variants(
    flight: Any, forecast: Any, vehicle: Any, changes: dict[str, Any]
) -> None:
    fast, ref = _both(flight, forecast, vehicle, FilterConfig(**changes), n=1200)
    _assert_same(fast, ref)


def test_gates_divergence_and_missing_data_match_oracle(flight: Any, forecast: Any, vehicle: Any) -> None:
    def edit(v: np.ndarray, f: np.ndarray) -> None:
        f[300:430] += 5.0  # a long force outlier: gated, then the divergence recovery
        v[500] += 30.0  # one velocity outlier
        v[600:610] = np.nan  # missing groups
        f[700:705] = np.nan
        f[750:800, 1] = np.nan  # one accelerometer axis missing: the other two are used
        f[820:840, 0] = np.nan
        f[820:840, 2] = np.nan  # two missing: the one left

    fast, ref = _both(flight, forecast, vehicle, FilterConfig(), n=900, edit=edit)
    assert np.any(ref.quality & 2) and np.any(ref.quality & 16) and np.any(ref.quality & 8)
    assert np.any(ref.quality & 1)
    assert np.all(np.isfinite(ref.nis[750:800, 1])) and np.all(np.isfinite(ref.nis[820:840, 1]))
    _assert_same(fast, ref)
    # the same with the force fused before the velocity (a gated force sample still moves its
    # first-order posterior force with the velocity update)
    fast, ref = _both(flight, forecast, vehicle, FilterConfig(linearise_at_prior=True), n=900, edit=edit)
    assert np.any(ref.quality & 2) and np.any(ref.quality & 16) and np.any(ref.quality & 8)
    assert np.any(ref.quality & 1)
    assert np.all(np.isfinite(ref.nis[750:800, 1])) and np.all(np.isfinite(ref.nis[820:840, 1]))
    _assert_same(fast, ref)


def test_guard_against_the_basic_vad_matches_oracle(flight: Any, forecast: Any, vehicle: Any) -> None:
    """The guard (vairdata.estimation.guard) fires where the EKF's TAS leaves the basic VAD's by
    more than the threshold, re-opens the estimated aero-error states to their prior, flags
    the sample, and equals the oracle's vector-algebra formulation sample by sample."""
    cfg = FilterConfig(basic_guard_s=0.3, basic_guard_sigma=0.1)  # a hair trigger: it must fire

    def edit(v: np.ndarray, f: np.ndarray) -> None:
        f[:, 0] *= 1.03  # 3 % more drag than the ADB: the EKF's TAS moves away from the basic VAD's

    fast, ref = _both(flight, forecast, vehicle, cfg, n=1500, edit=edit)
    _assert_same(fast, ref)
    fired = np.flatnonzero(ref.quality & 128)
    assert fired.size >= 2
    sig = np.asarray(cfg.sigma_aero_scale)
    for a, w in enumerate(cfg.aero_update_weights):
        k = 16 + a
        if w > 0:  # re-opened to the prior, cross covariances cleared
            np.testing.assert_allclose(fast.P[fired, k, k], sig[a] ** 2, rtol=1e-12)
            others = np.delete(fast.P[fired, k, :], k, axis=1)
            assert np.all(others == 0.0)
    off, _ = _both(flight, forecast, vehicle, cfg.replace(basic_guard_s=0.0), n=1500, edit=edit)
    assert not np.any(off.quality & 128)


def test_aero_error_scales_never_turn_a_coefficient_round(flight: Any, forecast: Any, vehicle: Any) -> None:
    """A measured drag that turns into thrust (the x accelerometer's sign flipped after 2 s),
    with a wide k_x prior so that the force update can follow it: until 22 Dec 2026 k_x went
    to -1.77, the model's drag became a thrust growing with the dynamic pressure, and on the
    sgs126 glide slices of benchmarks/long_log.py the prediction then blew up to NaN while
    both measurements were gated. Now every update keeps ``1 + k >= 0``
    (``update.K_MIN``): k_x stops at -1, exactly, and the oracle agrees sample by sample."""
    from vairdata.estimation.update import K_MIN

    cfg = FilterConfig(sigma_aero_scale=(1.0, 0.1, 0.07))

    def edit(v: np.ndarray, f: np.ndarray) -> None:
        f[200:, 0] *= -1.0

    fast, ref = _both(flight, forecast, vehicle, cfg, n=1500, edit=edit)
    _assert_same(fast, ref)
    k_x = fast.x[:, 16]
    assert K_MIN == -1.0
    assert np.all(k_x >= K_MIN)
    assert np.count_nonzero(k_x == K_MIN) > 100  # the bound holds it, it is not just never reached
    assert np.all(np.isfinite(fast.x)) and np.all(np.isfinite(fast.P))


def test_compiled_filter_stores_what_the_smoother_needs(flight: Any, forecast: Any, vehicle: Any) -> None:
    fast, ref = _both(flight, forecast, vehicle, FilterConfig(aero_error=False), n=600, keep=True)
    assert _errors(fast.x_pred, fast.P_pred, ref.x_pred, ref.P_pred) < (TOL, TOL)
    np.testing.assert_allclose(fast.F, ref.F, rtol=1e-9, atol=1e-12)


@pytest.mark.skipif(
    importlib.util.find_spec("filterpy") is None or not BASELINE.is_file(), reason="filterpy (test extra)"
)
def test_filterpy_baseline_is_our_model(flight: Any, forecast: Any, vehicle: Any) -> None:
    """FilterPy's ExtendedKalmanFilter with our f, h, F, H, Q, R = the oracle = the compiled filter."""
    spec = importlib.util.spec_from_file_location("filterpy_baseline", BASELINE)
    assert spec is not None and spec.loader is not None
    fpb = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fpb)
    cfg = fpb.baseline_config()
    inp = _inputs(flight, forecast, vehicle, cfg)
    n = 800
    aero = VehicleAero(vehicle, cfg.representation)
    args = (inp.time[:n], step_inputs(inp)[:n], inp.v_meas[:n], inp.f_meas[:n], inp.turb_sigma[:n])
    ref = run_oracle(VadEkf(cfg, aero, inp.wind_sigma, inp.wind_scale_m), *args)
    x0, P0 = prior(cfg, inp.wind_sigma, inp.v_meas[0], float(inp.turb_sigma[0]))
    xs, Ps = fpb.run_filterpy(
        fpb.FilterPyBaseline(cfg, aero, inp.wind_sigma, inp.wind_scale_m), x0, P0, *args
    )
    assert _errors(xs, Ps, ref.x, ref.P) < (TOL, TOL)
    fast, _ = _both(flight, forecast, vehicle, cfg, n=n)
    assert _errors(fast.x, fast.P, xs, Ps) < (TOL, TOL)
    with pytest.raises(ValueError):
        fpb.FilterPyBaseline(FilterConfig(), None, np.ones(2), np.ones(2))


def test_unsupported_inputs_are_refused(vehicle: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(NotImplementedError):
        compile_vehicle(vehicle, "spline")
    with pytest.raises(InputError, match="representation"):
        FilterConfig(representation="spline")
    with pytest.raises(InputError, match="Vehicle"):
        CompiledModel(object(), FilterConfig(), np.ones(2), np.ones(2))
    # an ADB construct the compiled program lacks is bad input (one line), not an internal error
    import vairdata.estimation.aero_program as aero_program

    def lacking(*args: Any, **kwargs: Any) -> Any:
        raise NotImplementedError("operator 'foo' not supported by the compiled filter")

    monkeypatch.setattr(aero_program, "compile_vehicle", lacking)
    with pytest.raises(InputError, match="cannot compile this vehicle's aerodynamics: operator 'foo'"):
        CompiledModel(vehicle, FilterConfig(), np.ones(2), np.ones(2))
    # the retired settings: their one remaining value is accepted, any other is bad input
    assert FilterConfig.from_mapping({"force_jacobian": "mean-flow", "backend": "kernel"}) == FilterConfig()
    for key, value in (("force_iterations", 2), ("aero_error_form", "bias"), ("force_jacobian", "estimate"),
                       ("backend", "python")):  # fmt: skip
        with pytest.raises(InputError, match="retired"):
            FilterConfig.from_mapping({key: value})


@pytest.mark.slow
@pytest.mark.parametrize("representation", ["table", "surrogate"])
def test_compiled_filter_matches_oracle_on_dtft2(vehicle: Any, representation: str) -> None:
    """The longer mission (pull-up, alpha sweep, turns, slow-down), whole flight."""
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation.simulate import simulate

    r = simulate("dtft2", seed=1)
    fc = GridForecastField.from_grid(r.forecast_grid)
    fast, ref = _both(r, fc, vehicle, FilterConfig(representation=representation))
    _assert_same(fast, ref)


@pytest.mark.parametrize(("aero_error", "density_error"), [(False, False), (True, False), (True, True)])
def test_compiled_force_jacobian_matches_central_differences(
    flight: Any, forecast: Any, vehicle: Any, aero_error: bool, density_error: bool, rng: np.random.Generator
) -> None:
    """d f / d x of the compiled specific-force model (Eq. 12-19 with the aero-error,
    induced-drag and density-error terms) against central differences of the compiled force
    itself, on the X15's smooth surrogates, at random states along the flight."""
    from vairdata.estimation import state as st
    from vairdata.estimation.measurements.specific_force import specific_force

    cfg = FilterConfig(representation="surrogate", aero_error=aero_error, density_error=density_error)
    inp = _inputs(flight, forecast, vehicle, cfg)
    model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
    U = input_matrix(inp, model.control_names)
    _, aw, _ = model.scratch()
    n = model.n
    f, H, fp, dm = np.zeros(3), np.zeros((3, n)), np.zeros(3), np.zeros(3)
    for k in rng.choice(np.arange(500, U.shape[0]), 8, replace=False):
        x = np.zeros(n)
        x[st.VEL] = inp.v_meas[k] + rng.normal(0.0, 1.0, 3)
        x[st.WIND_ERR] = rng.normal(0.0, 2.0, 2)
        x[st.TURB] = rng.normal(0.0, 1.0, 5)
        if aero_error:
            x[st.AERO] = rng.normal(0.0, 0.08, 3)
        ir = model.settings.i_rho
        assert (ir == n - 1) if density_error else (ir == -1)
        if density_error:
            x[ir] = rng.normal(0.0, 0.1)
        args = (model.settings.n_aero, cfg.tas_min, model.prog, aw)
        specific_force(x, U[k], *args, f, H, True, ir, 0, 0.0, dm)
        num = _central_difference(x, fp, specific_force, U[k], *args, fp, H.copy(), False, ir, 0, 0.0, dm)
        specific_force(x, U[k], *args, f, H, True, ir, 0, 0.0, dm)
        np.testing.assert_allclose(H, num, rtol=1e-5, atol=1e-6 * np.max(np.abs(num)))
        if density_error:  # the force is the exact one times 1 + e_rho
            f0 = np.zeros(3)
            x0 = x.copy()
            x0[ir] = 0.0
            specific_force(x0, U[k], *args, f0, H.copy(), False, ir, 0, 0.0, dm)
            np.testing.assert_allclose(f, f0 * (1.0 + x[ir]), rtol=1e-12)


def test_compiled_force_jacobian_with_scaled_induced_drag(
    flight: Any, forecast: Any, vehicle: Any, rng: np.random.Generator
) -> None:
    """``aero_error_induced_drag_scaled``: the force is the additive form's plus
    ``k_x C_Di ((1 + k_z)^2 - 1)`` along the drag, and its Jacobian (the k_x and k_z columns
    change) matches central differences of the compiled force."""
    from vairdata.estimation import state as st
    from vairdata.estimation.aero_eval import SC_IND
    from vairdata.estimation.measurements.specific_force import specific_force

    cfg = FilterConfig(representation="surrogate", aero_error_induced_drag_scaled=True)
    assert not FilterConfig().aero_error_induced_drag_scaled
    inp = _inputs(flight, forecast, vehicle, cfg)
    model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
    assert model.settings.induced_scaled == 1
    U = input_matrix(inp, model.control_names)
    _, aw, _ = model.scratch()
    n = model.n
    f, H, fp, fm, f_add, dm = (np.zeros(3), np.zeros((3, n)), *(np.zeros(3) for _ in range(4)))
    args = (model.settings.n_aero, cfg.tas_min, model.prog, aw)
    moved = 0
    for k in rng.choice(np.arange(500, U.shape[0]), 8, replace=False):
        x = np.zeros(n)
        x[st.VEL] = inp.v_meas[k] + rng.normal(0.0, 1.0, 3)
        x[st.WIND_ERR] = rng.normal(0.0, 2.0, 2)
        x[st.TURB] = rng.normal(0.0, 1.0, 5)
        x[st.AERO] = rng.normal(0.0, 0.15, 3)
        specific_force(x, U[k], *args, f_add, H.copy(), False, -1, 0, 0.0, dm)
        specific_force(x, U[k], *args, f, H, True, -1, 1, 0.0, dm)
        cdi = float(aw.scratch[SC_IND])
        diff = f - f_add  # qbar S / m k_x C_Di ((1 + k_z)^2 - 1) along the drag: linear in k_x
        x2 = x.copy()
        x2[st.K_X] *= 2.0
        specific_force(x2, U[k], *args, fp, H.copy(), False, -1, 1, 0.0, dm)
        specific_force(x2, U[k], *args, fm, H.copy(), False, -1, 0, 0.0, dm)
        np.testing.assert_allclose(fp - fm, 2.0 * diff, rtol=1e-9, atol=1e-12)
        for j in (st.K_X, st.K_Z):  # no change where k_x or k_z is zero
            x0 = x.copy()
            x0[j] = 0.0
            specific_force(x0, U[k], *args, fp, H.copy(), False, -1, 1, 0.0, dm)
            specific_force(x0, U[k], *args, fm, H.copy(), False, -1, 0, 0.0, dm)
            np.testing.assert_allclose(fp, fm, rtol=1e-13, atol=1e-12)
        moved += int(abs(cdi) > 0 and np.linalg.norm(diff) > 1e-6)
        num = _central_difference(x, fp, specific_force, U[k], *args, fp, H.copy(), False, -1, 1, 0.0, dm)
        specific_force(x, U[k], *args, f, H, True, -1, 1, 0.0, dm)
        np.testing.assert_allclose(H, num, rtol=1e-5, atol=1e-6 * np.max(np.abs(num)))
    assert moved >= 4  # the X15's drag reads aero/cl-squared: the option changes the force


@pytest.mark.parametrize("aero_error", [False, True])
def test_mach_derivative_and_its_statistical_linearisation(
    flight: Any, forecast: Any, vehicle: Any, aero_error: bool, rng: np.random.Generator
) -> None:
    """``mach_statistical_linearisation`` on the X15's tables (linear between Mach breakpoints).

    1. The analytic d f / d Mach at fixed airspeed (``dfdm``, with the aero-error and induced-drag
       terms) matches central differences of the compiled force in its Mach argument.
    2. With a vanishing Mach uncertainty the force update's Jacobian and noise are those of the
       plain linearisation (a secant inside one table segment is its slope, no curvature).
    3. With sigma_M spanning breakpoints the Mach column is the secant over +-sqrt(3) sigma_M
       along d Mach / d x and the noise grows by (f+ + f- - 2 f0)^2 / 18 per axis, evaluated here
       from the force at those Mach numbers.
    """
    from vairdata.estimation import state as st
    from vairdata.estimation.layout import U_A, U_T, U_TSIG, new_memory, new_work
    from vairdata.estimation.measurements.specific_force import measure, specific_force, tas_body

    results = []
    for slr in (False, True):
        cfg = FilterConfig(aero_error=aero_error, mach_statistical_linearisation=slr)
        inp = _inputs(flight, forecast, vehicle, cfg)
        model = CompiledModel(vehicle, cfg, inp.wind_sigma, inp.wind_scale_m)
        U = input_matrix(inp, model.control_names)
        n = model.n
        results.append((cfg, inp, model, U, n))
    (_, inp, model0, U, n), (cfg1, _, model1, _, _) = results
    _, aw, _ = model1.scratch()
    args = (model1.settings.n_aero, cfg1.tas_min, model1.prog, aw)
    f, H, fp, fm, dm, dm_ = (np.zeros(3), np.zeros((3, n)), *(np.zeros(3) for _ in range(4)))
    spread = 0
    for k in rng.choice(np.arange(500, U.shape[0]), 8, replace=False):
        x = np.zeros(n)
        x[st.VEL] = inp.v_meas[k]
        x[st.WIND_ERR] = rng.normal(0.0, 2.0, 2)
        if aero_error:
            x[st.AERO] = rng.normal(0.0, 0.08, 3)
        u = U[k]
        specific_force(x, u, *args, f, H, True, -1, 0, 0.0, dm)
        eps = 1e-7
        specific_force(x, u, *args, fp, H.copy(), False, -1, 0, eps, dm_)
        specific_force(x, u, *args, fm, H.copy(), False, -1, 0, -eps, dm_)
        num = (fp - fm) / (2 * eps)
        np.testing.assert_allclose(dm, num, rtol=1e-5, atol=1e-7 * max(1.0, np.abs(dm).max()))

        P = np.diag(np.full(n, 1e-18))
        u_small = u.copy()
        u_small[U_TSIG] = 0.0
        out = []
        for model in (model0, model1):
            mem, wk = new_memory(n), new_work(n)
            _, aw_m, _ = model.scratch()
            m = measure(x.copy(), P, u_small, np.zeros(3), 0.01, model.settings, mem, model.prog, aw_m, wk)
            out.append((m, mem.cache_H.copy(), np.diag(wk.R).copy()))
        assert out[0][0] == out[1][0] == 3
        np.testing.assert_allclose(out[1][1], out[0][1], rtol=1e-6, atol=1e-9 * np.abs(out[0][1]).max())
        np.testing.assert_allclose(out[1][2], out[0][2], rtol=1e-9)

        # a Mach sigma of 0.03 through the airspeed states
        mem, wk = new_memory(n), new_work(n)
        _, aw_m, _ = model1.scratch()
        P = np.eye(n) * 1e-12
        sig_v = 0.03 * u[U_A]
        P[st.DELTA_N, st.DELTA_N] = P[st.DELTA_E, st.DELTA_E] = sig_v**2
        measure(x.copy(), P, u_small, np.zeros(3), 0.01, model1.settings, mem, model1.prog, aw_m, wk)
        H1, R1 = mem.cache_H.copy(), np.diag(wk.R).copy()
        mem0, wk0 = new_memory(n), new_work(n)
        _, aw0, _ = model0.scratch()
        measure(x.copy(), P, u_small, np.zeros(3), 0.01, model0.settings, mem0, model0.prog, aw0, wk0)
        H0, R0 = mem0.cache_H.copy(), np.diag(wk0.R).copy()
        uvw = np.zeros(3)
        tas_body(x, u, uvw)
        V = np.linalg.norm(uvw)
        g = np.zeros(n)
        g[:3] = np.array([uvw @ u[0:9].reshape(3, 3)[:, j] for j in range(3)]) / V
        g[st.DELTA_N], g[st.DELTA_E] = -g[0], -g[1]
        g[st.DU : st.DW + 1] = uvw / V
        sig_m = np.sqrt(g @ P @ g) / u[U_A]
        h = np.sqrt(3.0) * sig_m
        f0 = np.zeros(3)
        specific_force(x, u, *args, f0, H.copy(), True, -1, 0, 0.0, dm)
        specific_force(x, u, *args, fp, H.copy(), False, -1, 0, h, dm_)
        specific_force(x, u, *args, fm, H.copy(), False, -1, 0, -h, dm_)
        slope = (fp - fm) / (2 * h)
        expect_H = H0 + np.outer((slope - dm) / u[U_A], g)
        np.testing.assert_allclose(H1, expect_H, rtol=1e-9, atol=1e-9 * np.abs(H0).max())
        np.testing.assert_allclose(R1 - R0, (fp + fm - 2 * f0) ** 2 / 18.0, rtol=1e-6, atol=1e-15)
        spread += int(np.max(np.abs(R1 - R0)) > 0)
        assert u[U_T] > 0
    assert spread >= 1  # some states straddle a breakpoint of the X15's Mach tables
