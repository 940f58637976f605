"""Tests of the shared helpers: strict config loading, atomic writes, seeding, the CLI shell."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from firebot import _io, cli, config, seeding


@dataclasses.dataclass
class _Example:
    gamma: float = 0.9
    episodes: int = 10
    name: str = "paper"


def test_from_dict_rejects_unknown_keys_and_wrong_types():
    """Unknown config keys and wrong types fail with the field named."""
    assert config.from_dict(_Example, {"gamma": 1}).gamma == 1.0
    with pytest.raises(ValueError, match="unknown _Example field"):
        config.from_dict(_Example, {"gama": 0.5})
    with pytest.raises(TypeError, match="'episodes' must be int"):
        config.from_dict(_Example, {"episodes": "ten"})


def test_atomic_write_and_out_dir(tmp_path):
    """Atomic writes leave no temporary files; a file given as output folder is a clear error."""
    _io.write_json(tmp_path / "a.json", {"x": np.float32(1.5), "n": np.int64(3)})
    assert (tmp_path / "a.json").read_text().count("1.5") == 1
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
    with pytest.raises(NotADirectoryError, match="is a file"):
        _io.prepare_out_dir(tmp_path / "a.json")


def test_set_seed_is_repeatable():
    """The same seed gives the same random stream; a negative seed is refused."""
    assert seeding.set_seed(3).random() == seeding.set_seed(3).random()
    with pytest.raises(ValueError, match="non-negative"):
        seeding.set_seed(-1)


def test_cli_help_lists_demo(capsys):
    """The firebot command builds and lists its commands."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    assert "demo" in capsys.readouterr().out
