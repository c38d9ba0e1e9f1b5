"""``tumble experiment NAME --out DIR``: one of the paper's experiments, in the sim.

NAME comes from executor.experiments.registry; the trials run in worker processes (``--workers``,
default the core count) or on an existing Dask cluster (``--cluster ADDRESS``), with a progress
bar on stderr; DIR gets ``NAME.json`` (one row per cell), ``NAME.trials.jsonl``, the PNG plots
and ``report.md`` (docs/experiments.md).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

from executor.experiments import registry
from executor.experiments.base import failed, seeded
from executor.experiments.report import RunInfo, out_dir, write
from executor.experiments.runner import run_trials
from lattice_planner.cli.args import argtype, parse_count, parse_seed


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="run one of the paper's experiments in the sim (Table III, the frequency window, ...)",
        description="Run one of the paper's experiments in the in-process simulator: every "
        "trial in a worker process (or on a Dask cluster), one row per cell in DIR/NAME.json, "
        "PNG plots and a report section beside the paper's numbers in DIR/report.md.",
        exit_codes={
            0: "the sweep ran (failed trials are counted in the rows, not an error)",
            1: "the Dask cluster or the simulator is unavailable",
            2: "bad input: unknown experiment, bad numbers, an --out that is not a folder",
        },
    )
    p.add_argument("name", metavar="NAME", choices=registry.names(), help="the experiment")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (made if missing)")
    p.add_argument(
        "--trials",
        type=argtype(parse_count, "--trials"),
        default=None,
        metavar="N",
        help="trials per cell (default: the experiment's own)",
    )
    p.add_argument("--quick", action="store_true", help="a reduced grid that runs in minutes")
    p.add_argument(
        "--workers",
        type=argtype(parse_count, "--workers"),
        default=None,
        metavar="N",
        help="worker processes on this machine (default: the core count)",
    )
    p.add_argument(
        "--cluster",
        default=None,
        metavar="ADDRESS",
        help="run the trials on the Dask distributed scheduler at ADDRESS (tcp://host:port) "
        "instead of local processes (needs tumble-stack[cluster]; default: local processes)",
    )
    p.add_argument(
        "--seed",
        type=argtype(parse_seed, "--seed"),
        default=7,
        metavar="N",
        help="base seed of the trials' perturbations (default 7)",
    )
    p.add_check(_check)
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if args.cluster is not None and args.workers is not None:
        raise argparse.ArgumentTypeError("--workers is for local processes; not with --cluster")


def run(args: argparse.Namespace) -> int:
    experiment = registry.load(args.name)
    out = out_dir(args.out)
    trials = seeded(experiment.plan(trials=args.trials, quick=args.quick), args.seed)
    workers = args.workers or os.cpu_count() or 1
    where = (
        f"the Dask cluster at {args.cluster}"
        if args.cluster
        else f"{min(workers, len(trials))} local worker process(es)"
    )
    print(f"{experiment.title}: {len(trials)} trials on {where}", file=sys.stderr)
    t0 = time.perf_counter()
    results = run_trials(experiment, trials, workers=workers, cluster=args.cluster)
    wall = time.perf_counter() - t0
    rows = experiment.summarise(trials, results)
    section = experiment.report(rows, out)
    info = RunInfo(
        command=_command(args),
        trials=len(trials),
        failed=sum(failed(r) for r in results),
        where=where,
        wall_s=wall,
        seed=args.seed,
    )
    report = write(
        out,
        name=experiment.name,
        title=experiment.title,
        rows=rows,
        trials=trials,
        results=results,
        section=section,
        info=info,
    )
    print(section)
    print(f"\n{len(rows)} rows in {out / (experiment.name + '.json')}; report {report}")
    print(f"wall time {wall:.1f} s")
    return 0


def _command(args: argparse.Namespace) -> str:
    """The command line that ran (as typed when it came from the shell)."""
    if sys.argv[1:2] == ["experiment"]:
        return "tumble " + shlex.join(sys.argv[1:])
    return f"tumble experiment {args.name} --out {shlex.quote(str(args.out))}"
