"""The compiled filter kernel against the Python filter and FilterPy, at run time.

Every comparison runs the reference code of the estimation and aero modules *now*
(``VadEkf`` / ``run_ekf``, ``Vehicle.force_coefficients``, FilterPy's
``ExtendedKalmanFilter``): a change of the model that the kernel does not follow fails
here. Tolerances: states to 1e-9 of max(|x|, sigma), covariances to 1e-9 of
sqrt(P_ii P_jj) (relative to the scale of each entry).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vairdata.aero import AeroState, load_vehicle
from vairdata.aero.expr import Const, FuncRef, Leaf, Op, TableRef
from vairdata.aero.tables import GridTable
from vairdata.aero.vehicle import TableEntry, vehicle_from_parts
from vairdata.estimation.config import FilterConfig
from vairdata.estimation.inputs import FlightInputs, VehicleAero, prepare_inputs
from vairdata.estimation.vad_ekf import EkfRun, VadEkf, run_ekf

kernel_ekf = pytest.importorskip("vairdata.estimation.kernel.ekf")
from vairdata.estimation.kernel.aero_program import compile_vehicle, force_coefficients  # noqa: E402
from vairdata.estimation.kernel.baseline import FilterPyBaseline, baseline_config, run_filterpy  # noqa: E402

TOL = 1e-9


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
    flight: Any, forecast: Any, vehicle: Any, cfg: FilterConfig, n: int | None = None, edit: Any = None
) -> tuple[EkfRun, EkfRun]:
    inp = _inputs(flight, forecast, vehicle, cfg)
    sl = slice(0, n)
    v_meas, f_meas = inp.v_meas[sl].copy(), inp.f_meas[sl].copy()
    if edit is not None:
        edit(v_meas, f_meas)
    steps = inp.step_inputs()[sl]
    ekf = VadEkf(cfg, VehicleAero(vehicle, cfg.representation), inp.wind_sigma, inp.wind_scale_m)
    ref = run_ekf(ekf, inp.time[sl], steps, v_meas, f_meas, inp.turb_sigma[sl])
    ekf2 = VadEkf(cfg, VehicleAero(vehicle, cfg.representation), inp.wind_sigma, inp.wind_scale_m)
    fast = kernel_ekf.run_ekf_fast(ekf2, inp.time[sl], steps, v_meas, f_meas, inp.turb_sigma[sl])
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


def test_kernel_matches_python_filter_on_dtft1(flight: Any, forecast: Any, vehicle: Any) -> None:
    """Default configuration (19 states, consider aero errors, table ADB), the whole flight."""
    fast, ref = _both(flight, forecast, vehicle, FilterConfig())
    _assert_same(fast, ref)
    assert fast.x.shape == ref.x.shape == (flight.flight.sizes["time"], 19)


@pytest.mark.parametrize(
    "changes",
    [
        {"aero_error": False, "representation": "surrogate"},
        {"aero_error_form": "scale", "representation": "surrogate"},
        {"aero_error_mode": "estimate", "coriolis": False},
        {"aero_error_mode": "estimate,consider,estimate", "aero_error_form": "bias"},
        {"aero_error_mode": "consider", "aero_error_induced_drag": False},
        {"turbulence_severity": "light", "gate_probability": 0.0},
        {"force_jacobian": "estimate", "jacobian_lowpass_s": 0.0},
        {"force_jacobian": "mean-flow", "jacobian_lowpass_s": 0.0},
        {"force_jacobian": "estimate", "jacobian_lowpass_s": 0.2},
        {"jacobian_lowpass_s": 0.05, "aero_error_mode": "estimate"},
        {"force_jacobian": "mean-flow", "aero_error_form": "bias", "aero_error_mode": "estimate"},
        {"aero_error_mode": "partial,consider,partial", "aero_partial_weight": (0.3, 0.2, 0.3)},
        {"aero_error_mode": "estimate,consider,estimate", "wind_error_inflation": 1.4, "aero_scale_rw": 1e-3},
    ],
)
def test_kernel_matches_python_filter_variants(
    flight: Any, forecast: Any, vehicle: Any, changes: dict[str, Any]
) -> None:
    fast, ref = _both(flight, forecast, vehicle, FilterConfig(**changes), n=1200)
    _assert_same(fast, ref)


def test_kernel_matches_gates_divergence_and_missing_data(flight: Any, forecast: Any, vehicle: Any) -> None:
    def edit(v: np.ndarray, f: np.ndarray) -> None:
        f[300:430] += 5.0  # a long force outlier: gated, then the divergence recovery
        v[500] += 30.0  # one velocity outlier
        v[600:610] = np.nan  # missing groups
        f[700:705] = np.nan

    fast, ref = _both(flight, forecast, vehicle, FilterConfig(), n=900, edit=edit)
    assert np.any(ref.quality & 2) and np.any(ref.quality & 16) and np.any(ref.quality & 8)
    assert np.any(ref.quality & 1)
    _assert_same(fast, ref)


def test_kernel_stores_what_the_smoother_needs(flight: Any, forecast: Any, vehicle: Any) -> None:
    cfg = FilterConfig(aero_error=False)
    inp = _inputs(flight, forecast, vehicle, cfg)
    n = 600
    steps = inp.step_inputs()[:n]
    args = (inp.time[:n], steps, inp.v_meas[:n], inp.f_meas[:n], inp.turb_sigma[:n])
    ref = run_ekf(VadEkf(cfg, VehicleAero(vehicle, "table"), inp.wind_sigma, inp.wind_scale_m), *args)
    fast = kernel_ekf.run_ekf_fast(
        VadEkf(cfg, VehicleAero(vehicle, "table"), inp.wind_sigma, inp.wind_scale_m), *args
    )
    assert _errors(fast.x_pred, fast.P_pred, ref.x_pred, ref.P_pred) < (TOL, TOL)
    np.testing.assert_allclose(fast.F, ref.F, rtol=1e-9, atol=1e-12)


def test_input_matrix_matches_step_inputs(flight: Any, forecast: Any, vehicle: Any) -> None:
    inp = _inputs(flight, forecast, vehicle, FilterConfig())
    names = tuple(vehicle.control_names)
    U = kernel_ekf.input_matrix(inp, names)
    U2 = kernel_ekf.input_matrix_from_steps(inp.step_inputs(), inp.turb_sigma, names)
    np.testing.assert_array_equal(U, U2)


def test_filterpy_baseline_is_our_model(flight: Any, forecast: Any, vehicle: Any) -> None:
    """FilterPy's ExtendedKalmanFilter with our f, h, F, H, Q, R = the Python filter = the kernel."""
    cfg = baseline_config()
    inp = _inputs(flight, forecast, vehicle, cfg)
    n = 800
    steps = inp.step_inputs()[:n]
    aero = VehicleAero(vehicle, cfg.representation)
    args = (inp.time[:n], steps, inp.v_meas[:n], inp.f_meas[:n], inp.turb_sigma[:n])
    ekf = VadEkf(cfg, aero, inp.wind_sigma, inp.wind_scale_m)
    ref = run_ekf(ekf, *args)
    x0, P0 = ekf.prior(inp.v_meas[0], float(inp.turb_sigma[0]))
    xs, Ps = run_filterpy(FilterPyBaseline(cfg, aero, inp.wind_sigma, inp.wind_scale_m), x0, P0, *args)
    assert _errors(xs, Ps, ref.x, ref.P) < (TOL, TOL)
    fast = kernel_ekf.run_ekf_fast(VadEkf(cfg, aero, inp.wind_sigma, inp.wind_scale_m), *args)
    assert _errors(fast.x, fast.P, xs, Ps) < (TOL, TOL)


def test_unsupported_configurations_are_refused(vehicle: Any) -> None:
    with pytest.raises(NotImplementedError):
        compile_vehicle(vehicle, "spline")
    with pytest.raises(NotImplementedError):
        kernel_ekf.config_vectors(FilterConfig(force_iterations=2), np.ones(2), np.ones(2))
    with pytest.raises(ValueError):
        FilterPyBaseline(FilterConfig(), None, np.ones(2), np.ones(2))


def test_run_ekf_auto_uses_the_kernel_or_falls_back(flight: Any, forecast: Any, vehicle: Any) -> None:
    from vairdata.estimation._synthetic import SyntheticForecast, ToyAero, simulate_drop

    # a toy aero model (not a Vehicle): the Python filter, same result as run_ekf
    drop, _ = simulate_drop(ToyAero(), np.random.default_rng(7), duration=3.0)
    cfg = FilterConfig(coriolis=False, turbulence_sigma=1.0)
    inp = prepare_inputs(drop, SyntheticForecast(), ToyAero(), cfg)
    args = (inp.time, inp.step_inputs(), inp.v_meas, inp.f_meas, inp.turb_sigma)
    ref = run_ekf(VadEkf(cfg, ToyAero(), inp.wind_sigma, inp.wind_scale_m), *args)
    auto = kernel_ekf.run_ekf_auto(VadEkf(cfg, ToyAero(), inp.wind_sigma, inp.wind_scale_m), *args)
    np.testing.assert_array_equal(auto.x, ref.x)
    # spline ADB: falls back too; a Vehicle with tables: the kernel (agrees to rounding)
    for rep in ("spline", "table"):
        cfg = FilterConfig(representation=rep)
        inp = _inputs(flight, forecast, vehicle, cfg)
        n = 150
        args = (inp.time[:n], inp.step_inputs()[:n], inp.v_meas[:n], inp.f_meas[:n], inp.turb_sigma[:n])
        aero = VehicleAero(vehicle, rep)
        ref = run_ekf(VadEkf(cfg, aero, inp.wind_sigma, inp.wind_scale_m), *args)
        auto = kernel_ekf.run_ekf_auto(VadEkf(cfg, aero, inp.wind_sigma, inp.wind_scale_m), *args)
        assert _max_errors(auto, ref) < (TOL, TOL)


@pytest.mark.slow
@pytest.mark.parametrize("representation", ["table", "surrogate"])
def test_kernel_matches_python_filter_on_dtft2(vehicle: Any, representation: str) -> None:
    """The longer mission (pull-up, alpha sweep, turns, slow-down), whole flight."""
    from vairdata.atmosphere.forecast_field import GridForecastField
    from vairdata.simulation.simulate import simulate

    r = simulate("dtft2", seed=1)
    fc = GridForecastField.from_grid(r.forecast_grid)
    fast, ref = _both(r, fc, vehicle, FilterConfig(representation=representation))
    _assert_same(fast, ref)


def test_kernel_follows_the_adapter_representation(flight: Any, forecast: Any, vehicle: Any) -> None:
    """A VehicleAero whose representation differs from the configuration's: the adapter's wins."""
    cfg = FilterConfig()  # representation "table"
    inp = _inputs(flight, forecast, vehicle, cfg)
    n = 200
    args = (inp.time[:n], inp.step_inputs()[:n], inp.v_meas[:n], inp.f_meas[:n], inp.turb_sigma[:n])
    aero = VehicleAero(vehicle, "surrogate")
    ref = run_ekf(VadEkf(cfg, aero, inp.wind_sigma, inp.wind_scale_m), *args)
    fast = kernel_ekf.run_ekf_fast(VadEkf(cfg, aero, inp.wind_sigma, inp.wind_scale_m), *args)
    assert _max_errors(fast, ref) < (TOL, TOL)
