"""The mission's files: results.json fields, events.jsonl rebuilds the counts, determinism,
and a stopped mission still writes its report marked incomplete."""

from __future__ import annotations

import json

import numpy as np
import pytest
from standin import TeleportNavigator, run_standin

from firebot.mission.events import EVENT_KINDS, read_events, survivor_ids
from firebot.mission.report import match_survivors, results_without_wall_time

REQUIRED = ("survivors_true", "survivors_found", "survivor_positions_true",
            "survivor_positions_found", "position_errors_m", "false_reports", "fires_found",
            "rooms_searched", "rooms_unsearched", "floor_coverage", "pose_error_m",
            "path_length_m", "sim_time_s", "wall_time_s", "stranded_events", "detector_cue",
            "complete", "seed", "smoke", "timing_s", "rooms_partly_searched", "missed_survivors",
            "survivors_within_reach")  # fmt: skip


def test_match_survivors_known_answer():
    """Nearest of head/torso, each true survivor once; a second report of one survivor is false."""
    truth = [{"name": "a", "head": [0, 0, 0.3], "torso": [0.3, 0, 0.3]},
             {"name": "b", "head": [5, 5, 0.3], "torso": [5, 5.3, 0.3]}]  # fmt: skip
    rows = match_survivors([np.array([0.3, 0.1, 0.3]), np.array([0.0, 0.0, 0.3]),
                            np.array([9.0, 9.0, 0.0])], truth)  # fmt: skip
    assert rows[1] == {"hit": True, "true": "a", "matched_to": "head", "error_m": 0.0}
    assert rows[0]["hit"] is False and rows[0]["true"] == "a"  # a duplicate
    assert rows[2]["hit"] is False


def test_a_searched_room_with_a_viewpoint_not_reached_is_reported_as_searched_in_part():
    """Each searched room with a missed viewpoint once, with the first reason, the count and the
    floor seen; rooms whose viewpoints were all reached or skipped as not needed (the floor
    already seen), and unsearched ones, are not listed."""
    from firebot.mission.report import partly_searched

    visited = [{"room": "south_1", "reached": True, "reason": None},
               {"room": "south_1", "reached": False, "reason": "the way is within 1 m of heat"},
               {"room": "south_1", "reached": False, "reason": "blocked"},
               {"room": "north_0", "reached": True, "reason": None},
               {"room": "north_0", "reached": False, "reason": "not needed: floor coverage 0.93 >= 0.8"},
               {"room": "north_2", "reached": False, "reason": "fire"}]  # fmt: skip
    coverage = {"mean": 0.5, "rooms": {"south_1": 0.3257, "north_0": 0.8}, "unsearched_rooms": {}}
    assert partly_searched(visited, ["north_0", "south_1"], coverage) == [
        {"room": "south_1", "reason": "the way is within 1 m of heat", "viewpoints_missed": 2,
         "floor_coverage": 0.3257}]  # fmt: skip
    assert partly_searched(visited, ["north_0"], None) == []


def test_each_missed_survivor_says_where_she_was_and_what_the_robot_kept_near_her():
    """A survivor no report matched: her room's status with the reason (unsearched before
    searched in part), the nearest true fire, the nearest track with its verdict and reason; a
    found one is not listed; the sweep's misses.csv row carries the same."""
    from types import SimpleNamespace

    from firebot.mission.cli import MISS_COLUMNS, miss_rows
    from firebot.mission.report import missed_survivors

    truth = [{"name": "a", "pose": "lying_back", "room": "south_1", "head": [0, 0, 0.3], "torso": [0.2, 0, 0.3]},
             {"name": "b", "pose": "face_down", "room": "north_0", "head": [5, 5, 0.1], "torso": [5.2, 5, 0.1]},
             {"name": "c", "pose": "sitting_wall", "room": "north_1", "head": [9, 9, 0.8], "torso": [9, 9, 0.6]}]  # fmt: skip
    ob = SimpleNamespace(reason="warm floor: heated by a fire")
    tracks = [SimpleNamespace(id=3, verdict="reject", kind="warm_floor", position=np.array([0.7, 0.0, 0.0]),
                              observations=[ob]),
              SimpleNamespace(id=4, verdict="fire", kind="fire", position=np.array([1.5, 0.0, 0.2]),
                              observations=[SimpleNamespace(reason="fire")])]  # fmt: skip
    missed = missed_survivors(truth, {"c"}, tracks, [(1.5, 0.0)],
                              [{"room": "north_0", "reason": "heat on the way"}],
                              [{"room": "south_1", "reason": "blocked", "viewpoints_missed": 1,
                                "floor_coverage": 0.3}])  # fmt: skip
    assert [m["name"] for m in missed] == ["a", "b"]
    a, b = missed
    assert (a["room_status"], a["room_reason"]) == ("searched in part", "blocked")
    assert a["nearest_fire_m"] == pytest.approx(1.3)
    assert a["nearest_track"] == {"track": 3, "verdict": "reject", "kind": "warm_floor",
                                  "reason": "warm floor: heated by a fire", "distance_m": 0.5}  # fmt: skip
    assert (b["room_status"], b["room_reason"]) == ("unsearched", "heat on the way")
    rows = miss_rows({"seed": 7, "missed_survivors": missed})
    assert len(rows) == 2 and all(len(r) == len(MISS_COLUMNS) for r in rows)
    assert rows[0][:5] == [7, "a", "lying_back", "south_1", "searched in part"]
    assert miss_rows({"seed": 1, "complete": False, "error": "boom"}) == []


def test_a_sweep_reads_its_exact_counts_against_the_buildings_where_they_were_possible():
    """Exact: every survivor found and no false report. A building with a survivor out of reach
    of the keep-out counts in the first figure only."""
    from firebot.mission.cli import SUMMARY_COLUMNS, exact_counts, summary_row

    def row(true, found, hits, within):
        matches = [{"hit": k < hits, "error_m": 0.1} for k in range(found)]
        return summary_row({"seed": 0, "smoke": "light", "complete": True, "survivors_true": true,
                            "survivors_found": found, "survivor_matches": matches,
                            "false_reports": [{}] * (found - hits), "survivors_within_reach": within})  # fmt: skip

    rows = [row(3, 3, 3, 3), row(2, 2, 1, 2), row(3, 2, 2, 2), row(2, 2, 2, 1),
            summary_row({"seed": 9, "complete": False, "error": "boom"})]  # fmt: skip
    assert all(len(r) == len(SUMMARY_COLUMNS) for r in rows)
    # exact: the first and the fourth; every survivor within reach: the first two, of which
    # the first is exact
    assert exact_counts(rows) == (2, (1, 2))


def test_a_sweep_summary_shows_both_counts(tmp_path):
    import csv

    from firebot.mission.cli import SUMMARY_COLUMNS, summary_row, write_summary

    def result(seed, within):
        return {"seed": seed, "smoke": "light", "complete": True, "survivors_true": 2,
                "survivors_found": 2, "survivor_matches": [{"hit": True, "error_m": 0.2}] * 2,
                "false_reports": [], "survivors_within_reach": within}  # fmt: skip

    counts = write_summary(tmp_path, [summary_row(result(5, 1)), summary_row(result(3, 2))], [], "light")
    assert counts.startswith("exact count in 2 of 2; in 1 of the 1 where every survivor is within reach")
    with open(tmp_path / "summary.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["seed"] for r in table] == ["3", "5"] and list(table[0]) == list(SUMMARY_COLUMNS)
    assert table[1]["survivors_within_reach"] == "1"
    assert counts in (tmp_path / "summary.html").read_text()
    assert (tmp_path / "misses.csv").exists()


def test_results_files_and_events(mission_run):
    """All fields; report, map, key frames and GIF written; events valid and they rebuild the
    survivor count; found survivors within 0.5 m."""
    out, results = mission_run
    on_disk = json.loads((out / "results.json").read_text())
    for key in REQUIRED:
        assert key in on_disk, key
    assert on_disk["complete"] is True
    assert on_disk["survivors_found"] >= 1
    # each true survivor says whether the keep-out let any robot see her (here: all)
    assert all(t["within_reach"] is True for t in on_disk["survivor_positions_true"])
    assert on_disk["survivors_within_reach"] == on_disk["survivors_true"]
    assert all(e is not None and e < 0.5 for e in on_disk["position_errors_m"])
    assert set(on_disk["timing_s"]) >= {"physics", "rendering", "fusion", "detection", "planning"}
    for name in ("report.html", "map.png", "timeline.png", "view.gif", "events.jsonl"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "survivor_0.png").exists()
    events = list(read_events(out / "events.jsonl"))
    assert all(e["kind"] in EVENT_KINDS for e in events)
    assert len(survivor_ids(events)) == on_disk["survivors_found"]
    assert any(e["kind"] == "capture" for e in events) and any(e["kind"] == "pose" for e in events)
    assert all("reason" in e for e in events if e["kind"] == "reject")
    # tracks.json: every track with every observation; a survivor's position is its track's
    tracks = json.loads((out / "tracks.json").read_text())
    confirmed = [t for t in tracks if t["survivor"]]
    assert all(t["verdict"] == "person" and t["confirmed"] for t in confirmed)
    assert len(confirmed) == on_disk["survivors_found"]
    found = {tuple(p) for p in on_disk["survivor_positions_found"]}
    assert {tuple(t["position"]) for t in confirmed} == found
    for track in tracks:
        assert track["observations"], track["id"]
        for ob in track["observations"]:
            assert {"cut_off", "camera_xy", "head_cells", "extent_m", "viewpoint"} <= set(ob)


def test_same_seed_same_results(mission_run, tmp_path, detector):
    """Same seed → the same results.json, wall time aside."""
    _, first = mission_run
    second = run_standin(tmp_path / "again", detector=detector)
    assert results_without_wall_time(first) == results_without_wall_time(second)


class _InterruptedNavigator(TeleportNavigator):
    def go_to(self, vp):
        if vp is self._viewpoints[1]:
            raise KeyboardInterrupt
        return super().go_to(vp)


def test_ctrl_c_writes_partial_report(tmp_path, detector):
    """Ctrl-C at the second viewpoint: KeyboardInterrupt goes on, results and report are written
    for the first, with complete false."""
    out = tmp_path / "stopped"

    def factory(robot, building, events):
        return _InterruptedNavigator(robot, building, events, n=2)

    with pytest.raises(KeyboardInterrupt):
        run_standin(out, navigator_factory=factory, detector=detector)
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is False and "KeyboardInterrupt" in results["error"]
    assert results["views"] == 1
    assert (out / "report.html").exists()
    assert any(u["reason"] == "mission stopped before it" for u in results["rooms_unsearched"])


def test_placement_replay_reproduces_the_reported_positions(mission_run, tmp_path, capsys):
    """benchmarks/replay_placement.py rebuilds each reported survivor's track from tracks.json
    and places it again: under the same code every position is the one the mission reported,
    and the CSV holds one row per reported survivor. A folder with no sweep in it is refused."""
    import csv
    import importlib.util
    import shutil
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "replay_placement.py"
    spec = importlib.util.spec_from_file_location("replay_placement", path)
    replay = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(replay)
    out, results = mission_run
    sweep = tmp_path / "sweep"
    shutil.copytree(out, sweep / "seed_0")
    rows = replay.replay_mission(sweep / "seed_0")
    assert len(rows) == results["survivors_found"] >= 1
    assert all(r["moved_m"] == 0.0 for r in rows), rows
    assert [r["replayed"] for r in rows] == results["survivor_positions_found"]
    assert replay.main([str(sweep), "--csv", str(tmp_path / "replay.csv")]) == 0
    with open(tmp_path / "replay.csv") as f:
        assert len(list(csv.DictReader(f))) == len(rows)
    with pytest.raises(SystemExit):
        replay.main([str(tmp_path / "empty_does_not_exist")])
    assert "not a folder" in capsys.readouterr().err
