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
