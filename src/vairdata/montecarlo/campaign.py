"""Monte Carlo campaigns on dask.distributed: map runs, persist each, resume, aggregate.

A campaign is ``runs`` independent runs of a *run function*

    run_fn(scenario: dict, run_index: int, seed: int, options: dict) -> RunResult (dict)

(by default :func:`vairdata.montecarlo.runner.run_one`: simulate -> estimate with every
method -> evaluate). The engine knows nothing of what a run does; it

* derives the seeds: ``numpy.random.SeedSequence(campaign_seed).spawn(runs)[i]`` is run
  ``i``'s seed sequence; its two children seed the dispersion draws and the simulation
  (``seed`` passed to the run function is a 32-bit integer from the second child), so
  run ``i`` is the same whatever ``runs`` is and wherever it runs;
* draws the run's dispersions (:mod:`vairdata.montecarlo.dispersions`) and applies them
  to the nominal scenario;
* maps the runs on a dask.distributed cluster: a ``LocalCluster`` of ``workers``
  processes on 127.0.0.1 by default, or an existing one given by its scheduler address;
* writes each run's record, as it completes, to ``OUT/runs/run_NNNNN.json`` (or
  ``run_NNNNN.failed.json`` with the error, traceback and seed), atomically; a run whose
  file exists is not run again, so an interrupted campaign resumes where it stopped;
* aggregates every record into ``OUT/campaign.nc`` and ``OUT/summary.json``
  (:mod:`vairdata.montecarlo.aggregate`).

``OUT/campaign.json`` records the campaign's definition; resuming into a directory whose
definition differs (scenario, dispersions, seed, options, run function) is refused.
"""

from __future__ import annotations

import importlib
import json
import logging
import math
import os
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vairdata.errors import InputError, VairdataError
from vairdata.io.netcdf import write_bytes_atomic
from vairdata.montecarlo.dispersions import apply_dispersions, parse_dispersions

log = logging.getLogger(__name__)

RunFunction = Callable[[dict[str, Any], int, int, dict[str, Any]], Mapping[str, Any]]

DEFAULT_RUN_FUNCTION = "vairdata.montecarlo.runner:run_one"
MANIFEST = "campaign.json"
RUNS_DIR = "runs"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class CampaignSpec:
    """The definition of a campaign.

    Attributes
    ----------
    scenario
        Nominal scenario parameters (nested, TOML types), handed to the run function
        after the dispersions are applied.
    runs
        Number of runs.
    seed
        Campaign seed (>= 0).
    dispersions
        The ``[dispersions]`` table (see :mod:`vairdata.montecarlo.dispersions`).
    options
        JSON-able settings handed unchanged to every run (methods, filter config...).
    run_function
        ``"module:attribute"`` of the run function; workers import it.
    name
        Scenario name, for the summary.
    source
        Where the scenario came from, for error messages.
    """

    scenario: Mapping[str, Any]
    runs: int
    seed: int = 0
    dispersions: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)
    run_function: str = DEFAULT_RUN_FUNCTION
    name: str = "campaign"
    source: str = "<dict>"

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or self.runs < 1:
            raise InputError(f"must be an integer >= 1, got {self.runs!r}", field="--runs")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"must be an integer >= 0, got {self.seed!r}", field="--seed")
        # validate early: every dispersed key must exist in the nominal scenario
        apply_dispersions(
            self.scenario,
            parse_dispersions(self.dispersions, self.source),
            run_seeds(self.seed, 0)[0],
            self.source,
        )

    def definition(self) -> dict[str, Any]:
        """What must match for a directory to be resumed (everything but ``runs``)."""
        return _jsonable(
            {
                "name": self.name,
                "scenario": dict(self.scenario),
                "seed": self.seed,
                "dispersions": dict(self.dispersions),
                "options": dict(self.options),
                "run_function": self.run_function,
            }
        )


@dataclass(frozen=True)
class CampaignOutcome:
    """What :func:`run_campaign` did.

    Attributes
    ----------
    out_dir
        The campaign directory.
    ran, skipped
        Runs executed now, and runs already on disk.
    failed
        Indices of failed runs (now or before).
    summary
        The aggregated summary (as written to ``summary.json``).
    wall_time_s
        Time spent mapping the runs.
    """

    out_dir: Path
    ran: int
    skipped: int
    failed: list[int]
    summary: dict[str, Any]
    wall_time_s: float


def run_seeds(campaign_seed: int, index: int) -> tuple[np.random.SeedSequence, int]:
    """Seeds of run ``index``: the dispersion seed sequence and the simulation seed.

    Identical to ``SeedSequence(campaign_seed).spawn(n)[index].spawn(2)`` for any
    ``n > index``; the simulation seed is the first 32-bit word of the second child.
    """
    disp = np.random.SeedSequence(campaign_seed, spawn_key=(index, 0))
    sim = np.random.SeedSequence(campaign_seed, spawn_key=(index, 1))
    return disp, int(sim.generate_state(1, np.uint32)[0])


def resolve_run_function(spec: str | RunFunction) -> RunFunction:
    """Import ``"module:attribute"`` (or pass a callable through)."""
    if callable(spec):
        return spec
    module, _, attr = str(spec).partition(":")
    if not module or not attr:
        raise InputError(f"expected 'module:function', got {spec!r}", field="--run-function")
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"cannot import {spec!r}: {exc}", field="--run-function") from None
    if not callable(fn):
        raise InputError(f"{spec!r} is not callable", field="--run-function")
    return fn


def execute_run(
    run_fn: str | RunFunction,
    scenario: Mapping[str, Any],
    dispersions: Mapping[str, Any],
    options: Mapping[str, Any],
    campaign_seed: int,
    index: int,
    source: str = "<dict>",
) -> dict[str, Any]:
    """One run, as executed on a worker: draw dispersions, call the run function.

    Never raises for a failure of the run itself: the returned record has
    ``status = "failed"`` with the error and traceback.
    """
    disp_seed, sim_seed = run_seeds(campaign_seed, index)
    record: dict[str, Any] = {"run": index, "seed": sim_seed, "campaign_seed": campaign_seed}
    t0 = time.perf_counter()
    c0 = time.process_time()
    try:
        disps = parse_dispersions(dispersions, source)
        dispersed, drawn = apply_dispersions(scenario, disps, disp_seed, source)
        record["dispersion"] = _jsonable(drawn)
        fn = resolve_run_function(run_fn)
        result = fn(dispersed, index, sim_seed, dict(options))
        record["result"] = _jsonable(dict(result))
        record["status"] = "ok"
    except Exception as exc:
        record["status"] = "failed"
        record["error"] = f"{type(exc).__name__}: {exc}"
        record["traceback"] = traceback.format_exc()
    record["elapsed_s"] = time.perf_counter() - t0
    record["cpu_s"] = time.process_time() - c0
    record["host"] = os.uname().nodename
    record["worker"] = _worker_address()
    return record


def _worker_address() -> str | None:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):  # not on a dask worker
        return None


def run_path(out_dir: Path, index: int, failed: bool = False) -> Path:
    """File of run ``index``'s record."""
    return Path(out_dir) / RUNS_DIR / (f"run_{index:05d}" + (".failed.json" if failed else ".json"))


def completed_runs(out_dir: Path) -> tuple[set[int], set[int]]:
    """Indices of the runs with a record on disk: ``(succeeded, failed)``."""
    ok: set[int] = set()
    bad: set[int] = set()
    folder = Path(out_dir) / RUNS_DIR
    if not folder.is_dir():
        return ok, bad
    for p in folder.iterdir():
        name = p.name
        if not name.startswith("run_") or name.startswith("."):
            continue
        stem = name[4:].split(".", 1)
        if not stem[0].isdigit():
            continue
        if len(stem) > 1 and stem[1] == "json":
            ok.add(int(stem[0]))
        elif len(stem) > 1 and stem[1] == "failed.json":
            bad.add(int(stem[0]))
    return ok, bad - ok


def write_record(out_dir: Path, record: Mapping[str, Any]) -> Path:
    """Persist one run's record atomically; a success replaces an earlier failure."""
    index = int(record["run"])
    failed = record.get("status") != "ok"
    path = run_path(out_dir, index, failed)
    text = json.dumps(_jsonable(dict(record)), indent=1, sort_keys=True)
    write_bytes_atomic(text.encode("utf-8"), path, force=True)
    if not failed:
        run_path(out_dir, index, True).unlink(missing_ok=True)
    return path


def read_record(path: Path) -> dict[str, Any]:
    """Read one run's record."""
    with open(path, encoding="utf-8") as fh:
        return dict(json.load(fh))


def _check_manifest(out_dir: Path, spec: CampaignSpec) -> None:
    path = out_dir / MANIFEST
    definition = spec.definition()
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"unreadable campaign definition ({exc})", path) from None
        old_def = old.get("definition", {})
        for key in definition:
            if old_def.get(key) != definition[key]:
                raise InputError(
                    "this directory holds a different campaign (use another --out, or the same settings "
                    "to resume it)",
                    path,
                    key,
                )
    manifest = {"format": FORMAT_VERSION, "runs": spec.runs, "definition": definition}
    write_bytes_atomic(json.dumps(manifest, indent=1, sort_keys=True).encode(), path, force=True)


@contextmanager
def open_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A dask.distributed ``Client``: to ``scheduler`` if given, else on a new LocalCluster.

    The LocalCluster runs ``workers`` single-threaded worker processes (default: the
    number of CPUs) with the scheduler on 127.0.0.1 (its HTTP server on a random
    loopback port).
    """
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise InputError(
                f"cannot connect to the dask scheduler ({exc})", scheduler, "--scheduler"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        # distributed always serves HTTP (health, metrics); a random loopback port keeps
        # two campaigns on one machine from contending for :8787
        dashboard_address="127.0.0.1:0",
        silence_logs=logging.ERROR,
    )
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


class _Progress:
    """Progress on the terminal (rich), or nothing."""

    def __init__(self, total: int, done: int, enabled: bool) -> None:
        self.enabled = enabled
        self.failed = 0
        if not enabled:
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(
            TextColumn("[bold]runs"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failed]} failed"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
        )
        self.task = self.bar.add_task("runs", total=total, completed=done, failed=0)

    def __enter__(self) -> _Progress:
        if self.enabled:
            self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.enabled:
            self.bar.stop()

    def advance(self, failed: bool) -> None:
        self.failed += int(failed)
        if self.enabled:
            self.bar.update(self.task, advance=1, failed=self.failed)


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    retry_failed: bool = False,
    progress: bool = False,
    run_fn: RunFunction | None = None,
    worker_timeout_s: float = 60.0,
) -> CampaignOutcome:
    """Run (or resume) a campaign and aggregate it.

    Parameters
    ----------
    spec
        The campaign.
    out_dir
        Campaign directory (created); records in ``runs/``, results in ``campaign.nc``
        and ``summary.json``.
    scheduler
        Address of an existing dask scheduler (``tcp://host:port``); default: a new
        LocalCluster with ``workers`` processes.
    client
        An existing ``distributed.Client`` to use instead (not closed).
    retry_failed
        Run again the runs recorded as failed (by default they stay recorded).
    progress
        Show a progress bar.
    run_fn
        A callable to use instead of importing ``spec.run_function`` (it must be
        picklable to the workers).
    worker_timeout_s
        How long to wait for the first worker of the cluster.
    """
    from vairdata.montecarlo.aggregate import aggregate_campaign

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / RUNS_DIR).mkdir(exist_ok=True)
    _check_manifest(out, spec)
    fn: str | RunFunction = run_fn if run_fn is not None else spec.run_function
    if run_fn is None:
        resolve_run_function(spec.run_function)  # fail early (exit 2) on a bad name
    ok, bad = completed_runs(out)
    skip = ok | (set() if retry_failed else bad)
    pending = [i for i in range(spec.runs) if i not in skip]
    skipped = spec.runs - len(pending)
    t0 = time.perf_counter()
    ran = 0
    if pending:
        log.info("campaign %s: %d runs to do, %d already on disk", out, len(pending), skipped)
        ctx = _borrowed(client) if client is not None else open_client(scheduler, workers)
        try:
            with ctx as cl:
                _preflight(cl, spec.run_function if run_fn is None else None, worker_timeout_s)
                with _Progress(spec.runs, skipped, progress) as bar:
                    ran = _map_runs(cl, fn, spec, out, pending, bar)
        except KeyboardInterrupt:
            ok, bad = completed_runs(out)
            log.warning(
                "interrupted: %d of %d runs on disk in %s; run the same command again to resume",
                len(ok | bad),
                spec.runs,
                out / RUNS_DIR,
            )
            raise
    wall = time.perf_counter() - t0
    summary = aggregate_campaign(out, spec.runs, name=spec.name, wall_time_s=wall)
    failed = [int(f["run"]) for f in summary["failures"]]
    return CampaignOutcome(out, ran, skipped, failed, summary, wall)


@contextmanager
def _borrowed(client: Any) -> Iterator[Any]:
    yield client


def _importable(run_function: str) -> bool:
    resolve_run_function(run_function)
    return True


def _preflight(client: Any, run_function: str | None, worker_timeout_s: float) -> None:
    """Wait for a worker; check that every worker can import the run function."""
    try:
        client.wait_for_workers(1, timeout=worker_timeout_s)
    except TimeoutError:
        raise VairdataError(f"no dask worker joined the scheduler within {worker_timeout_s:g} s") from None
    if run_function is None:
        return
    try:
        client.run(_importable, run_function)
    except Exception as exc:  # re-raised from the worker
        raise InputError(f"a dask worker cannot run the campaign: {exc}", field="--scheduler") from None


def _map_runs(
    client: Any, fn: str | RunFunction, spec: CampaignSpec, out: Path, pending: list[int], bar: _Progress
) -> int:
    from distributed import as_completed

    scenario = dict(spec.scenario)
    token = uuid.uuid4().hex[:8]
    index_of: dict[str, int] = {}
    futures = []
    for i in pending:
        key = f"vairdata-run-{i:05d}-{token}"
        fut = client.submit(
            execute_run,
            fn,
            scenario,
            dict(spec.dispersions),
            dict(spec.options),
            spec.seed,
            i,
            spec.source,
            key=key,
            pure=False,
            retries=0,
        )
        index_of[fut.key] = i
        futures.append(fut)
    done = 0
    try:
        for fut in as_completed(futures):
            i = index_of[fut.key]
            try:
                record = fut.result()
            except Exception as exc:  # the worker died (KilledWorker) or the task could not run
                _, sim_seed = run_seeds(spec.seed, i)
                record = {
                    "run": i,
                    "seed": sim_seed,
                    "campaign_seed": spec.seed,
                    "status": "failed",
                    "error": f"{type(exc).__name__}: {exc}",
                    "traceback": "".join(traceback.format_exception(exc)),
                }
            write_record(out, record)
            if record.get("status") != "ok":
                log.warning("run %d (seed %s) failed: %s", i, record.get("seed"), record.get("error"))
            bar.advance(record.get("status") != "ok")
            fut.release()
            done += 1
    finally:
        for fut in futures:
            if not fut.done():
                fut.cancel()
    return done


def _jsonable(value: Any) -> Any:
    """Plain JSON types: arrays to lists, numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, bool | int | str) or value is None:
        return value
    return str(value)
