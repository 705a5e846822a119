"""``piezotrack feasibility``: the paper's closed-loop checks (Sec. 4.2) on the twin.

Runs :func:`piezotrack.experiments.feasibility.run_feasibility` and writes its
figures (PNG), a Markdown summary and the resolved plant configuration.
"""

from __future__ import annotations

import argparse
import logging
import shlex

from piezotrack.cli.options import (
    add_command,
    add_count_option,
    add_plant_option,
    add_report_dir_option,
    add_seed_option,
    load_plant_config,
    plant_settings_words,
    plant_words,
)
from piezotrack.cli.paths import check_inputs, check_output_dir

log = logging.getLogger(__name__)

SUMMARY = "feasibility.md"
CONFIG = "plant.toml"

DESCRIPTION = """\
Check that the closed loop is fit for learned reference modification, as the
paper does in its Sec. 4.2, on the digital twin:

  (a) closed-loop hysteresis: PI tracking of 30 + 30 sin(w t) µm at w = 5, 15,
      30, 50 rad/s, actual against desired, RMS error (paper Fig. 5, Table 3)
  (b) open-loop hysteresis width: controller off, 0-150 V sine voltage, the
      widest vertical gap of the position-voltage loop in % of its span
  (c) step settling: reference step 20 -> 40 µm, 2 % settling time, ms
      (datasheet: 15 ms step response)
  (d) disturbance rejection: hold 30 µm, a 1.5 V voltage step at t = 2 s,
      recovery time, ms (paper Fig. 9: about 30 ms)
  (e) repeatability: one random NURBS reference run 20 times; variance (Eq. 14,
      µm^2) and repetition error (Eq. 13, µm) over time (paper Fig. 10)
  (f) frequency response: a multisine, magnitude and phase, -3 dB bandwidth

Checks (b)-(f) are piezotrack.characterize run on the twin with the paper's
settings; 'piezotrack characterize' gives the frequency response of a
recording of your own loop.

Writes into DIR (made if missing; files of the same name are replaced):
  feasibility.md                        every figure measured beside the paper's
                                        and the datasheet's, with definitions
  fig5_closed_loop_hysteresis.png, open_loop_hysteresis.png, step_response.png,
  fig9_disturbance_rejection.png, fig10_repeatability.png,
  frequency_response.png
  plant.toml                            the plant configuration used

Takes about 10 s on one core.
"""

EXAMPLES = """\
examples:
  piezotrack feasibility --out report/
  piezotrack feasibility --out report/ --plant rig.toml --seed 1
"""


ONE_LINE = (
    "the paper's closed-loop checks (hysteresis, settling, disturbance, repeatability) on the twin, "
    "as figures and a Markdown summary"
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = add_command(subparsers, "feasibility", ONE_LINE, DESCRIPTION, EXAMPLES)
    add_report_dir_option(parser, help="folder for the figures and feasibility.md (made if missing)")
    add_plant_option(parser)
    add_seed_option(
        parser,
        help="seed of the sensor noise and of the random NURBS reference (whole number "
        ">= 0); the same seed gives the same figures (default: 0)",
    )
    add_count_option(
        parser,
        "--repeats",
        at_least=2,
        default=20,
        help="runs of the repeatability check, at least 2 (default: 20, as in the paper)",
    )
    parser.set_defaults(func=run)


def _command(args: argparse.Namespace) -> str:
    words = ["piezotrack", "feasibility", "--out", str(args.out)]
    words += plant_words(args.plant) + plant_settings_words(args)
    words += ["--seed", str(args.seed)]
    if args.repeats != 20:
        words += ["--repeats", str(args.repeats)]
    return shlex.join(words)


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither numba nor matplotlib.
    from tqdm.auto import tqdm

    from piezotrack.experiments import feasibility
    from piezotrack.experiments.feasibility_report import feasibility_figures, summary_markdown
    from piezotrack.experiments.figures import save_figure
    from piezotrack.io import atomic_write_text
    from piezotrack.twin.config import show

    check_inputs({"--plant": args.plant})
    out = check_output_dir(args.out, "--out", inputs=[args.plant], writes=(SUMMARY, CONFIG))
    config = load_plant_config(args)
    with tqdm(total=len(feasibility.STAGES), desc="feasibility", unit="check", disable=None) as bar:

        def done(stage: str) -> None:
            bar.set_postfix_str(stage)
            bar.update()

        result = feasibility.run_feasibility(config, seed=args.seed, n_repeats=args.repeats, on_stage=done)
    out.mkdir(parents=True, exist_ok=True)
    for name, fig in feasibility_figures(result).items():
        save_figure(fig, out / name)
    source = plant_words(args.plant)[1] if args.plant is not None else "the reference twin"
    atomic_write_text(out / CONFIG, show(result.config))
    atomic_write_text(out / SUMMARY, summary_markdown(result, command=_command(args), plant_source=str(source)))
    log.info("wrote the feasibility report to %s", out)
    print(f"wrote {out / SUMMARY} and {len(feasibility.STAGES)} figures")
    return 0
