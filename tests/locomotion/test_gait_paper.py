"""`firebot gait paper`: the files it writes, determinism, bad input, resume, and the paper's
finding that a high gamma walks faster than a low one (real MuJoCo, reduced sizes)."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from firebot import cli
from firebot.locomotion.paper.experiment import PaperConfig, q_table_layout, run_paper_experiment
from firebot.locomotion.paper.qlearning import QLearningConfig

TINY = ["--episodes", "1", "--steps-per-episode", "8", "--eval-steps", "6"]


def run_cli(out, *extra: str, seed: int = 0) -> int:
    return cli.main(["gait", "paper", "--seed", str(seed), "--out", str(out), *TINY, *extra])


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """Two tiny runs with seed 0 into separate folders."""
    first, second = tmp_path_factory.mktemp("a"), tmp_path_factory.mktemp("b")
    assert run_cli(first) == 0
    assert run_cli(second) == 0
    return first, second


def test_writes_every_file_with_the_required_results(tiny_runs):
    """results.json has the issue's keys; q_table.csv/png, learning_curve.png, config.json, report.html exist."""
    out = tiny_runs[0]
    for name in (
        "results.json",
        "q_table.csv",
        "q_table.png",
        "learning_curve.png",
        "config.json",
        "report.html",
        "q_table.npz",
        "q_table.json",
    ):
        assert (out / name).is_file(), name
    results = json.loads((out / "results.json").read_text())
    for key in (
        "learned_cycle",
        "forward_speed_m_s",
        "body_lengths_per_s",
        "gamma",
        "seed",
        "episodes",
        "wall_time_s",
    ):
        assert key in results
    assert results["gamma"] == 0.9 and results["seed"] == 0 and results["episodes"] == 1
    assert all(t in range(-120, 121, 20) for t in results["learned_cycle"])
    assert results["body_lengths_per_s"] == pytest.approx(results["forward_speed_m_s"] / 0.30)
    config = json.loads((out / "config.json").read_text())
    assert config["qlearning"]["gamma"] == 0.9 and config["seed"] == 0
    assert (out / "q_table.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_q_table_csv_is_the_papers_table3_layout(tiny_runs):
    """13 x 13 with degree labels; column = current θ, row = next θ, zero where no action leads."""
    with open(tiny_runs[0] / "q_table.csv", newline="") as f:
        rows = list(csv.reader(f))
    degrees = [str(t) for t in range(-120, 121, 20)]
    assert rows[0][1:] == degrees and [r[0] for r in rows[1:]] == degrees
    table = np.array([[float(v) for v in r[1:]] for r in rows[1:]])
    assert table.shape == (13, 13)
    rows_idx, cols_idx = np.nonzero(table)
    assert len(rows_idx) > 0
    assert np.all(
        np.abs(rows_idx - cols_idx) <= 1
    )  # only θ ± 20° (or the limit itself) is reachable


def test_same_seed_gives_byte_identical_q_table_csv(tiny_runs):
    """Acceptance: the same seed twice writes byte-identical q_table.csv (no wall time in it)."""
    first, second = tiny_runs
    assert (first / "q_table.csv").read_bytes() == (second / "q_table.csv").read_bytes()


def test_table3_layout_known_answer():
    """Q(s, +20°) lands in row s+1, Q(s, −20°) in row s−1; at the limits the staying action is diagonal."""
    q = np.arange(26, dtype=float).reshape(13, 2) + 1.0
    table = q_table_layout(q)
    assert table[7, 6] == q[6, 0] and table[5, 6] == q[6, 1]
    assert table[12, 12] == q[12, 0] and table[0, 0] == q[0, 1]
    assert np.count_nonzero(table) == 26
    with pytest.raises(ValueError, match="shape"):
        q_table_layout(np.zeros((13, 3)))


def test_unknown_gait_name_lists_the_known_ones(capsys):
    """`firebot gait trot` exits with status 2 and names 'paper' among the choices."""
    with pytest.raises(SystemExit) as excinfo:
        cli.main(["gait", "trot", "--out", "x"])
    assert excinfo.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'trot'" in err and "paper" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--gamma", "1.5"], r"gamma must be in \[0, 1\]"),
        (["--gamma", "-0.2"], r"gamma must be in \[0, 1\]"),
        (["--episodes", "-3"], "episodes must be a non-negative integer"),
    ],
)
def test_bad_settings_are_clear_errors(tmp_path, capsys, args, message):
    """γ outside [0, 1] and negative episodes: exit 2 with the problem named, nothing learned."""
    code = cli.main(["gait", "paper", "--out", str(tmp_path / "run"), *args])
    assert code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "run" / "q_table.npz").exists()


def test_output_path_that_is_a_file_is_a_clear_error(tmp_path, capsys):
    """--out pointing at an existing file: exit 2, 'is a file'."""
    target = tmp_path / "results.txt"
    target.write_text("not a folder")
    assert run_cli(target) == 2
    assert "is a file" in capsys.readouterr().err


def test_corrupt_or_missing_q_table_to_resume_is_a_clear_error(tmp_path, capsys):
    """--resume from a garbage q_table.npz, or with none there: exit 2 with the file named."""
    assert run_cli(tmp_path / "empty", "--resume") == 2
    assert "no checkpoint" in capsys.readouterr().err
    out = tmp_path / "corrupt"
    out.mkdir()
    (out / "q_table.npz").write_bytes(b"\x00garbage\xff" * 10)
    (out / "q_table.json").write_text(
        json.dumps({"format": "firebot.qlearning/1", "episodes_done": 1})
    )
    assert run_cli(out, "--resume") == 2
    err = capsys.readouterr().err
    assert "corrupt" in err and "q_table.npz" in err


def test_resume_continues_the_run_and_refuses_another_seed(tmp_path, capsys):
    """A resumed run learns only the missing episodes; resuming with another seed is refused."""
    out = tmp_path / "run"
    assert run_cli(out) == 0
    first = json.loads((out / "results.json").read_text())
    assert first["episodes_run"] == 2  # the sweep + 1
    code = cli.main(
        [
            "gait",
            "paper",
            "--seed",
            "0",
            "--out",
            str(out),
            "--episodes",
            "2",
            "--steps-per-episode",
            "8",
            "--eval-steps",
            "6",
            "--resume",
        ]
    )
    assert code == 0
    assert json.loads((out / "results.json").read_text())["episodes_run"] == 3
    assert run_cli(out, "--resume", seed=5) == 2
    assert "seed=0" in capsys.readouterr().err


@pytest.mark.slow
def test_high_gamma_walks_faster_than_low_gamma_over_seeds():
    """The paper's finding on our robot: over seeds, gamma 0.9 learns a faster gait than gamma
    0.1, whose greedy policy ends at the joint's upper extreme (Table 4's behaviour)."""
    config = PaperConfig(steps_per_episode=25, eval_steps=15)
    speeds = {0.9: [], 0.1: []}
    low_cycles = []
    for seed in (0, 1, 2):
        for gamma in speeds:
            result = run_paper_experiment(seed, QLearningConfig(gamma=gamma, episodes=15), config)
            speeds[gamma].append(result.forward_speed_m_s)
            if gamma == 0.1:
                low_cycles.append(result.learned_cycle_deg)
    assert np.mean(speeds[0.9]) > np.mean(speeds[0.1]) + 0.05
    assert max(speeds[0.9]) > 0.2
    assert all(max(cycle) >= 80 for cycle in low_cycles), low_cycles
