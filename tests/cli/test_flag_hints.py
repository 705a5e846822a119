"""Library messages name settings by keyword; the CLI adds the flags that set them.

Each bad input is read twice: through the library (the message has no CLI flag
and the error's ``suggest`` names the settings) and through ``piezotrack`` via
the in-process ``main()`` (stderr names the flag with an example value).
"""

from __future__ import annotations

import argparse
import re

import h5py
import numpy as np
import pytest

from piezotrack.cli import build_parser, main
from piezotrack.cli.options import flag_hint
from piezotrack.errors import (
    ConfigError,
    DataError,
    EnvelopeError,
    EnvelopeRangeError,
    PiezotrackError,
    RangeError,
    TrainingError,
)
from piezotrack.io import ReadOptions, read_trajectories

FLAG = re.compile(r"(^|[\s(])--[a-z]")


HEADER = "time_s,desired_um,actual_um\n"


def _csv(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _headerless(tmp_path):
    return _csv(tmp_path, "raw.csv", "0,1,1\n0.001,2,2\n0.002,3,3\n"), [], {"columns": "time_s,reference_um,actual_um"}


def _ms_time(tmp_path):  # time in ms under a time_s header, with the rate of the recording
    text = HEADER + "".join(f"{k * 0.2:g},1,{1 + k % 3}\n" for k in range(6))
    return _csv(tmp_path, "ms.csv", text), ["--rate", "5000"], {"time_unit": "ms"}


def _mm_as_um(tmp_path):  # positions in mm under an actual_um header
    text = HEADER + "".join(f"{k * 1e-3:g},1,{k * 1e-4:g}\n" for k in range(1, 6))
    return _csv(tmp_path, "mm.csv", text), [], {"units": "actual=mm"}


def _rate_disagrees(tmp_path):
    text = HEADER + "".join(f"{k * 1e-3:g},1,{1 + k % 3}\n" for k in range(6))
    return _csv(tmp_path, "rate.csv", text), ["--rate", "3000"], {"rate_hz": "1000"}


def _no_time(tmp_path):
    return (
        _csv(tmp_path, "notime.csv", "x,desired_um,actual_um\n0,1,1\n1,2,2\n"),
        [],
        {"mapping": "NAME=time_s", "rate_hz": "HZ"},
    )


def _hdf5_nested_group(tmp_path):  # one group per trajectory, but the data one level deeper
    path = tmp_path / "nested.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("run1/inner/time_s", data=np.arange(4) * 1e-3)
        f.create_dataset("run1/inner/actual_um", data=np.ones(4))
        f.create_dataset("run1/inner/desired_um", data=np.ones(4))
    return path, [], {"mapping": "/group/t=time_s,..."}


def _hdf5_unknown_unit(tmp_path):
    path = tmp_path / "micron.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("time_s", data=np.arange(4) * 1e-3)
        f.create_dataset("actual_um", data=np.ones(4)).attrs["units"] = "micron"
        f.create_dataset("desired_um", data=np.ones(4))
    return path, [], {"units": "actual=UNIT"}


CASES = {
    "headerless": _headerless,
    "ms time column without unit": _ms_time,
    "mm file labelled um": _mm_as_um,
    "rate disagrees with the time column": _rate_disagrees,
    "no time column, no rate": _no_time,
    "HDF5 group without a mapping": _hdf5_nested_group,
    "HDF5 unknown units attribute": _hdf5_unknown_unit,
}
FLAGS = {
    "columns": "--columns",
    "time_unit": "--time-unit",
    "units": "--units",
    "rate_hz": "--rate",
    "mapping": "--map",
}


def _library_options(argv):
    return ReadOptions(rate_hz=float(argv[1])) if argv else ReadOptions()


@pytest.mark.parametrize("case", CASES)
def test_library_message_names_keywords_not_flags(case, tmp_path):
    path, argv, suggest = CASES[case](tmp_path)
    with pytest.raises(DataError) as info:
        read_trajectories(path, options=_library_options(argv))
    message = str(info.value)
    assert str(path) in message
    assert not FLAG.search(message), f"a CLI flag in {message!r}"
    assert info.value.suggest == suggest
    for key in suggest:  # the message itself names the setting, so it reads without a CLI
        assert key in message, f"{key!r} not in {message!r}"


#: ``inspect`` reports a file's sample rate beside the one given instead of checking them.
RATE_CASES = {"ms time column without unit", "rate disagrees with the time column"}


@pytest.mark.parametrize(
    ("case", "command"),
    [
        (case, command)
        for case in CASES
        for command in ("inspect", "evaluate")
        if not (command == "inspect" and case in RATE_CASES)
    ],
)
def test_cli_names_the_flags(case, command, tmp_path, capsys):
    path, argv, suggest = CASES[case](tmp_path)
    if command == "inspect":
        full = ["inspect", str(path), *argv]
    else:
        full = ["evaluate", "--desired", str(path), "--actual", str(path), *argv]
    assert main(full) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert lines[0].startswith(f"piezotrack {command}: error: ") and str(path) in lines[0]
    hint = ", ".join(f"{FLAGS[key]} {value}" for key, value in suggest.items())
    assert lines[-1] == f"piezotrack {command}: on the command line: {hint}"
    assert "Traceback" not in err


def test_argparse_type_errors_name_the_flag(tmp_path, capsys):
    path, _, _ = _headerless(tmp_path)
    with pytest.raises(SystemExit):
        main(["inspect", str(path), "--units", "time=ms"])
    err = capsys.readouterr().err
    assert "time_unit='ms'" in err and "on the command line: --time-unit ms" in err


def test_onnx_float64_suggests_c_export():
    from piezotrack.deploy.onnx_export import to_onnx_bytes

    with pytest.raises(ConfigError) as info:
        to_onnx_bytes(None, dtype="float64")
    assert not FLAG.search(str(info.value)) and "dtype='float64'" in str(info.value)
    parser = build_parser(["piezotrack.cli.export_cmd"])
    export = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert flag_hint(info.value.suggest, export.choices["export"]) == (
        "on the command line: --format c, --dtype float64"
    )


def test_flag_hint_uses_the_running_commands_flags():
    parser = argparse.ArgumentParser()
    parser.add_argument("--allow-extrapolation", action="store_true")
    parser.add_argument("--rate", type=float)
    assert flag_hint({"allow_extrapolation": ""}, parser) == "on the command line: --allow-extrapolation"
    assert flag_hint({"rate_hz": "5000"}, parser) == "on the command line: --rate 5000"
    # a setting the command has no flag for is left out; nothing left: no line
    assert flag_hint({"units": "actual=mm", "rate_hz": "10"}, parser) == "on the command line: --rate 10"
    assert flag_hint({"units": "actual=mm"}, parser) is None
    assert flag_hint({}, parser) is None


def test_a_command_without_the_flag_prints_no_hint(capsys, monkeypatch):
    """``plant show`` has no --units: the error is printed alone."""
    import piezotrack.cli.plant_cmd as plant_cmd

    def boom(args):
        raise DataError("something about units", suggest={"units": "actual=mm"})

    parser = build_parser(["piezotrack.cli.plant_cmd"])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert "--units" not in sub.choices["plant"].format_help()
    monkeypatch.setattr(plant_cmd, "register", _register_with(plant_cmd.register, boom))
    assert main(["plant", "show"]) == 2
    err = capsys.readouterr().err
    assert "something about units" in err and "on the command line" not in err


def _register_with(register, func):
    def wrapped(sub):
        register(sub)
        for parser in sub.choices.values():
            _set_func(parser, func)

    return wrapped


def _set_func(parser, func):
    if parser.get_default("func") is not None:
        parser.set_defaults(func=func)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _set_func(child, func)


@pytest.mark.parametrize(
    "make",
    [
        lambda s: PiezotrackError("m", suggest=s),
        lambda s: DataError("m", suggest=s),
        lambda s: EnvelopeError("m", problems=["p"], suggest=s),
        lambda s: TrainingError("m", epoch=3, loss=float("nan"), suggest=s),
        lambda s: RangeError("m", findings=(), suggest=s),
        lambda s: EnvelopeRangeError("m", findings=(), suggest=s),
    ],
)
def test_every_error_carries_suggest(make):
    error = make({"rate_hz": "5000"})
    assert error.suggest == {"rate_hz": "5000"} and str(error) == "m"
    assert make(()).suggest == {}
    assert DataError("plain").suggest == {} and str(DataError("plain")) == "plain"
