"""Tanh surrogates: determinism, accuracy on the X15 tables, exact derivatives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vairdata.aero import bundled_adb_path, load_vehicle
from vairdata.aero.surrogate import TanhNet, evaluate_fit, train
from vairdata.aero.tables import GridTable


def test_training_is_deterministic(rng: np.random.Generator) -> None:
    bp = np.linspace(0, 3, 9)
    t = GridTable([bp], np.tanh(3 * (bp - 1.2)) + 0.1 * bp)
    a, ra = train(t, key="t", restarts=2, max_nfev=200)
    b, rb = train(t, key="t", restarts=2, max_nfev=200)
    np.testing.assert_array_equal(a.W1, b.W1)
    np.testing.assert_array_equal(a.w2, b.w2)
    assert ra == rb
    assert ra.worst_rms < 0.01


def test_neurons_grow_only_when_needed() -> None:
    bp = np.linspace(-1, 1, 5)
    smooth = GridTable([bp], 0.5 * bp)
    _, rep = train(smooth, key="s", neurons=8)
    assert rep.neurons == 8 and not rep.grew


def test_network_derivative_is_exact(rng: np.random.Generator) -> None:
    bps = [np.array([0.0, 0.5, 0.9, 3.0]), np.array([-1.0, 0.0, 2.0])]
    net = TanhNet(rng.normal(size=(8, 2)), rng.normal(size=8), rng.normal(size=8), 0.3, bps, 0.1, 2.0)
    xs = [rng.uniform(0.01, 2.99, 100), rng.uniform(-0.99, 1.99, 100)]
    _, parts = net(xs)
    for k in range(2):
        h = 1e-7
        xp = [x + (h if i == k else 0) for i, x in enumerate(xs)]
        xm = [x - (h if i == k else 0) for i, x in enumerate(xs)]
        fd = (net(xp)[0] - net(xm)[0]) / (2 * h)
        np.testing.assert_allclose(parts[k], fd, rtol=1e-6, atol=1e-7)


@pytest.fixture(scope="module")
def shipped():
    if not bundled_adb_path("X15").is_file():
        pytest.skip("shipped X15 ADB not built (scripts/build_default_adb.py)")
    return load_vehicle("X15")


def test_shipped_x15_surrogates_within_one_percent(shipped) -> None:
    """Recomputed from the shipped weights, not read from the stored report."""
    assert shipped.tables
    for tid, e in shipped.tables.items():
        assert e.net is not None, tid
        rep = evaluate_fit(e.net, e.grid)
        assert rep.rms_breakpoints <= 0.01 + 1e-9, (tid, rep)
        assert rep.rms_midpoints <= 0.01 + 1e-9, (tid, rep)


def test_shipped_tables_equal_a_fresh_import(shipped) -> None:
    fresh = load_vehicle("X15", use_bundled=False)
    assert set(fresh.tables) == set(shipped.tables)
    for tid, e in fresh.tables.items():
        s = shipped.tables[tid]
        for a, b in zip(e.grid.breakpoints, s.grid.breakpoints, strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(e.grid.values, s.grid.values)
    # The shipped file records the builder's path to JSBSim's X15.xml; compare file:line only.
    def located(terms: list[dict]) -> list[dict]:  # type: ignore[type-arg]
        return [{**t, "source": Path(str(t.get("source", ""))).name} for t in terms]

    assert located(fresh.terms) == located(shipped.terms)
    assert fresh.mass_kg == shipped.mass_kg


def test_stacked_evaluation_equals_each_network(shipped, rng: np.random.Generator) -> None:
    from vairdata.aero.surrogate import SurrogateBank

    nets = {tid: e.net for tid, e in shipped.tables.items()}
    bank = SurrogateBank(nets)
    xs = {
        tid: [rng.uniform(b[0] - 0.1, b[-1] + 0.1, 60) for b in e.grid.breakpoints]
        for tid, e in shipped.tables.items()
    }
    x = np.stack([col for tid in bank.tables for col in xs[tid]], axis=1)
    values, part = bank(x)
    m = 0
    for t, tid in enumerate(bank.tables):
        v, parts = nets[tid](xs[tid])
        np.testing.assert_allclose(values[:, t], v, rtol=1e-12, atol=1e-14)
        for k, p in enumerate(parts):
            np.testing.assert_allclose(part[:, m + k], p, rtol=1e-10, atol=1e-12)
        m += len(parts)


def test_adb_sources_carry_no_machine_paths() -> None:
    """Term and table sources of an imported or shipped ADB name JSBSim files portably."""
    import jsbsim

    from vairdata.aero import load_vehicle
    from vairdata.aero.jsbsim_import import _portable_where

    root = Path(jsbsim.get_default_root_dir()).resolve()
    assert _portable_where(f"{root}/aircraft/X15/X15.xml:342") == "jsbsim:aircraft/X15/X15.xml:342"
    assert _portable_where("/elsewhere/my.xml:7") == "/elsewhere/my.xml:7"
    for use_bundled in (True, False):
        v = load_vehicle("X15", use_bundled=use_bundled)
        sources = [str(t["source"]) for t in v.terms] + [e.source for e in v.tables.values()]
        assert sources and all(s.startswith("jsbsim:aircraft/X15/X15.xml:") for s in sources), sources


def test_small_tables_are_never_over_parameterised() -> None:
    """A 3-point table: refined training grid, at most half as many weights as points,
    bounded hidden weights, and a net that follows the linear interpolation between the
    breakpoints (an 8-neuron net fitted to 9 points overshot there by 6 % of the range)."""
    from vairdata.aero.surrogate import dense_error, max_neurons, training_axes

    bp = np.array([0.0, 0.4, 2.0])
    t = GridTable([bp], np.array([0.0, 1.0, 0.2]))
    n_train = training_axes(t, min_points=2 * (32 * 3 + 1))[0].size
    r = (n_train - 1) // (bp.size - 1)
    assert n_train >= 2 * (32 * 3 + 1) or r == 64  # refined up to 64 parts per interval
    net, rep = train(t, key="tiny")
    assert net.neurons * (1 + 2) + 1 <= 0.5 * n_train
    assert net.neurons <= max_neurons(n_train, 1)
    assert np.all(np.abs(net.W1) <= r * (bp.size - 1) / 2 + 1e-9)
    rms, worst = dense_error(net, t)
    assert rep.worst_rms <= 0.01 and rms < 0.01 and worst < 0.03, (rep, rms, worst)
