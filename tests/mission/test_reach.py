"""Which survivors any robot keeping the heat keep-out could see (evaluation from ground truth),
on the real generator's buildings and the real heat model."""

from __future__ import annotations

import dataclasses

import pytest

from firebot.mission.reach import ReachConfig, survivors_within_reach
from firebot.sim.building import BuildingConfig
from firebot.sim.building.layout import Fire, generate_layout


@pytest.fixture(scope="module")
def closed_by_fire():
    """Seed 241: a 412 °C fire in the corridor, 0.76 m from the only doorway of north_3, where
    survivor_0 lies (the mission reports that room unsearched)."""
    return generate_layout(BuildingConfig(seed=241))


def test_a_room_whose_only_way_passes_a_fire_holds_a_survivor_out_of_reach(closed_by_fire):
    reach = {r["name"]: r for r in survivors_within_reach(closed_by_fire)}
    assert reach["survivor_0"]["room"] == "north_3"
    assert (
        reach["survivor_0"]["within_reach"] is False and reach["survivor_0"]["seen_from_m"] is None
    )
    # the others lie in rooms the robot may walk into: seen from beside them
    others = [r for name, r in reach.items() if name != "survivor_0"]
    assert others and all(r["within_reach"] and r["seen_from_m"] < 0.5 for r in others)


def test_without_the_fire_every_survivor_is_within_reach(closed_by_fire):
    reach = survivors_within_reach(dataclasses.replace(closed_by_fire, fires=()))
    assert all(r["within_reach"] for r in reach)


def test_a_shorter_keep_out_opens_the_room(closed_by_fire):
    """The rule's distance is what closes the room: at 0.3 m the robot passes the fire."""
    reach = {
        r["name"]: r
        for r in survivors_within_reach(closed_by_fire, ReachConfig(heat_keepout_m=0.3))
    }
    assert reach["survivor_0"]["within_reach"] is True


def test_a_fire_across_the_corridor_closes_what_lies_beyond_it(closed_by_fire):
    """survivor_2 lies in south_2, east along the corridor from the start at (0, 0)."""
    x, y, _ = closed_by_fire.start
    ahead = Fire("fire_ahead", "corridor", (x + 1.6, y, 0.35), 0.3, 700.0, (0.0, 1.0, 2.0))
    reach = {r["name"]: r for r in survivors_within_reach(
        dataclasses.replace(closed_by_fire, fires=(ahead,)))}  # fmt: skip
    assert reach["survivor_2"]["within_reach"] is False


def test_a_robot_that_starts_inside_a_keep_out_walks_out_of_it_first(closed_by_fire):
    """A fire 0.55 m from the start, against the corridor's wall: the start lies in its keep-out,
    and the robot leaves it eastwards (the navigator's escape), so south_2 stays within reach."""
    x, y, _ = closed_by_fire.start
    beside = Fire("fire_start", "corridor", (x, y - 0.55, 0.35), 0.12, 700.0, (0.0, 1.0, 2.0))
    reach = {r["name"]: r for r in survivors_within_reach(
        dataclasses.replace(closed_by_fire, fires=(beside,)))}  # fmt: skip
    assert reach["survivor_2"]["within_reach"] is True
    # with a wider keep-out the way out is longer: allowed the escape's reach it still leaves,
    # allowed none it stays
    wide = dataclasses.replace(closed_by_fire, fires=(beside,))
    leaves = {r["name"]: r for r in survivors_within_reach(wide, ReachConfig(heat_keepout_m=1.5))}
    stays = {r["name"]: r for r in survivors_within_reach(
        wide, ReachConfig(heat_keepout_m=1.5, escape_margin_m=1e-3))}  # fmt: skip
    assert leaves["survivor_2"]["within_reach"] is True
    assert stays["survivor_2"]["within_reach"] is False


def test_a_bad_config_is_a_clear_error():
    with pytest.raises(ValueError, match="sight_range_m must be positive"):
        ReachConfig(sight_range_m=0.0)
    with pytest.raises(ValueError, match="escape_margin_m must be >= 0"):
        ReachConfig(escape_margin_m=-0.1)
