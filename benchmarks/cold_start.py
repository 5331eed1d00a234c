"""Where a cold ``vairdata estimate`` spends its time: numba's compilations, per function.

Runs ``vairdata estimate`` of a flight in this process with an empty numba cache (a fresh
``NUMBA_CACHE_DIR`` unless one is set) and records numba's ``numba:compile`` events: per
dispatcher and signature the CPU time of its compilation, inclusive (with the callees it
compiles) and self (without them), and per compiler pass the self CPU time. Prints a table
(and ``--json`` the records)::

    vairdata simulate --scenario dtft1 --seed 1 --out run
    python benchmarks/cold_start.py run/flight.nc run/forecast.grib2 [--vehicle X15] [--json out.json]

CPU time is ``time.process_time`` (this process; a loaded host's other jobs do not enter it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import defaultdict
from typing import Any


def _time_llvm(acc: dict[str, dict[str, float]]) -> None:
    """Wrap numba's code-library steps with CPU timers, per library: the function passes of each
    added IR module, the optimisation of the linked module, the machine code (MCJIT)."""
    from numba.core import codegen, lowering

    def wrap(cls: Any, meth: str, key: str, count: bool = False) -> None:
        orig = getattr(cls, meth)

        def timed(self: Any, *a: Any, **k: Any) -> Any:
            t0 = time.process_time()
            try:
                return orig(self, *a, **k)
            finally:
                lib = getattr(self, "library", self)
                name = getattr(lib, "name", "?")
                acc[name][key] += time.process_time() - t0
                if count:
                    acc[name]["kinstr"] = sum(len(list(b.instructions)) for f in self._final_module.functions
                                              for b in f.blocks) / 1e3  # fmt: skip

        setattr(cls, meth, timed)

    wrap(codegen.CPUCodeLibrary, "_optimize_functions", "fpass")
    wrap(codegen.CPUCodeLibrary, "_optimize_final_module", "modopt", count=True)
    wrap(codegen.JITCodeLibrary, "_finalize_specific", "mcode")
    wrap(lowering.Lower, "lower", "lower")


def _time_inlines(acc: dict[str, list[float]]) -> None:
    """Wrap numba's IR inliner (``inline="always"``) with a CPU timer per inlined function (self:
    without the inlines nested in it), and a count of its inlined copies."""
    from numba.core import inline_closurecall as icc

    orig = icc.InlineWorker.inline_function
    depth: list[float] = []

    def timed(self: Any, caller_ir: Any, block: Any, i: int, function: Any, *a: Any, **k: Any) -> Any:
        t0 = time.process_time()
        depth.append(0.0)
        try:
            return orig(self, caller_ir, block, i, function, *a, **k)
        finally:
            dt = time.process_time() - t0
            nested = depth.pop()
            if depth:
                depth[-1] += dt
            name = f"{function.__module__.replace('vairdata.', '')}.{function.__qualname__}"
            rec = acc.setdefault(name, [0.0, 0])
            rec[0] += dt - nested
            rec[1] += 1

    icc.InlineWorker.inline_function = timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("flight")
    ap.add_argument("forecast")
    ap.add_argument("--vehicle", default="X15")
    ap.add_argument("--json", default=None)
    ap.add_argument("--top", type=int, default=30)
    args = ap.parse_args()
    c_start, w_start = time.process_time(), time.perf_counter()
    if "NUMBA_CACHE_DIR" not in os.environ:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="vairdata-cold-")
    from numba.core import event as ev

    records: list[dict[str, Any]] = []
    passes: dict[str, float] = defaultdict(float)
    stack: list[dict[str, Any]] = []

    class Compiles(ev.Listener):
        def on_start(self, event: Any) -> None:
            d = event.data
            disp = d["dispatcher"]
            name = f"{disp.py_func.__module__.replace('vairdata.', '')}.{disp.py_func.__qualname__}"
            rec = {"function": name, "args": [str(a) for a in d["args"]], "t0": time.process_time(),
                   "nested": 0.0, "depth": len(stack)}  # fmt: skip
            stack.append(rec)

        def on_end(self, event: Any) -> None:
            rec = stack.pop()
            rec["cpu_s"] = time.process_time() - rec.pop("t0")
            rec["self_s"] = rec["cpu_s"] - rec["nested"]
            if stack:
                stack[-1]["nested"] += rec["cpu_s"]
            records.append(rec)

    pstack: list[list[Any]] = []

    class Passes(ev.Listener):
        def on_start(self, event: Any) -> None:
            pstack.append([event.data["name"], time.process_time(), len(records), _nested_total()])

        def on_end(self, event: Any) -> None:
            name, t0, _n, nested0 = pstack.pop()
            passes[name] += (time.process_time() - t0) - (_nested_total() - nested0)

    nested_total = [0.0]

    def _nested_total() -> float:
        # CPU of compilations finished so far at any depth below the current pass's function
        return sum(r["cpu_s"] for r in records if r["depth"] == len(stack))

    llvm: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    _time_llvm(llvm)
    inlines: dict[str, list[float]] = {}
    _time_inlines(inlines)
    ev.register("numba:compile", Compiles())
    ev.register("numba:run_pass", Passes())
    from vairdata.cli.main import main as cli_main

    out = os.path.join(tempfile.mkdtemp(prefix="vairdata-cold-out-"), "est.nc")
    argv = ["-q", "estimate", args.flight, "--forecast", args.forecast, "--vehicle", args.vehicle,
            "--out", out]  # fmt: skip
    try:
        cli_main(argv)
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise
    c_total, w_total = time.process_time() - c_start, time.perf_counter() - w_start
    del nested_total
    top = [r for r in records if r["depth"] == 0]
    compile_cpu = sum(r["cpu_s"] for r in top)
    print(f"process CPU {c_total:.1f} s, wall {w_total:.1f} s; numba compilation CPU {compile_cpu:.1f} s "
          f"({len(records)} compilations, {len(top)} at top level)")  # fmt: skip
    counts: dict[str, int] = defaultdict(int)
    for r in records:
        counts[r["function"]] += 1
    print(f"\n{'self CPU s':>10} {'incl. s':>8} {'n':>3}  function (signature, shortened)")
    for r in sorted(records, key=lambda r: -r["self_s"])[: args.top]:
        sig = ", ".join(a if len(a) < 40 else a[:37] + "..." for a in r["args"])
        n = counts[r["function"]]
        print(f"{r['self_s']:10.2f} {r['cpu_s']:8.2f} {n:3d}  {r['function']}({sig[:150]})")
    print(f"\n{'self CPU s':>10}  compiler pass")
    for name, t in sorted(passes.items(), key=lambda kv: -kv[1])[:12]:
        print(f"{t:10.2f}  {name}")
    print(f"\n{'lower':>6} {'fpass':>6} {'modopt':>6} {'mcode':>6} {'kinstr':>6}  library "
          "(CPU s; thousand LLVM instructions after optimisation)")  # fmt: skip
    keys = ("lower", "fpass", "modopt", "mcode", "kinstr")
    for name, t in sorted(llvm.items(), key=lambda kv: -sum(kv[1][k] for k in keys[:4]))[:16]:
        print(" ".join(f"{t[k]:6.2f}" for k in keys), f" {name[:90]}")
    print(f'\n{"self CPU s":>10} {"copies":>6}  inlined function (inline="always")')
    for name, (t, n) in sorted(inlines.items(), key=lambda kv: -kv[1][0])[:12]:
        print(f"{t:10.2f} {n:6d}  {name}")
    tot = {k: sum(t[k] for t in llvm.values()) for k in ("lower", "fpass", "modopt", "mcode")}
    print("total", {k: round(v, 1) for k, v in tot.items()})
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"process_cpu_s": c_total, "process_wall_s": w_total, "compile_cpu_s": compile_cpu,
                       "compilations": records, "passes": passes, "llvm": llvm, "inlines": inlines},
                      fh, indent=1)  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
