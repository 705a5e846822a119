"""``piezotrack plant list`` and ``--plant NAME`` through the CLI's main."""

from __future__ import annotations

import pytest

from piezotrack.cli import main
from piezotrack.twin import presets


def test_plant_list_prints_one_line_per_preset_with_class_and_source(capsys):
    assert main(["plant", "list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(presets.names())
    assert all("source:" in line for line in lines)


def test_plant_show_takes_a_preset_name(capsys):
    assert main(["plant", "show", "--plant", "short_stroke"]) == 0
    out = capsys.readouterr().out
    assert "stroke_max_um = 16.25" in out
    assert "noise_rms_um = 0.0005" in out


def test_an_unknown_preset_name_exits_2_listing_the_names(capsys):
    with pytest.raises(SystemExit) as info:
        main(["plant", "show", "--plant", "papr"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--plant" in err and "papr" in err
    for name in presets.names():
        assert name in err


def test_a_missing_file_path_is_still_no_such_file(capsys, tmp_path):
    assert main(["plant", "show", "--plant", str(tmp_path / "rig.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_a_file_named_like_a_preset_wins(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").write_text("[sensor]\nnoise_rms_um = 0.25\n")
    assert main(["plant", "show", "--plant", "paper"]) == 0
    assert "noise_rms_um = 0.25" in capsys.readouterr().out


def test_the_plant_option_help_names_every_preset(capsys):
    from piezotrack.cli import main
    from piezotrack.twin import presets

    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in presets.names():
        assert name in text, name


@pytest.mark.parametrize("command", ["reproduce", "feasibility"])
def test_a_reports_produced_by_line_names_the_preset_not_its_packaged_path(tmp_path, command):
    """--plant NAME is resolved to the packaged TOML; the command a report quotes gives the name back,
    so it runs on any install. Any other plant file is quoted as given."""
    import importlib

    from piezotrack.cli import build_parser

    module = importlib.import_module(f"piezotrack.cli.{command}_cmd")
    args = build_parser().parse_args([command, "--out", str(tmp_path / "r"), "--plant", "paper"])
    assert args.plant == str(presets.path("paper"))  # what the command reads
    quoted = module._command(args)
    assert "--plant paper" in quoted and ".toml" not in quoted
    own = tmp_path / "my_stage.toml"
    own.write_text("[controller]\nkp_V_per_um = 0.2\n", encoding="utf-8")
    args = build_parser().parse_args([command, "--out", str(tmp_path / "r"), "--plant", str(own)])
    assert f"--plant {own}" in module._command(args)
