"""Hostile and careless use, through the real command in a subprocess (issue 25).

Vehicle files (entity expansion, recursion, a model dividing by zero), signals sent to a
running ``vairdata`` (SIGINT and SIGTERM, during the computation and during the write),
a full disk (a small tmpfs when the test may mount one), a read-only folder, output
names with a newline, nested ``--out`` folders on bad input, special files, ``--t0``,
scheduler addresses and ``evaluate`` against another flight's truth.

Each bad case: exit status 2, one line ``vairdata: error: ...`` naming the path, no
traceback, nothing written (no output, no temporary, no folder). Each signal: the
process ends within seconds, leaves no temporary file and no partial output, and an
existing output stays byte for byte.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import vairdata
from vairdata.simulation.scenario import load_scenario
from vairdata.simulation.simulate import simulate, write_result

SRC = str(Path(vairdata.__file__).resolve().parents[1])

# Runs the command line, optionally slowed at a known point so that a signal lands there:
# VD_PHASE=compute sleeps at the start of the estimation (or simulation), VD_PHASE=write
# inside xarray's to_netcdf (preparing the first variable of the VD_WRITE_NUMBER-th file).
# The nap lasts until the test has sent its signal (it touches MARKER.sent), at most
# VD_SLEEP s: a fixed 2 s nap could end before a loaded machine scheduled the test again.
HOOK = r"""
import os, sys, time
marker, phase = os.environ.get("VD_MARKER"), os.environ.get("VD_PHASE", "")
longest = float(os.environ.get("VD_SLEEP", "30"))

def mark():
    with open(marker, "w"):
        pass

def nap():
    end = time.monotonic() + longest
    while time.monotonic() < end and not os.path.exists(marker + ".sent"):
        time.sleep(0.01)

if phase == "write":
    from xarray.backends.netCDF4_ import NetCDF4DataStore
    original = NetCDF4DataStore.prepare_variable
    seen = set()
    want = int(os.environ.get("VD_WRITE_NUMBER", "1"))

    def slow(self, *args, **kwargs):
        if id(self) not in seen:
            seen.add(id(self))
            if len(seen) == want:
                mark()
                nap()
        return original(self, *args, **kwargs)

    NetCDF4DataStore.prepare_variable = slow
elif phase == "compute":
    import vairdata.estimation.api as api
    import vairdata.simulation.simulate as sim

    def slowed(original):
        def run(*args, **kwargs):
            mark()
            nap()
            return original(*args, **kwargs)
        return run

    api.estimate = slowed(api.estimate)
    sim.simulate = slowed(sim.simulate)
from vairdata.cli.main import main
main(sys.argv[1:])
"""


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=SRC, **extra)
    env.pop("PYTHONSTARTUP", None)
    return env


def vairdata_run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", HOOK, *args], env=_env(), capture_output=True, text=True,
                          timeout=timeout)  # fmt: skip


def assert_one_line_error(r: subprocess.CompletedProcess[str], *words: str) -> str:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("vairdata:")]
    assert len(lines) == 1 and lines[0].startswith("vairdata: error: "), r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def leftovers(folder: Path) -> list[str]:
    """Temporary files of the atomic writes under ``folder``."""
    return sorted(str(p) for p in folder.rglob(".*.tmp"))


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mission")
    scenario = load_scenario("dtft1").with_overrides({"stop.max_time_s": 5.0})
    write_result(simulate(scenario, seed=1), out)
    (out / "short.toml").write_text(scenario.to_toml())
    return out


def estimate_args(mission: Path, out: Path, *extra: str, method: str = "basic") -> list[str]:
    return ["estimate", str(mission / "flight.nc"), "--forecast", str(mission / "forecast.grib2"),
            "--vehicle", "X15", "--method", method, "--out", str(out), *extra]  # fmt: skip


# ------------------------------------------------------------------ vehicle files
MINIMAL_VEHICLE = """<?xml version="1.0"?>
<fdm_config name="mini">
  <metrics><wingarea unit="M2"> 10 </wingarea><wingspan unit="M"> 5 </wingspan>
    <chord unit="M"> 2 </chord></metrics>
  <mass_balance><emptywt unit="KG"> 500 </emptywt></mass_balance>
  <aerodynamics>FUNCTIONS
    <axis name="LIFT"><function name="aero/coefficient/CL"><product>
      <property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>BODY
    </product></function></axis>
  </aerodynamics>
</fdm_config>
"""


def _laughs() -> str:
    text = '<?xml version="1.0"?>\n<!DOCTYPE fdm_config [\n <!ENTITY lol "lol">\n'
    for i in range(1, 10):
        text += f' <!ENTITY lol{i} "' + f"&{'lol' if i == 1 else f'lol{i - 1}'};" * 10 + '">\n'
    return text + ']>\n<fdm_config name="x"><metrics>&lol9;</metrics></fdm_config>\n'


VEHICLES = {
    "billion laughs": (_laughs(), "entity 'lol'"),
    "external entity": ('<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>\n'
                        "<fdm_config>&e;</fdm_config>", "entity 'e'"),
    "self reference": (MINIMAL_VEHICLE.replace("BODY", "<property>aero/function/f</property>").replace(
        "FUNCTIONS", '<function name="aero/function/f"><sum><value>1</value>'
        "<property>aero/function/f</property></sum></function>"), "'aero/function/f': refers to itself"),
    "mutual reference": (MINIMAL_VEHICLE.replace("BODY", "<property>aero/function/f</property>").replace(
        "FUNCTIONS", '<function name="aero/function/f"><property>aero/function/g</property></function>'
        '<function name="aero/function/g"><property>aero/function/f</property></function>'),
        "refers to itself"),
    "deep nesting": (MINIMAL_VEHICLE.replace("BODY", "<sum>" * 400 + "<value>1</value>" + "</sum>" * 400)
                     .replace("FUNCTIONS", ""), "nested deeper"),
    "division by a zero constant": (MINIMAL_VEHICLE.replace(
        "BODY", "<quotient><value>1</value><value>0</value></quotient>").replace("FUNCTIONS", ""),
        "'aero/coefficient/CL' is not finite"),
    "division by a property reaching 0": (MINIMAL_VEHICLE.replace(
        "BODY", "<quotient><value>1</value><property>aero/beta-deg</property></quotient>").replace(
        "FUNCTIONS", ""), "beta=0 deg"),
}  # fmt: skip


DEFAULT_VEHICLES = ("billion laughs", "division by a zero constant")  # the rest: -m slow
SLOW = pytest.mark.slow


@pytest.mark.parametrize(
    "case", [c if c in DEFAULT_VEHICLES else pytest.param(c, marks=SLOW) for c in VEHICLES]
)
def test_hostile_vehicle_refused_by_the_command(case: str, tmp_path: Path) -> None:
    text, words = VEHICLES[case]
    xml = tmp_path / "hostile.xml"
    xml.write_text(text)
    out = tmp_path / "a" / "b" / "adb.nc"
    r = vairdata_run("adb", "build", "--vehicle", str(xml), "--out", str(out), timeout=60)
    assert_one_line_error(r, str(xml), words)
    assert sorted(os.listdir(tmp_path)) == ["hostile.xml"]  # no output, no folder


@SLOW
def test_estimate_with_a_vehicle_dividing_by_zero_exits_2(mission: Path, tmp_path: Path) -> None:
    """Was exit 0 with NaN alpha, sigma, Mach and TAS on 1000 of 1001 samples."""
    xml = tmp_path / "div0.xml"
    xml.write_text(VEHICLES["division by a property reaching 0"][0])
    out = tmp_path / "est.nc"
    args = estimate_args(mission, out, method="ekf")
    args[args.index("X15")] = str(xml)
    r = vairdata_run(*args)
    assert_one_line_error(r, str(xml), "'aero/coefficient/CL'", "not finite")
    assert not out.exists() and leftovers(tmp_path) == []


@SLOW
def test_large_vehicle_file_reads(tmp_path: Path) -> None:
    """240 k short lines (the issue's 2.6 MB file took 23 s): read and built; time in
    benchmarks/vehicle_xml.py, not here."""
    xml = tmp_path / "big.xml"
    xml.write_text(MINIMAL_VEHICLE.replace("FUNCTIONS", "<documentation>" + "a short line\n" * 240_000
                                           + "</documentation>").replace("BODY", "<value>0.3</value>"))
    r = vairdata_run("adb", "build", "--vehicle", str(xml), "--out", str(tmp_path / "adb.nc"), timeout=60)
    assert r.returncode == 0, r.stderr


BILLION_LAUGHS_PROBE = r"""
import resource, sys, time
from vairdata.aero import load_vehicle
from vairdata.errors import InputError
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
try:
    load_vehicle(sys.argv[1])
except InputError as exc:
    print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before, exc)
"""


def test_billion_laughs_refused_under_1_s_and_100_mb(tmp_path: Path) -> None:
    xml = tmp_path / "laughs.xml"
    xml.write_text(_laughs())
    r = subprocess.run([sys.executable, "-c", BILLION_LAUGHS_PROBE, str(xml)], env=_env(),
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    seconds, kib, message = r.stdout.split(" ", 2)
    assert "entity" in message, r.stdout + r.stderr
    assert float(seconds) < 1.0
    assert int(kib) < 100 * 1024  # peak resident memory grew by less than 100 MB


# ------------------------------------------------------------------ signals
def _default_signals() -> None:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_DFL)


@contextmanager
def running(args: list[str], tmp_path: Path, phase: str, **extra: str) -> Iterator[subprocess.Popen[str]]:
    marker = tmp_path / "marker"
    marker.unlink(missing_ok=True)
    Path(f"{marker}.sent").unlink(missing_ok=True)
    env = _env(VD_MARKER=str(marker), VD_PHASE=phase, **extra)
    # The signals' default dispositions in the child: a runner that ignores SIGINT (a shell's
    # background job without job control) passes SIG_IGN down, and Python keeps it ignored.
    p = subprocess.Popen([sys.executable, "-c", HOOK, *args], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, preexec_fn=_default_signals)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not marker.exists():
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "the command never reached the point to interrupt"
            time.sleep(0.02)
        p.marker = marker  # type: ignore[attr-defined]  # interrupt() ends the nap
        yield p
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()


def interrupt(p: subprocess.Popen[str], signum: int) -> tuple[int, str, float]:
    start = time.monotonic()
    p.send_signal(signum)
    Path(f"{p.marker}.sent").touch()  # type: ignore[attr-defined]  # the hook's nap ends
    try:
        _, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        pytest.fail("the command did not end within 30 s of the signal (deadlock?)")
    return p.returncode, err, time.monotonic() - start


SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}


@pytest.mark.parametrize(
    "name, phase",
    [("SIGTERM", "write"), pytest.param("SIGINT", "write", marks=SLOW),
     pytest.param("SIGINT", "compute", marks=SLOW), pytest.param("SIGTERM", "compute", marks=SLOW)],
)  # fmt: skip
def test_signal_to_estimate_leaves_nothing_and_keeps_the_old_output(
    mission: Path, tmp_path: Path, phase: str, name: str
) -> None:
    out = tmp_path / "est.nc"
    out.write_bytes(b"the previous output\n")
    before = digest(out)
    args = estimate_args(mission, out, "--force")
    args[args.index("--forecast") + 1] = "none"  # standard atmosphere: quicker to the write
    with running(args, tmp_path, phase) as p:
        code, err, seconds = interrupt(p, SIGNALS[name])
    assert code == 1, err
    assert "Traceback" not in err
    assert ("terminated" if name == "SIGTERM" else "aborted") in err, err
    assert seconds < 10.0, f"took {seconds:.1f} s to stop"  # the held write's nap ends at the signal
    assert leftovers(tmp_path) == []
    assert digest(out) == before


@pytest.mark.parametrize("name", ["SIGINT", pytest.param("SIGTERM", marks=SLOW)])
def test_signal_to_simulate_during_its_second_file_writes_nothing(
    mission: Path, tmp_path: Path, name: str
) -> None:
    run_dir = tmp_path / "run"
    args = ["simulate", "--scenario", str(mission / "short.toml"), "--seed", "1", "--out", str(run_dir)]
    with running(args, tmp_path, "write", VD_WRITE_NUMBER="2") as p:  # flight.nc done, truth.nc half-way
        code, err, _ = interrupt(p, SIGNALS[name])
    assert code == 1, err
    assert not run_dir.exists(), sorted(os.listdir(run_dir))  # no flight.nc alone, no empty folder
    assert leftovers(tmp_path) == []


@SLOW
def test_estimate_without_a_signal_still_writes(mission: Path, tmp_path: Path) -> None:
    """The held-signal write path, undisturbed, gives the file (and folders) as before."""
    out = tmp_path / "new" / "folder" / "est.nc"
    r = vairdata_run(*estimate_args(mission, out))
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(out) as ds:
        assert ds.sizes["time"] > 100 and np.isfinite(ds["mach"].values).all()
    assert leftovers(tmp_path) == []


# ------------------------------------------------------------------ a failing disk
def _mount_tmpfs(where: Path, options: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True)
    return r.returncode == 0


def _umount(where: Path) -> None:
    subprocess.run(["umount", str(where)], capture_output=True)


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    where = tmp_path / "small"
    if not _mount_tmpfs(where, "size=64k"):
        pytest.skip("cannot mount a tmpfs here (the ENOSPC stand-in test covers the path)")
    try:
        yield where
    finally:
        _umount(where)


@pytest.fixture
def read_only(tmp_path: Path) -> Iterator[Path]:
    where = tmp_path / "ro"
    if _mount_tmpfs(where, "size=1m,ro"):
        try:
            yield where
        finally:
            _umount(where)
        return
    if os.geteuid() == 0:
        pytest.skip("root without mount: a read-only folder cannot be made")
    where.chmod(0o555)
    try:
        yield where
    finally:
        where.chmod(0o755)


@SLOW
def test_full_disk_estimate(mission: Path, small_disk: Path) -> None:
    out = small_disk / "x" / "est.nc"
    r = vairdata_run(*estimate_args(mission, out))
    assert_one_line_error(r, str(out), "no space left on device")
    assert os.listdir(small_disk) == []


@SLOW
def test_full_disk_simulate_writes_no_partial_run(mission: Path, small_disk: Path) -> None:
    run_dir = small_disk / "run"
    r = vairdata_run("simulate", "--scenario", str(mission / "short.toml"), "--seed", "1",
                     "--out", str(run_dir))  # fmt: skip
    assert_one_line_error(r, str(run_dir), "no space left on device")
    assert os.listdir(small_disk) == []


def test_full_disk_stand_in_raising_enospc(mission: Path, tmp_path: Path) -> None:
    """Where no tmpfs can be mounted: the write raises ENOSPC (in-process stand-in)."""
    import errno

    from vairdata.io.netcdf import WriteError, write_atomic

    def full(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    target = tmp_path / "a" / "b.nc"
    with pytest.raises(WriteError, match="no space left on device") as info:
        write_atomic(target, full)
    assert "\n" not in str(info.value) and str(target) in str(info.value)
    assert os.listdir(tmp_path) == []  # neither the temporary nor the folder 'a'


@SLOW
def test_read_only_folder(mission: Path, read_only: Path) -> None:
    for out in (read_only / "est.nc", read_only / "sub" / "est.nc"):
        r = vairdata_run(*estimate_args(mission, out))
        assert_one_line_error(r, str(out), str(read_only))
        assert "read-only" in r.stderr or "permission denied" in r.stderr
    assert os.listdir(read_only) == []


@SLOW
def test_parent_that_is_a_file(mission: Path, tmp_path: Path) -> None:
    (tmp_path / "plain").write_text("x")
    out = tmp_path / "plain" / "est.nc"
    r = vairdata_run(*estimate_args(mission, out))
    assert_one_line_error(r, str(out), "is not a folder")


@SLOW
def test_bad_input_creates_no_folders(mission: Path, tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "c" / "est.nc"
    args = estimate_args(mission, out)
    args[args.index("X15")] = "NO-SUCH-VEHICLE"
    r = vairdata_run(*args)
    assert_one_line_error(r, "NO-SUCH-VEHICLE")
    assert not (tmp_path / "a").exists()


def test_output_name_with_a_newline_is_one_line(mission: Path, tmp_path: Path) -> None:
    out = tmp_path / "two\nlines.nc"
    r = vairdata_run(*estimate_args(mission, out))
    line = assert_one_line_error(r, "control character")
    assert "two\\nlines.nc" in line
    assert os.listdir(tmp_path) == []


def test_a_missing_force_control_through_the_command(mission: Path, tmp_path: Path) -> None:
    """The X15's side force reads delta_left_aileron (issue 25, "Controls"): a log without it
    is refused by the filter's method in one line naming it and ``--assume``, nothing written;
    with ``--assume delta_left_aileron=0`` it is estimated."""
    with xr.open_dataset(mission / "flight.nc", decode_times=False) as ds:
        bad = ds.load().drop_vars("delta_left_aileron")
    flight = tmp_path / "no_aileron.nc"
    bad.to_netcdf(flight)
    out = tmp_path / "run" / "ekf.nc"
    args = estimate_args(mission, out, method="ekf")
    args[1] = str(flight)
    assert_one_line_error(vairdata_run(*args), "delta_left_aileron", "--assume delta_left_aileron=0")
    assert sorted(os.listdir(tmp_path)) == ["no_aileron.nc"]
    r = vairdata_run(*args, "--assume", "delta_left_aileron=0", timeout=300)
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(out) as est:
        assert np.all(np.isfinite(est["alpha"].values))


# ------------------------------------------------------------------ other inputs
@pytest.mark.parametrize("flag", ["--forecast", pytest.param("--config", marks=SLOW)])
def test_special_files_refused_at_once(mission: Path, tmp_path: Path, flag: str) -> None:
    """A named pipe as --forecast hung; --config /dev/zero read until memory ran out."""
    out = tmp_path / "est.nc"
    args = estimate_args(mission, out)
    if flag == "--forecast":
        value = str(tmp_path / "forecast.grib2")
        os.mkfifo(value)
        args[args.index("--forecast") + 1] = value
    else:
        value = "/dev/zero"
        args += [flag, value]
    start = time.monotonic()
    r = vairdata_run(*args, timeout=60)
    assert time.monotonic() - start < 30
    assert_one_line_error(r, value, "not a regular file", f"'{flag}'")
    assert not out.exists()


@SLOW
def test_process_substitution_forecast_refused(mission: Path, tmp_path: Path) -> None:
    """``--forecast <(cat forecast.grib2)``: a pipe at /dev/fd/N, refused (was a false decoder crash)."""
    out = tmp_path / "est.nc"
    read, write = os.pipe()
    try:
        args = estimate_args(mission, out)
        args[args.index("--forecast") + 1] = f"/dev/fd/{read}"
        r = subprocess.run([sys.executable, "-c", HOOK, *args], env=_env(), capture_output=True, text=True,
                           timeout=60, pass_fds=(read,))  # fmt: skip
    finally:
        os.close(read)
        os.close(write)
    assert_one_line_error(r, f"/dev/fd/{read}", "not a regular file")


@pytest.mark.parametrize(
    "t0", ["now", *(pytest.param(t, marks=SLOW) for t in ("today", "1172311200", "2007-02-30T10:00:00Z"))]
)
def test_t0_iso_8601_only(mission: Path, tmp_path: Path, t0: str) -> None:
    r = vairdata_run(*estimate_args(mission, tmp_path / "est.nc", "--t0", t0))
    assert_one_line_error(r, "'time'", "--t0")


@pytest.mark.parametrize(
    "address", ["not-an-address", *(pytest.param(a, marks=SLOW) for a in ("tcp://host", "tcp://h:99999", "http://h:1"))]
)
def test_scheduler_address_validated_before_anything_is_written(
    mission: Path, tmp_path: Path, address: str
) -> None:
    out = tmp_path / "mc"
    r = vairdata_run("montecarlo", "--scenario", str(mission / "short.toml"), "--runs", "2",
                     "--scheduler", address, "--out", str(out), timeout=60)  # fmt: skip
    assert_one_line_error(r, address, "'--scheduler'")
    assert not out.exists()  # neither campaign.json nor runs/


def _shifted(path: Path, dest: Path, origin: str) -> Path:
    with xr.open_dataset(path, decode_times=False) as ds:
        ds = ds.load()
    ds["time"].attrs["units"] = f"seconds since {origin}"
    ds.to_netcdf(dest)
    return dest


@pytest.fixture(scope="module")
def estimate_file(mission: Path) -> Path:
    from vairdata.cli.main import main

    est = mission / "basic.nc"
    try:
        main(estimate_args(mission, est))
    except SystemExit as exc:
        assert not exc.code
    return est


def test_evaluate_checks_absolute_time(mission: Path, estimate_file: Path, tmp_path: Path) -> None:
    est = estimate_file
    # another flight's truth: same relative times, another day
    other = _shifted(mission / "truth.nc", tmp_path / "other_truth.nc", "2010-03-05T10:00:00Z")
    r = vairdata_run("evaluate", str(est), "--truth", str(other), "--t-start", "1")
    assert_one_line_error(r, str(other), "do not overlap")


@pytest.mark.parametrize("t_start", [pytest.param(t, marks=SLOW) for t in ("nan", "1e9", "inf")])
def test_evaluate_t_start_must_leave_samples(mission: Path, estimate_file: Path, t_start: str) -> None:
    truth = str(mission / "truth.nc")
    r = vairdata_run("evaluate", str(estimate_file), "--truth", truth, "--t-start", t_start)
    assert_one_line_error(r, "'--t-start'")


@SLOW
def test_evaluate_aligns_a_truth_with_another_origin(
    mission: Path, estimate_file: Path, tmp_path: Path
) -> None:
    """The same truth counted from an origin 2 s earlier gives the same statistics."""
    import json

    est = estimate_file
    with xr.open_dataset(mission / "truth.nc", decode_times=False) as ds:
        ds = ds.load()
    units = ds["time"].attrs["units"]
    origin = np.datetime64(units.split("since", 1)[1].strip().rstrip("Z"))
    ds["time"] = ("time", ds["time"].values + 2.0, ds["time"].attrs)
    ds["time"].attrs["units"] = f"seconds since {origin - np.timedelta64(2, 's')!s}Z"
    moved = tmp_path / "moved_truth.nc"
    ds.to_netcdf(moved)
    same = [vairdata_run("evaluate", str(est), "--truth", str(t), "--t-start", "1", "--json")
            for t in (mission / "truth.nc", moved)]  # fmt: skip
    a, b = (json.loads(r.stdout) for r in same)
    assert a["alpha"]["rms"] == pytest.approx(b["alpha"]["rms"], rel=1e-9, abs=1e-12)
    assert a["tas"]["n"] == b["tas"]["n"] > 0
