"""``python -m bench [NAME ...] [--quick] [--out DIR]`` (``make bench``): see ``bench/__init__.py``."""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import os
import platform
import sys
import time
import traceback
from pathlib import Path
from typing import List, Optional

from . import isolate_ros, machine_load

BENCHMARKS = (
    "lockstep",
    "realtime",
    "drive",
    "canopen",
    "nogil",
    "offline",
    "design",
    "shutdown",
    "sweep",
    "liveview",
)


def _markdown_table(figures) -> str:
    lines = [
        "| benchmark | figure | value | target | fraction of floor | ratio / baseline |",
        "|---|---|---|---|---|---|",
    ]
    for f in figures:
        value = "n/a" if f.value != f.value else f"{f.value:,.4g} {f.unit}".strip()
        target = f"{f.target} {f.unit} ({'met' if f.met else 'missed'})" if f.target else ""
        ratio = f"{f.ratio:.3g}x {f.baseline}" if f.baseline and f.ratio == f.ratio else ""
        fraction = f.extra.get("fraction_of_floor")
        floor = (
            f"{fraction:.3g} of {f.extra['floor_steps_per_s']:,.0f} {f.unit}"
            if isinstance(fraction, float) and fraction == fraction
            else ""
        )
        lines.append(f"| {f.benchmark} | {f.name.strip()} | {value} | {target} | {floor} | {ratio} |")
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    parser.add_argument(
        "names",
        nargs="*",
        choices=[*BENCHMARKS, []],
        metavar="NAME",
        help=f"benchmarks to run (default: all): {', '.join(BENCHMARKS)}",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="short runs and fewer variants (for development; figures are noisier)",
    )
    parser.add_argument(
        "--runs",
        type=int,
        default=0,
        metavar="N",
        help="shutdown: lockstep runs (real-time runs: N / 2.5; default 50)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("runs/bench"),
        help="directory for bench.json, bench.md and the PNG figures",
    )
    args = parser.parse_args(argv)
    names = args.names or list(BENCHMARKS)
    domain = isolate_ros()
    print(
        f"bench: {', '.join(names)}{' (quick)' if args.quick else ''}; DDS domain {domain}; {machine_load()}",
        flush=True,
    )
    figures = []
    started = time.monotonic()
    loads, failed = {}, {}
    args.out.mkdir(parents=True, exist_ok=True)
    for name in names:
        module = importlib.import_module(f"bench.{name}")
        print(f"\n== {name} ==  ({machine_load()})", flush=True)
        t0 = time.monotonic()
        options = {"runs": args.runs} if name == "shutdown" else {}
        try:
            figures += module.run(quick=args.quick, out_dir=args.out, **options)
        except Exception as error:  # one benchmark's failure must not lose the others' figures
            failed[name] = f"{type(error).__name__}: {error}"
            traceback.print_exc()
            print(f"bench: {name} failed ({failed[name]}); going on with the others", flush=True)
        loads[name] = machine_load()
        print(f"   ({name}: {time.monotonic() - t0:.1f} s; after: {loads[name]})", flush=True)
        # Written after every benchmark: a long run stopped or failing later keeps these.
        _write_report(args.out, args.quick, names, loads, failed, started, figures)
    missed = [f for f in figures if f.met is False]
    print(
        f"\nbench: {len(figures)} figures, {len(missed)} below target; "
        f"{args.out / 'bench.json'}; {machine_load()}"
    )
    for f in missed:
        print(f"  missed: {f.benchmark}: {f.name.strip()} = {f.value:.4g} {f.unit} (target {f.target})")
    for name, problem in failed.items():
        print(f"  failed: {name}: {problem}")
    return 1 if failed else 0


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def host() -> dict:
    """The machine a run's figures belong to (the docs' benchmarks page names it)."""
    return {
        "name": platform.node(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def _write_report(
    out: Path, quick: bool, names: List[str], loads: dict, failed: dict, started: float, figures: list
) -> None:
    """``bench.json`` and ``bench.md`` of the benchmarks run so far (``failed``: name -> error)."""
    report = {
        "quick": quick,
        "benchmarks": names,
        "host": host(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "load_after": loads,
        "failed": failed,
        "elapsed_s": round(time.monotonic() - started, 1),
        "figures": [f.to_dict() for f in figures],
    }
    (out / "bench.json").write_text(json.dumps(report, indent=2, default=str))
    (out / "bench.md").write_text(_markdown_table(figures) + "\n")


if __name__ == "__main__":
    sys.exit(main())
