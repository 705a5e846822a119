"""``piezotrack export``: a trained model as generated C or ONNX."""

from __future__ import annotations

import argparse
from pathlib import Path

from piezotrack.cli.options import add_command
from piezotrack.cli.paths import check_inputs, check_output, check_output_dir
from piezotrack.errors import ConfigError

HELP = """\
Export a trained model for a real-time target.

--format c writes DIR/PREFIX.h and DIR/PREFIX.c: the whole streaming
compensator (preview buffer, features, normalisation, network, correction,
interpolation to the loop rate, clamping, slew limit) in C99 with no
allocation and nothing beyond <math.h> and <string.h>. Call PREFIX_init and
PREFIX_reset(&s, first_desired_um) once, then PREFIX_step(&s, newest_desired_um)
every loop cycle; the reference it returns belongs to the desired sample
PREFIX_PREVIEW cycles earlier.

--format onnx writes one .onnx file (weights embedded) of a single network
step at the model rate, with the recurrent state as explicit inputs and
outputs (h0, c0, h1, c1 ... for an LSTM), normalisation and the correction
form inside; features, interpolation and limits stay with the caller (the
spec is in the file's metadata_props["piezotrack"]).

examples:
  piezotrack export --model model.ptk --format c --out build/comp
  piezotrack export --model model.ptk --format c --dtype float64 --prefix piezo --out build/comp
  piezotrack export --model model.ptk --format onnx --out model.onnx
"""


ONE_LINE = "trained model -> generated C or ONNX"


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "export", ONE_LINE, HELP)
    p.add_argument("--model", required=True, help="model file from 'piezotrack train'")
    p.add_argument("--format", required=True, choices=("c", "onnx"), help="what to write")
    p.add_argument(
        "--out",
        required=True,
        metavar="PATH",
        help="folder for --format c (created if needed), .onnx file for --format onnx",
    )
    p.add_argument(
        "--dtype",
        choices=("float32", "float64"),
        default="float32",
        help="precision of the generated code (default: float32; ONNX: float32 only)",
    )
    p.add_argument(
        "--prefix",
        default="pzcomp",
        help="C identifier prefixed to every name and used as the file stem (--format c; default: pzcomp)",
    )
    p.set_defaults(func=run)


#: The modules ``--format onnx`` needs, all from the 'export' extra.
ONNX_MODULES = ("onnx", "onnxscript")


def _require_export_extra() -> None:
    """Refuse ``--format onnx`` up front when the 'export' extra is not installed."""
    import importlib

    for name in ONNX_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:
            raise ConfigError(
                f"--format onnx needs the optional module {name!r}, which is not installed; "
                'install the export extra: pip install "piezotrack[export]" (or use --format c)'
            ) from None


def run(args: argparse.Namespace) -> int:
    # Here, not at the top: parsing and --help load neither torch nor onnx.
    check_inputs({"--model": args.model})
    if args.format == "onnx":
        if Path(args.out).suffix.lower() != ".onnx":
            raise ConfigError(f"--out {args.out}: an ONNX export is one file; give a name ending in .onnx")
        check_output(args.out, "--out", inputs=[args.model])
        _require_export_extra()
    else:
        check_output_dir(args.out, "--out", inputs=[args.model], writes=(f"{args.prefix}.h", f"{args.prefix}.c"))
    from piezotrack.deploy.streaming import preview_samples
    from piezotrack.learn.model_file import MAPS_REFERENCE, load_model

    model = load_model(args.model, expect=MAPS_REFERENCE)
    preview = preview_samples(model.spec)
    if args.format == "c":
        from piezotrack.deploy.c_export import export_c

        header, source = export_c(model, args.out, prefix=args.prefix, dtype=args.dtype)
        print(
            f"wrote {header} and {source} ({args.dtype}); preview {preview} loop samples "
            f"= {preview * model.loop_dt * 1e3:g} ms"
        )
        return 0
    from piezotrack.deploy.onnx_export import export_onnx

    export_onnx(model, args.out, dtype=args.dtype)
    print(f"wrote {args.out} (one model step at {1 / model.model_dt:g} Hz, {args.dtype})")
    return 0
