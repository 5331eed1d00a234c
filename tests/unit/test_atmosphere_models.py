"""Standard atmosphere, WGS84 gravity, Gauss-Markov forecast error, Dryden turbulence.

References are independent of the code under test: the published US 1976 tables,
NIMA TR8350.2's normal-gravity values, the analytic autocorrelation of Eq. 1 and the
analytic Dryden spectra of Eq. 7 (one-sided, integrating to sigma^2).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_lyapunov
from scipy.signal import welch

from vairdata.atmosphere import forecast_error, gravity, standard, turbulence
from vairdata.constants import FT_TO_M
from vairdata.errors import InputError

# U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), Table I, geometric altitude:
# Z (m), T (K), p (Pa).
US76_TABLE = [
    (0.0, 288.150, 1.01325e5),
    (11000.0, 216.774, 2.26999e4),
    (20000.0, 216.650, 5.52929e3),
    (24000.0, 220.560, 2.97174e3),
    (32000.0, 228.490, 8.89063e2),
]


@pytest.mark.parametrize(("alt", "temperature", "pressure"), US76_TABLE)
def test_us76_published_values(alt: float, temperature: float, pressure: float) -> None:
    atm = standard.standard_atmosphere(alt)
    assert atm.temperature == pytest.approx(temperature, rel=1e-3)
    assert atm.pressure == pytest.approx(pressure, rel=1e-3)
    # Ideal gas and speed of sound, from the library's T and p with the paper's constants.
    assert atm.density == pytest.approx(pressure / (287.05 * temperature), rel=2e-3)
    assert atm.speed_of_sound == pytest.approx(np.sqrt(1.4 * 287.05 * temperature), rel=1e-3)


def test_pressure_altitude_inverts_the_standard_atmosphere() -> None:
    alt = np.array([0.0, 5000.0, 11000.0, 20000.0, 24000.0, 32000.0])
    p = standard.standard_atmosphere(alt).pressure
    h_pressure = standard.pressure_altitude(p)
    np.testing.assert_allclose(standard.geometric_from_geopotential(h_pressure), alt, atol=0.5)
    # Geopotential is below geometric by about z^2 / r0 (r0 = 6356.766 km).
    np.testing.assert_allclose(h_pressure, alt * 6356766.0 / (6356766.0 + alt), atol=0.5)


@pytest.mark.parametrize(
    ("h_geopotential_m", "p_pa"),
    # US Standard Atmosphere 1976 (NOAA-S/T 76-1562), Table I: pressures at layer bases
    # and inside the isothermal layer (15 km), geopotential heights
    [(0.0, 101325.0), (11000.0, 22632.06), (15000.0, 12044.6), (20000.0, 5474.889),
     (32000.0, 868.0187), (47000.0, 110.9063), (51000.0, 66.93887), (71000.0, 3.956420)],
)  # fmt: skip
def test_pressure_altitude_matches_the_published_table(h_geopotential_m: float, p_pa: float) -> None:
    # the table's pressures carry 5-7 digits: 0.1 m of height
    assert float(standard.pressure_altitude(p_pa)) == pytest.approx(h_geopotential_m, abs=0.1)


def test_pressure_altitude_is_the_exact_inverse_everywhere() -> None:
    """Round trip through the forward model on a fine grid across every layer (no Newton
    tolerance, no sample left unconverged), and the inverse falls monotonically."""
    import warnings

    from ambiance import Atmosphere

    h = np.linspace(-4990.0, 79990.0, 200_001)
    p = Atmosphere(standard.geometric_from_geopotential(h)).pressure
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = standard.pressure_altitude(p)
    np.testing.assert_allclose(back, h, rtol=0, atol=1e-6)
    grid = standard.pressure_altitude(np.geomspace(177_000.0, 1.0, 10_001))
    assert np.all(np.diff(grid) > 0)
    assert standard.pressure_altitude(np.full((2, 3), 101325.0)).shape == (2, 3)


def test_standard_atmosphere_rejects_out_of_range_altitude() -> None:
    with pytest.raises(InputError, match="outside"):
        standard.standard_atmosphere(120e3)


def test_wgs84_normal_gravity_published_values() -> None:
    # NIMA TR8350.2 (2000), Table 3.4: gamma_e, gamma_p; WGS84 normal gravity at 45 deg,
    # 9.8061977695 m/s^2 (GRS80's 9.806199203 differs by 1.4e-6: it must not match).
    g = gravity.normal_gravity(np.radians([0.0, 45.0, 90.0]), 0.0)
    np.testing.assert_allclose(g, [9.7803253359, 9.8061977695, 9.8321849378], atol=1e-9)
    assert abs(g[1] - 9.806199203) > 1e-6


def test_wgs84_free_air_gradient() -> None:
    # The normal free-air gradient is about -0.3086 mGal/m (3.086e-6 1/s^2) at mid latitudes.
    lat = np.radians(45.0)
    dg_dh = (gravity.normal_gravity(lat, 1.0) - gravity.normal_gravity(lat, -1.0)) / 2.0
    assert dg_dh == pytest.approx(-3.086e-6, rel=2e-3)
    # and matches GM / r^2 scaling to 1e-3 at 20 km.
    g20 = gravity.normal_gravity(lat, 20e3) / gravity.normal_gravity(lat, 0.0)
    assert g20 == pytest.approx((6367e3 / (6367e3 + 20e3)) ** 2, rel=1e-3)


# --- Gauss-Markov forecast wind error -----------------------------------------------


def test_gauss_markov_profile_autocorrelation_matches_eq1(rng: np.random.Generator) -> None:
    model = forecast_error.GaussMarkovWindError(2.5, 1.5, 3000.0, 6000.0)
    step = 100.0
    alt = np.arange(0.0, 2.0e7, step)  # many scale lengths: a long single realisation
    de, dn = model.sample_profile(alt, rng)
    for series, sigma, scale in ((de, 2.5, 3000.0), (dn, 1.5, 6000.0)):
        for lag_m in (0.0, 0.5 * scale, scale, 2.0 * scale):
            lag = int(lag_m / step)
            r_hat = np.mean(series[: series.size - lag] * series[lag:])
            assert r_hat == pytest.approx(sigma**2 * np.exp(-lag_m / scale), abs=0.06 * sigma**2)


def test_gauss_markov_profile_unsorted_and_uneven_altitudes(rng: np.random.Generator) -> None:
    model = forecast_error.GaussMarkovWindError(1.0, 1.0, 500.0, 500.0)
    alt = rng.uniform(0, 1e6, 20000)
    de, _ = model.sample_profile(alt, rng)
    order = np.argsort(alt)
    x, h = de[order], alt[order]
    close = np.diff(h) < 20.0
    # Neighbours closer than 20 m are nearly equal (R(20 m) = 0.96 sigma^2).
    corr = np.corrcoef(x[:-1][close], x[1:][close])[0, 1]
    assert corr == pytest.approx(np.exp(-np.mean(np.diff(h)[close]) / 500.0), abs=0.03)
    assert np.var(de) == pytest.approx(1.0, rel=0.1)


def test_gauss_markov_transition_is_exact_and_safe_in_level_flight() -> None:
    model = forecast_error.GaussMarkovWindError(2.0, 3.0, 4000.0, 2000.0)
    phi, q = model.transition(0.01, 0.0)
    np.testing.assert_array_equal(phi, [1.0, 1.0])
    np.testing.assert_array_equal(q, [0.0, 0.0])
    phi, q = model.transition(1e-3, 1e-12)
    assert np.all(np.isfinite(q)) and np.all(q >= 0)
    # Exact discretisation of the continuous model of Eq. 29 (Van Loan).
    for v_down in (-150.0, 40.0):
        a, qc = model.continuous(v_down)
        for i in range(2):
            M = np.array([[-a[i], qc[i]], [0.0, a[i]]]) * 0.7
            F = expm(M)
            phi_ref = F[1, 1]
            phi, q = model.transition(0.7, v_down)
            assert phi[i] == pytest.approx(phi_ref, rel=1e-12)
            assert q[i] == pytest.approx(phi_ref * F[0, 1], rel=1e-10)
        # Stationary variance sigma^2: q / (1 - phi^2).
        assert np.allclose(q / (1 - phi**2), model.sigma**2)


def test_gauss_markov_rejects_bad_parameters() -> None:
    with pytest.raises(InputError, match="scale_east_m"):
        forecast_error.GaussMarkovWindError(1.0, 1.0, 0.0, 100.0)
    with pytest.raises(InputError, match="sigma_north"):
        forecast_error.GaussMarkovWindError(1.0, -1.0, 10.0, 100.0)


# --- Dryden turbulence --------------------------------------------------------------


def test_mil_f_8785c_intensities() -> None:
    # Fig. 7 of MIL-F-8785C at its tabulated altitudes (ft/s), and zero above 65 kft at
    # moderate severity.
    sigma_ft_s = (
        turbulence.dryden_sigma(np.array([15000.0, 45000.0, 65000.0]) * FT_TO_M, "moderate") / FT_TO_M
    )
    np.testing.assert_allclose(sigma_ft_s, [8.0, 4.2, 0.0], atol=1e-12)
    assert turbulence.dryden_sigma(20e3, "moderate") == 0.0
    light, moderate, severe = (turbulence.dryden_sigma(9000.0, s) for s in ("light", "moderate", "severe"))
    assert 0 < light < moderate < severe
    assert turbulence.dryden_sigma(9000.0, 1e-5) == severe
    with pytest.raises(InputError, match="severity"):
        turbulence.dryden_sigma(1000.0, "extreme")  # type: ignore[arg-type]


def test_dryden_length_is_1750_ft() -> None:
    assert turbulence.DRYDEN_LENGTH_M == pytest.approx(533.4)


@pytest.mark.parametrize(("tas", "dt"), [(120.0, 0.01), (300.0, 0.5), (450.0, 3.0)])
def test_dryden_discrete_model_is_the_exact_van_loan_discretisation(tas: float, dt: float) -> None:
    model = turbulence.DrydenTurbulence(3.0)
    A, Qc = model.continuous(tas)
    F = expm(np.block([[-A, Qc], [np.zeros((5, 5)), A.T]]) * dt)
    phi_ref = F[5:, 5:].T
    Phi, Qd = model.discrete(dt, tas)
    np.testing.assert_allclose(Phi, phi_ref, atol=1e-14)
    np.testing.assert_allclose(Qd, phi_ref @ F[:5, 5:], rtol=1e-9, atol=1e-14)


def test_dryden_continuous_model_reproduces_the_transfer_functions() -> None:
    """State-space frequency response equals H_u, H_v of Eq. 7, scaled by the noise."""
    model = turbulence.DrydenTurbulence(1.0)
    tas = 250.0
    tau = model.length_m / tas
    A, _ = model.continuous(tas)
    b_v = np.array([0.0, np.sqrt(3.0) / tau, 0.0, 1.0 / tau, 0.0])
    b_u = np.array([1.0 / tau, 0.0, 0.0, 0.0, 0.0])
    for omega in (0.01, 0.3, 1.0, 7.0):
        resolvent = np.linalg.inv(1j * omega * np.eye(5) - A)
        h_u = (resolvent @ b_u)[0]
        h_v = (resolvent @ b_v)[1]
        s = 1j * omega
        assert h_u == pytest.approx(1.0 / (1.0 + tau * s))
        assert h_v == pytest.approx((1.0 + np.sqrt(3.0) * tau * s) / (1.0 + tau * s) ** 2)


def test_dryden_stationary_covariance_has_variance_sigma_squared() -> None:
    model = turbulence.DrydenTurbulence(2.0)
    A, Qc = model.continuous(200.0)
    P = solve_continuous_lyapunov(A, -Qc)
    np.testing.assert_allclose(np.diag(P)[:3], 4.0, rtol=1e-12)
    np.testing.assert_allclose(P, model.stationary_covariance(), atol=1e-12)
    # The diagonal noise of the printed Eq. 32 would not give sigma^2 for v.
    Q_diag = np.diag(np.diag(Qc))
    assert solve_continuous_lyapunov(A, -Q_diag)[1, 1] != pytest.approx(4.0, rel=0.05)


def test_dryden_simulated_spectrum_matches_eq7(rng: np.random.Generator) -> None:
    sigma, tas, dt = 1.5, 500.0, 0.05
    model = turbulence.DrydenTurbulence(sigma)
    tau = model.length_m / tas
    series = model.simulate(1_000_000, dt, tas, rng)
    np.testing.assert_allclose(series.var(axis=0), sigma**2, rtol=0.05)
    f, psd = welch(series, fs=1.0 / dt, nperseg=8192, axis=0)  # one-sided, per Hz
    omega = 2.0 * np.pi * f
    phi_u, phi_v = turbulence.dryden_psd(omega, sigma, tau)
    expected = np.stack([phi_u, phi_v, phi_v], axis=1) * 2.0 * np.pi  # per rad/s -> per Hz
    edges = np.geomspace(0.1 / tau, 10.0 / tau, 13)
    for lo, hi in itertools.pairwise(edges):
        band = (omega >= lo) & (omega < hi)
        ratio = psd[band].mean(axis=0) / expected[band].mean(axis=0)
        np.testing.assert_allclose(ratio, 1.0, atol=0.15, err_msg=f"band {lo:.3f}-{hi:.3f} rad/s")


def test_dryden_time_varying_airspeed_matches_constant_case(rng: np.random.Generator) -> None:
    model = turbulence.DrydenTurbulence(1.0)
    a = model.simulate(3000, 0.01, 200.0, np.random.default_rng(5))
    b = model.simulate(3000, 0.01, np.full(3000, 200.0), np.random.default_rng(5))
    np.testing.assert_allclose(a, b, atol=1e-12)
    c = model.simulate(3000, 0.01, np.linspace(100, 300, 3000), rng)
    assert np.all(np.isfinite(c))
