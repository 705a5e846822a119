"""``piezotrack bench`` as a benchmark: the time of one compensator step, per implementation.

Usage: python benchmarks/compensator_latency.py [--model MODEL | --random-network lstm|gru|narx]
                                                [--steps N] [--torch] [--onnx]

Runs ``piezotrack bench`` (in this process, through the CLI's own ``main``) and prints its
Markdown table: the generated C (float32 and float64, ``-O2`` and ``-O2 -march=native``,
with and without wide vectors) and, with ``--torch`` / ``--onnx``, PyTorch and ONNX
Runtime; median and 99th percentile of the network step, and the amortised time per loop
cycle. Without ``--model`` it times an untrained network of the default size
(``--random-network lstm``: a 2x64 LSTM; the timing is the trained one's).

    python benchmarks/compensator_latency.py                      # random 2x64 LSTM, C only
    python benchmarks/compensator_latency.py --model demo-report/model.ptk
    python benchmarks/compensator_latency.py --steps 10           # a check that it runs

Needs a C compiler (``cc``). Timings depend on the machine and its load: see the record.
"""

from __future__ import annotations

import argparse

from _records import recorded
from default_flow import cli


@recorded
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--model", help="a model file from piezotrack train")
    which.add_argument(
        "--random-network", choices=("lstm", "gru", "narx"), default="lstm", help="untrained network (default lstm)"
    )
    parser.add_argument("--steps", type=int, default=5000, help="network steps per implementation (default 5000)")
    parser.add_argument("--torch", action="store_true", help="also time PyTorch")
    parser.add_argument("--onnx", action="store_true", help="also time ONNX Runtime")
    args = parser.parse_args()
    argv = ["bench", "--steps", str(args.steps)]
    argv += ["--model", args.model] if args.model else ["--random-network", args.random_network]
    argv += [] if args.torch else ["--no-torch"]
    argv += [] if args.onnx else ["--no-onnx"]
    print(cli(*argv))


if __name__ == "__main__":
    main()
