"""``piezotrack sweep``: a grid of plants x seeds x methods x settings x trajectories on Ray."""

from __future__ import annotations

import argparse
import logging

from piezotrack.cli.options import add_command, add_count_option, add_ray_options, ray_settings
from piezotrack.cli.paths import check_inputs, check_output_dir

log = logging.getLogger(__name__)

ONE_LINE = "run a grid of trials (plants x seeds x methods x settings x trajectories) on Ray"

DESCRIPTION = """\
Run every trial of a sweep SPEC (a TOML file: plants, seeds, methods with
settings, trajectories; see sweeps/tiny.toml and piezotrack.sweep.spec) on
Ray: a local instance by default (--num-cpus, default all cores), or an
existing cluster (--address). Each trial records training excitation on its
plant, fits its method and scores it (measured and true erms, emax, eaver,
and plain PID's on the same trajectory) on each trajectory.

Output in DIR: trials/<key>.json per finished trial (key: a hash of all the
trial's parameters), results.csv (one row per trial x trajectory, written
atomically), summary.md (mean over seeds) and erms_<plant>.png. Results are
cached: run the same SPEC on the same DIR again (after a crash, a kill, or
with trials added) and only the missing or failed trials run.

Needs the optional extra: pip install 'piezotrack[ray]'.
"""

EXAMPLES = """\
examples:
  piezotrack sweep sweeps/tiny.toml --out tiny_sweep --num-cpus 2
  piezotrack sweep sweeps/presets_default_flow.toml --out presets --address auto
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_command(subparsers, "sweep", ONE_LINE, DESCRIPTION, EXAMPLES)
    p.add_argument("spec", metavar="SPEC", help="sweep SPEC (TOML)")
    p.add_argument("--out", required=True, metavar="DIR", help="results folder (made if missing; reused to resume)")
    add_ray_options(p, address_example="auto, ray://host:10001")
    add_count_option(
        p, "--retries", at_least=0, default=1, help="times a trial whose worker process died is rerun (default 1)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from piezotrack.sweep.engine import require_ray, run_sweep
    from piezotrack.sweep.spec import load_spec

    check_inputs({"SPEC": args.spec})
    out = check_output_dir(args.out, "--out", inputs=[args.spec], writes=("results.csv", "summary.md"))
    spec = load_spec(args.spec)  # quick: a grid past sweep.spec.MAX_TRIALS is refused before it is expanded
    require_ray("piezotrack sweep")
    trials = spec.trials()

    def progress(result: dict) -> None:
        log.info(
            "trial %s (%s, %s, seed %s): %s",
            result["key"],
            result["params"]["label"],
            result["params"]["plant"],
            result["params"]["seed"],
            result["status"],
        )

    result = run_sweep(spec, out, retries=args.retries, on_result=progress, **ray_settings(args))
    print(f"{len(trials)} trials: {len(result.ran)} ran now, {len(result.cached)} cached, {len(result.failed)} failed")
    for key in result.failed:
        print(f"  failed: {key} (see {out / 'trials' / (key + '.json')}; rerun to retry)")
    print(f"wrote {result.results_csv}, {result.summary}" + "".join(f", {f}" for f in result.figures))
    return 1 if result.failed else 0
