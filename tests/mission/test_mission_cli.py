"""``firebot mission``: bad input is a clear error (exit 2) before any work; seeds parse."""

from __future__ import annotations

import pytest

from firebot.cli import main
from firebot.mission.cli import parse_seeds


@pytest.mark.parametrize("text, seeds", [("0-9", list(range(10))), ("0,3,5", [0, 3, 5]),
                                         ("2", [2]), ("0-2,7", [0, 1, 2, 7])])  # fmt: skip
def test_parse_seeds(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a-b", "3-1", "0..9", "1,1", "-2"])
def test_bad_seeds_are_a_clear_error(text):
    with pytest.raises(ValueError, match="seeds"):
        parse_seeds(text)


def test_sweep_bad_seeds_exit_2(tmp_path, capsys):
    assert main(["mission", "sweep", "--seeds", "zero-nine", "--out", str(tmp_path)]) == 2
    assert "cannot parse seeds 'zero-nine'" in capsys.readouterr().err


def test_unknown_smoke_level(tmp_path, capsys):
    assert main(["mission", "--smoke", "thick", "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err
    assert "unknown smoke level 'thick'" in err and "none, light, dense" in err
    assert main(["mission", "sweep", "--seeds", "0", "--smoke", "fog", "--out", str(tmp_path)]) == 2


def test_faces_folder_without_pairs(tmp_path, capsys):
    faces = tmp_path / "faces"
    (faces / "visible").mkdir(parents=True)
    (faces / "thermal").mkdir()
    assert main(["mission", "--faces", str(faces), "--out", str(tmp_path / "m")]) == 2
    assert "has no visible/thermal image pairs" in capsys.readouterr().err


def test_earlier_run_refused_without_overwrite(tmp_path, capsys):
    out = tmp_path / "m"
    out.mkdir()
    (out / "results.json").write_text("{}")
    assert main(["mission", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds an earlier run" in err and "--overwrite" in err
    assert (out / "results.json").read_text() == "{}"


def test_out_required(capsys):
    assert main(["mission"]) == 2
    assert "--out" in capsys.readouterr().err
