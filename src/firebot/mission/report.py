"""The firefighters' report of one mission: results.json, tracks.json, report.html (+ PNGs),
view.gif.

:func:`evaluate` compares what the robot reported with the building's ground truth *after* the
mission (the robot never sees it): each found survivor to the nearest true head or torso (a hit
within ``HIT_RADIUS_M``), each false report named by what was there (a decoy's kind, a fire,
a survivor counted twice, or nothing). Each true survivor also says whether any robot keeping
the heat keep-out could see her (``within_reach``, :mod:`firebot.mission.reach`), so that a count
is read against what was possible. :func:`write_outputs` writes every file; it is called
from ``run.py``'s ``finally``, so a stopped mission still gets its report (``complete`` false).
"""

from __future__ import annotations

import html
import json
import time
from pathlib import Path

import numpy as np

from firebot._io import atomic_write_bytes, save_figure, write_json
from firebot.mission.reach import survivors_within_reach

HIT_RADIUS_M = 0.5
"""Issue 13: every found survivor within 0.5 m of a true one."""
LABEL_RADIUS_M = 1.0
"""A false report this close to a decoy or a fire is named after it."""


# ---------------------------------------------------------------------------- evaluation
def _survivor_truth(layout) -> list[dict]:
    return [{"name": s.name, "room": s.room, "pose": s.pose, "head": list(s.head),
             "torso": list(s.torso)} for s in layout.survivors]  # fmt: skip


def match_survivors(found: list[np.ndarray], truth: list[dict]) -> list[dict]:
    """Greedy nearest matching, closest pair first; each true survivor matched at most once.

    Distance is 3-D to the nearer of the true head and torso centre (``matched_to`` says which).
    """
    pairs = []
    for i, p in enumerate(found):
        for j, t in enumerate(truth):
            for part in ("head", "torso"):
                pairs.append((float(np.linalg.norm(np.asarray(p) - np.asarray(t[part]))), i, j, part))
    pairs.sort()
    used_found, used_true, out = set(), set(), {}
    for d, i, j, part in pairs:
        if i in used_found or j in used_true or d > HIT_RADIUS_M:
            continue
        used_found.add(i)
        used_true.add(j)
        out[i] = {"true": truth[j]["name"], "matched_to": part, "error_m": round(d, 3)}
    rows = []
    for i, p in enumerate(found):
        if i in out:
            rows.append({"hit": True, **out[i]})
            continue
        near = min(((float(np.linalg.norm(np.asarray(p) - np.asarray(t[part]))), t["name"], part)
                    for t in truth for part in ("head", "torso")), default=(np.inf, None, None))  # fmt: skip
        rows.append({"hit": False, "true": near[1], "matched_to": near[2],
                     "error_m": round(near[0], 3) if np.isfinite(near[0]) else None})  # fmt: skip
    return rows


def _what_was_there(position, layout, matched_true: set[str], nearest) -> str:
    xy = np.asarray(position[:2])
    for fire in layout.fires:
        if np.linalg.norm(xy - np.asarray(fire.center[:2])) < LABEL_RADIUS_M + fire.radius:
            return "fire"
    best = min(((float(np.linalg.norm(xy - np.asarray(d.footprint.center))), d.kind)
                for d in layout.decoys), default=(np.inf, None))  # fmt: skip
    if best[0] < LABEL_RADIUS_M:
        return f"decoy: {best[1]}"
    if nearest["true"] is not None and nearest["error_m"] is not None and nearest["error_m"] < 1.5:
        if nearest["true"] in matched_true:
            return f"duplicate of {nearest['true']}"
        return f"{nearest['true']}, mislocated by {nearest['error_m']:.2f} m"
    return "nothing"


FIRE_SAME_M = 1.0
"""Heat mapped by the walking scans within this of a reported fire is that fire's heated
surroundings, m: surfaces read above 100 °C up to about 0.8 m from 900 °C flames (FireConfig)."""


def fires_found(fire_tracks, nav) -> list[dict]:
    """The fires captures saw (``seen_by: capture``), then the heat only the walking scans mapped
    (``seen_by: walking scans``, hottest patch first), one entry per place ``FIRE_SAME_M`` apart.

    A fire behind a wall can keep the robot out of a corridor through the heat of the wall's near
    face while no capture ever frames it; it is still a fire the firefighters must hear about.
    """
    out = [{"position": np.round(t.position, 3).tolist(), "peak_c": round(t.peak_c, 1),
            "seen_by": "capture"} for t in fire_tracks]  # fmt: skip
    occupancy = getattr(nav, "occupancy", None)
    sources = occupancy.heat_sources() if hasattr(occupancy, "heat_sources") else []
    for xy, peak in sorted(sources, key=lambda source: -source[1]):
        if all(np.hypot(*(xy - np.asarray(f["position"][:2]))) > FIRE_SAME_M for f in out):
            out.append({"position": np.round(xy, 3).tolist(), "peak_c": round(peak, 1),
                        "seen_by": "walking scans"})  # fmt: skip
    return out


def evaluate(state) -> dict:
    """results.json's content from a (finished or interrupted) mission state."""
    config, building, robot, nav, tracker = (state.config, state.building, state.robot,
                                             state.navigator, state.tracker)  # fmt: skip
    layout = building.layout if building is not None else None
    truth = _survivor_truth(layout) if layout is not None else []
    reach = {r["name"]: r for r in survivors_within_reach(layout)} if layout is not None else {}
    for t in truth:
        t.update({k: reach[t["name"]][k] for k in ("within_reach", "seen_from_m")})
    survivors = tracker.survivors() if tracker is not None else []
    found = [t.position for t in survivors]
    matches = match_survivors(found, truth)
    matched = {m["true"] for m in matches if m["hit"]}
    false_reports = []
    for track, m in zip(survivors, matches, strict=True):
        if not m["hit"]:
            false_reports.append({"survivor": track.id, "position": np.round(track.position, 3).tolist(),
                                  "what": _what_was_there(track.position, layout, matched, m),
                                  "cues": track.cues})  # fmt: skip
    fires = tracker.fires() if tracker is not None else []
    path = list(getattr(robot, "path", []) or [])
    true_xy = np.array([p["true"] for p in path]) if path else np.zeros((0, 2))
    path_length = float(np.linalg.norm(np.diff(true_xy, axis=0), axis=1).sum()) if len(true_xy) > 1 else 0.0
    errors = list(getattr(robot, "pose_errors", []) or [])
    timing = {"physics": 0.0, "rendering": 0.0, "localisation": 0.0, "planning": 0.0}
    timing.update({k: float(v) for k, v in (getattr(robot, "timing", {}) or {}).items()})
    timing["planning"] = float((getattr(nav, "timing", {}) or {}).get("planning", timing["planning"]))
    timing.update({k: float(v) for k, v in state.timing.items()})
    rooms_all = [r.name for r in layout.rooms] + ["corridor"] if layout is not None else []
    unsearched = _unsearched(nav, state)
    unsearched_names = {u["room"] for u in unsearched}
    searched = sorted({v["room"] for v in state.viewpoints_visited if v["reached"]}
                      - unsearched_names)  # fmt: skip
    if not state.complete:  # rooms never reached because the mission stopped
        for room in rooms_all:
            if room not in searched and room not in unsearched_names:
                unsearched.append({"room": room, "reason": "mission stopped before it"})
    events = state.events.events if state.events is not None else []
    coverage = floor_coverage(nav, unsearched_names)
    partly = partly_searched(state.viewpoints_visited, searched, coverage)
    results = {
        "seed": config.seed, "smoke": config.smoke, "oracle_pose": config.oracle_pose,
        "thermal_cue": config.thermal_cue,
        "complete": bool(state.complete), "error": state.error,
        "survivors_true": len(truth), "survivors_found": len(survivors),
        "survivor_positions_true": [{"name": t["name"], "head": np.round(t["head"], 3).tolist(),
                                     "torso": np.round(t["torso"], 3).tolist(), "pose": t["pose"],
                                     "room": t["room"], "within_reach": t["within_reach"],
                                     "seen_from_m": t["seen_from_m"]} for t in truth],  # fmt: skip
        "survivors_within_reach": sum(1 for t in truth if t["within_reach"]),
        "survivor_positions_found": [np.round(p, 3).tolist() for p in found],
        "position_errors_m": [m["error_m"] for m in matches],
        "survivor_matches": matches,
        "detector_cue": [_cue(t) for t in survivors],
        "false_reports": false_reports,
        "fires_found": fires_found(fires, nav),
        "fires_true": [{"name": f.name, "position": list(f.center), "temperature_c": f.base_temperature_c}
                       for f in (layout.fires if layout is not None else [])],  # fmt: skip
        "rejections": [{"track": t.id, "kind": t.kind, "reason": t.observations[0].reason,
                        "position": np.round(t.position, 3).tolist()}
                       for t in (tracker.rejects() if tracker is not None else [])],  # fmt: skip
        "rooms_searched": searched,
        "rooms_unsearched": unsearched,
        "floor_coverage": coverage,
        "rooms_partly_searched": partly,
        "missed_survivors": missed_survivors(
            truth, matched, tracker.tracks if tracker is not None else [],
            [f.center[:2] for f in (layout.fires if layout is not None else [])], unsearched, partly),
        "relooks": list(state.relooks),
        "rejected_after_confirmation": [
            {"track": t.id, "position": np.round(t.position, 3).tolist(), "reason": why}
            for t, why in (tracker.vetoed() if tracker is not None else [])],
        "pose_error_m": {"mean": round(float(np.mean(errors)), 4) if errors else None,
                         "max": round(float(np.max(errors)), 4) if errors else None},  # fmt: skip
        "path_length_m": round(path_length, 3),
        "sim_time_s": round(float(getattr(robot, "sim_time", 0.0) or 0.0), 3),
        "wall_time_s": round(time.perf_counter() - state.wall_start, 2),
        "stranded_events": sum(1 for e in events if e["kind"] == "stranded"),
        "trapped": next((e["reason"] for e in events if e["kind"] == "trapped"), None),
        "viewpoints_planned": state.viewpoints_planned,
        "viewpoints_reached": sum(1 for v in state.viewpoints_visited if v["reached"]),
        "views": state.views,
        "timing_s": {k: round(v, 2) for k, v in sorted(timing.items())},
        "peak_rss_mb": _peak_rss_mb(),
    }  # fmt: skip
    if config.variants:
        results["variant_observations"] = state.variant_views
    return results


def _peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MiB (a sweep worker: over its missions)."""
    import resource

    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)  # Linux: KiB


def _cue(track) -> str:
    cues = set(track.cues)
    return "both" if cues == {"face", "thermal"} else (cues.pop() if cues else "none")


def _unsearched(nav, state) -> list[dict]:
    getter = getattr(nav, "unsearched", None)
    rows = []
    if callable(getter):
        try:
            items = getter()
        except Exception as error:  # noqa: BLE001 -- a broken navigator must not stop the report
            items = [("?", f"navigator could not say ({error})")]
        for item in items or []:
            if isinstance(item, dict):
                rows.append({"room": str(item.get("room")), "reason": str(item.get("reason"))})
                if item.get("looked_in_from") is not None:  # not entered; seen through a doorway
                    rows[-1]["looked_in_from"] = [float(v) for v in item["looked_in_from"]]
            elif isinstance(item, list | tuple) and len(item) >= 2:
                rows.append({"room": str(item[0]), "reason": str(item[1])})
            else:
                rows.append({"room": str(getattr(item, "room", item)),
                             "reason": str(getattr(item, "reason", "unsearched"))})  # fmt: skip
    return rows


def _looked_in(row: dict) -> str:
    where = row.get("looked_in_from")
    return "" if where is None else f"; looked in through its doorway from ({where[0]:.2f}, {where[1]:.2f}) m"


def missed_survivors(truth: list[dict], matched: set[str], tracks, fires_xy, rooms_unsearched: list[dict],
                     partly: list[dict]) -> list[dict]:  # fmt: skip
    """Each true survivor no report matched, with what a researcher asks first: her room's
    status (``searched``, ``searched in part`` or ``unsearched``, with the reason), the
    distance to the nearest true fire (the main loss on buildings not tuned on lies beside
    fires), and the nearest track the robot kept: its verdict, kind, the first reason and its
    distance to her head or torso. Ground truth, for evaluation only."""
    unsearched = {u["room"]: u["reason"] for u in rooms_unsearched}
    part = {u["room"]: u["reason"] for u in partly}
    fires_xy = np.asarray(fires_xy, float).reshape(-1, 2)
    track_xy = np.asarray([t.position[:2] for t in tracks], float).reshape(-1, 2)
    out = []
    for t in truth:
        if t["name"] in matched:
            continue
        parts = np.asarray([t["head"][:2], t["torso"][:2]], float)
        if t["room"] in unsearched:
            status, why = "unsearched", unsearched[t["room"]]
        elif t["room"] in part:
            status, why = "searched in part", part[t["room"]]
        else:
            status, why = "searched", None
        fire_m, _ = _nearest(parts, fires_xy)
        track_m, k = _nearest(parts, track_xy)
        nearest = None if k is None else {
            "track": tracks[k].id, "verdict": tracks[k].verdict, "kind": tracks[k].kind,
            "reason": tracks[k].observations[0].reason, "distance_m": track_m}  # fmt: skip
        out.append({"name": t["name"], "pose": t["pose"], "room": t["room"], "room_status": status,
                    "room_reason": why, "nearest_fire_m": fire_m, "nearest_track": nearest,
                    "within_reach": t.get("within_reach")})  # fmt: skip
    return out


def _nearest(parts: np.ndarray, points: np.ndarray) -> tuple[float | None, int | None]:
    """The distance (m, rounded to 1 mm) from the nearest of ``parts`` (P, 2) to the nearest of
    ``points`` (N, 2), and that point's index; (None, None) without points."""
    if not len(points):
        return None, None
    distance = np.hypot(*(points[:, None, :] - parts[None]).transpose(2, 0, 1)).min(axis=1)
    k = int(np.argmin(distance))
    return round(float(distance[k]), 3), k


def partly_searched(viewpoints_visited: list[dict], searched: list[str], coverage: dict | None) -> list[dict]:
    """Searched rooms with a planned viewpoint the robot did not reach (not one it skipped as not
    needed, ``navigation.NOT_NEEDED``): each room once, with the first such viewpoint's reason,
    how many it missed and the share of its floor the depth camera saw. A room entered at its
    door but cut in two by a fire is searched only in part (seed 200, a building not tuned on: a
    third of the room seen, a survivor in the rest), and the firefighters must be told so rather
    than read "searched"."""
    from firebot.mission.navigation import NOT_NEEDED

    rooms = (coverage or {}).get("rooms", {})
    out = []
    for room in searched:
        missed = [v for v in viewpoints_visited if v["room"] == room and not v["reached"]
                  and not str(v.get("reason") or "").startswith(NOT_NEEDED)]  # fmt: skip
        if missed:
            out.append({"room": room, "reason": str(missed[0].get("reason") or "not reached"),
                        "viewpoints_missed": len(missed),
                        "floor_coverage": rooms.get(room)})  # fmt: skip
    return out


def floor_coverage(nav, unsearched: set[str] = frozenset()) -> dict | None:
    """Fraction of each room's floor the depth camera saw, split into reachable and unsearched.

    The navigator measures it (``Navigator.floor_coverage()``: a room's floor cells less those
    under mapped furniture, seen when a depth point fell on the floor in them); without that, a
    navigator with an occupancy map is measured here the same way (the room's rectangle, more than
    ``robot_radius_m`` from a plan wall). ``mean`` averages the reachable rooms (those not in
    ``unsearched``), ``unsearched_rooms`` gives the others' figures. None without a map.
    """
    own = getattr(nav, "floor_coverage", None)
    per_room = None
    if callable(own):
        try:
            per_room = own()
        except Exception:  # noqa: BLE001 -- a broken navigator must not stop the report
            per_room = None
    if per_room is None:
        per_room = _rect_coverage(nav)
    if not isinstance(per_room, dict):
        return None if per_room is None else {"mean": round(float(per_room), 4), "rooms": {},
                                              "unsearched_rooms": {}}  # fmt: skip
    rooms, others = {}, {}
    for name, value in per_room.items():
        if name == "overall":
            continue
        (others if name in unsearched else rooms)[name] = round(float(value), 4)
    mean = round(float(np.mean(list(rooms.values()))), 4) if rooms else None
    return {"mean": mean, "rooms": rooms, "unsearched_rooms": others}


def _rect_coverage(nav) -> dict | None:
    occupancy = getattr(nav, "occupancy", None)
    plan = getattr(nav, "floor_plan", None)
    if occupancy is None or plan is None:
        return None
    xs, ys = occupancy.cell_centres()
    seen = occupancy.floor_hits > 0
    inner = occupancy.wall_distance > occupancy.config.robot_radius_m
    out = {}
    for room in plan["rooms"]:
        x0, y0, x1, y1 = room["rect"]
        cells = inner & ((xs[None, :] > x0) & (xs[None, :] < x1)) & ((ys[:, None] > y0) & (ys[:, None] < y1))
        if cells.any():
            out[room["name"]] = float((seen & cells).sum() / cells.sum())
    return out


def _coverage_text(coverage) -> str:
    if not isinstance(coverage, dict):
        return "not measured" if coverage is None else f"{float(coverage):.0%}"
    rooms = ", ".join(f"{html.escape(str(k))} {v:.0%}" for k, v in coverage.get("rooms", {}).items())
    mean = coverage.get("mean")
    return f"{mean:.0%} of reachable rooms' floor ({rooms})" if mean is not None else "none"


# ---------------------------------------------------------------------------- pictures
CUE_COLOURS = {("face", "person"): (40, 220, 40), ("thermal", "person"): (255, 200, 0),
               ("face", "reject"): (230, 40, 40)}  # fmt: skip


def view_panels(rgb, thermal_display, fused, boxes, width: int = 960) -> np.ndarray:
    """visible | thermal (false colour) | fused side by side, boxes drawn; (H, width, 3) uint8.

    Green: face at skin temperature; yellow: person-sized thermal region; red: face rejected."""
    import cv2

    from firebot.sim.thermal import false_colour

    tile_w = width // 3
    tile_h = tile_w * 3 // 4
    sx = tile_w / rgb.shape[1]
    fused_u8 = np.clip(np.rint(np.asarray(fused) * 255), 0, 255).astype(np.uint8)
    tiles = [np.ascontiguousarray(rgb), false_colour(thermal_display), np.repeat(fused_u8[..., None], 3, 2)]
    out = []
    for tile in tiles:
        small = cv2.resize(tile, (tile_w, tile_h), interpolation=cv2.INTER_AREA)
        for box, cue, verdict in boxes:
            colour = CUE_COLOURS.get((cue, verdict))
            if colour is None:
                continue
            x0, y0, x1, y1 = (int(round(v * sx)) for v in box)
            cv2.rectangle(small, (x0, y0), (x1, y1), colour, 1)
        out.append(small)
    return np.concatenate(out, axis=1)


def _png(image: np.ndarray) -> bytes:
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()


def _floor_map(state, results, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    layout = state.building.layout
    x0, y0, x1, y1 = layout.extent
    fig, ax = plt.subplots(figsize=(2 + (x1 - x0) * 0.75, 1.8 + (y1 - y0) * 0.75))
    for box in layout.walls:
        ax.add_patch(Polygon(box.corners(), closed=True, color="0.2"))
    for box in (*layout.furniture, *[b for b in layout.debris if b.kind == "debris_tall"]):
        ax.add_patch(Polygon(box.corners(), closed=True, color="#c8b08a", alpha=0.6))
    for decoy in layout.decoys:
        cx, cy = decoy.footprint.center
        ax.plot(cx, cy, marker="s", color="#8a2be2", ms=6, ls="none")
        ax.annotate(decoy.kind, (cx, cy), fontsize=6, color="#8a2be2", xytext=(3, 3),
                    textcoords="offset points")  # fmt: skip
    for fire in layout.fires:
        ax.plot(fire.center[0], fire.center[1], marker="*", color="orangered", ms=14, ls="none")
    for fire in results["fires_found"]:
        ax.plot(*fire["position"][:2], marker="x", color="darkred", ms=9, ls="none")
    robot_path = list(getattr(state.robot, "path", []) or [])
    if robot_path:
        true_xy = np.array([p["true"] for p in robot_path])
        est_xy = np.array([p["estimate"] for p in robot_path])
        ax.plot(true_xy[:, 0], true_xy[:, 1], color="tab:blue", lw=1.2, label="path (true)")
        ax.plot(est_xy[:, 0], est_xy[:, 1], color="tab:cyan", lw=1.0, ls="--", label="path (estimate)")
    hit_names = {m["true"] for m in results["survivor_matches"] if m["hit"]}
    out_of_reach = False
    for t in results["survivor_positions_true"]:
        found = t["name"] in hit_names
        # a miss no robot keeping the keep-out could have seen is grey, not red
        beyond = not found and t.get("within_reach") is False
        out_of_reach |= beyond
        colour = "green" if found else ("0.5" if beyond else "red")
        label = "" if found else (" (missed: out of reach)" if beyond else " (missed)")
        ax.plot(t["head"][0], t["head"][1], marker="o", mfc="none", mec=colour, ms=11, mew=2, ls="none")
        ax.annotate(t["name"] + label, t["head"][:2],
                    fontsize=6, xytext=(5, -9), textcoords="offset points", color=colour)  # fmt: skip
    for p, m in zip(results["survivor_positions_found"], results["survivor_matches"], strict=True):
        ax.plot(p[0], p[1], marker="+" if m["hit"] else "X", color="green" if m["hit"] else "red",
                ms=10, mew=2, ls="none")  # fmt: skip
    ax.plot([], [], marker="o", mfc="none", mec="green", ls="none", label="true survivor (found)")
    ax.plot([], [], marker="o", mfc="none", mec="red", ls="none", label="true survivor (missed)")
    if out_of_reach:
        ax.plot([], [], marker="o", mfc="none", mec="0.5", ls="none",
                label="true survivor (out of reach)")  # fmt: skip
    ax.plot([], [], marker="+", color="green", ls="none", label="reported survivor")
    ax.plot([], [], marker="X", color="red", ls="none", label="false report")
    ax.plot([], [], marker="*", color="orangered", ls="none", label="fire (true)")
    ax.plot([], [], marker="x", color="darkred", ls="none", label="fire (reported)")
    ax.plot([], [], marker="s", color="#8a2be2", ls="none", label="decoy (true)")
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"seed {results['seed']}, smoke {results['smoke']}: "
                 f"{results['survivors_found']} found / {results['survivors_true']} true")  # fmt: skip
    save_figure(fig, path, bbox_inches="tight")  # the legend stands outside the axes


def _timeline(events: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = [k for k in ("viewpoint", "capture", "detection", "confirm", "reject", "fire",
                         "replan", "stranded", "trapped", "pose") if any(e["kind"] == k for e in events)]  # fmt: skip
    fig, ax = plt.subplots(figsize=(9, 0.4 + 0.35 * max(1, len(kinds))))
    for row, kind in enumerate(kinds):
        times = [e["sim_time_s"] for e in events if e["kind"] == kind]
        ax.plot(times, [row] * len(times), "|", ms=10)
    ax.set_yticks(range(len(kinds)), kinds)
    ax.set_xlabel("sim time (s)")
    ax.grid(axis="x", alpha=0.3)
    save_figure(fig, path)


def _gait_figure(state, path: Path) -> bool:
    """Walking speed and pose error along the path (the tripod gait's figures for this walk)."""
    robot_path = list(getattr(state.robot, "path", []) or [])
    if len(robot_path) < 3:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([p["t"] for p in robot_path])
    true_xy = np.array([p["true"] for p in robot_path])
    est_xy = np.array([p["estimate"] for p in robot_path])
    speed = np.linalg.norm(np.diff(true_xy, axis=0), axis=1) / np.maximum(np.diff(t), 1e-6)
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 4), sharex=True)
    a.plot(t[1:], speed, lw=0.8)
    a.set_ylabel("speed (m/s)")
    b.plot(t, np.linalg.norm(est_xy - true_xy, axis=1), lw=0.8, color="tab:red")
    b.set_ylabel("pose error (m)")
    b.set_xlabel("sim time (s)")
    save_figure(fig, path)
    return True


def _write_gif(frames: list[np.ndarray], path: Path) -> bool:
    if not frames:
        return False
    import io

    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=600,
                   loop=0)  # fmt: skip
    atomic_write_bytes(path, buffer.getvalue())
    return True


# ---------------------------------------------------------------------------- html
_CHECK_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.every(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.dataset.imagesOk = ok ? 'yes' : 'no';
  document.body.dataset.imageCount = String(imgs.length);
});
</script>"""


def _table(header, rows) -> str:
    from firebot.report import html_table

    return html_table(header, rows)


def _within_reach_text(r: dict) -> str:
    """The header's note on how many survivors were within reach of the heat keep-out, when
    some were not (else nothing)."""
    n = r.get("survivors_within_reach")
    if n is None or n == r["survivors_true"]:
        return ""
    return f", of whom {n} within reach of the heat keep-out"


def write_html(state, results: dict, out: Path, files: dict[str, str]) -> Path:
    """report.html beside its PNG/GIF files (relative links; opens offline)."""
    from firebot._io import atomic_write_text

    r = results
    e = html.escape
    status = "complete" if r["complete"] else f"INCOMPLETE ({e(str(r['error']))})"
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>firebot mission seed {r['seed']}</title>",
        "<style>body{font-family:sans-serif;max-width:1150px;margin:2em auto;}"
        "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;padding:3px 8px}"
        "img{max-width:100%}.big{font-size:1.6em}</style></head><body>",
        f"<h1>Rescue mission: seed {r['seed']}, smoke {e(r['smoke'])}</h1>",
        f"<p class='big'>Survivors found: <b id='survivors-found'>{r['survivors_found']}</b> "
        f"(true: {r['survivors_true']}{_within_reach_text(r)}) &middot; false reports: {len(r['false_reports'])} &middot; "
        f"fires: {len(r['fires_found'])}</p>",
        f"<p>Mission {status}. Sim time {r['sim_time_s']:.1f} s, wall time {r['wall_time_s']:.1f} s, "
        f"path {r['path_length_m']:.1f} m, pose error mean {r['pose_error_m']['mean']} m / max "
        f"{r['pose_error_m']['max']} m{' (oracle pose)' if r['oracle_pose'] else ''}, "
        f"stranded {r['stranded_events']}×, floor coverage {_coverage_text(r['floor_coverage'])}.</p>",
    ]  # fmt: skip
    if r.get("thermal_cue") is False:
        parts.append("<p><b>The thermal cue was off:</b> people were sought as CNN faces on the "
                     "fused frames only (the paper's method alone).</p>")
    if r.get("trapped"):
        parts.append(f"<p><b>Trapped:</b> {e(r['trapped'])}. Every room after it is unsearched.</p>")
    if "map" in files:
        parts.append(f"<h2>Floor map</h2><p><img src='{files['map']}' alt='floor map'></p>")
    rows = []
    for k, (p, m, cue) in enumerate(zip(r["survivor_positions_found"], r["survivor_matches"],
                                        r["detector_cue"], strict=True)):  # fmt: skip
        rows.append([k, f"{p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}", cue, "hit" if m["hit"] else "FALSE",
                     m["true"] or "-", m["matched_to"] or "-", m["error_m"]])  # fmt: skip
    parts.append("<h2>Survivors reported</h2>" + _table(
        ["#", "position x, y, z (m)", "cue", "verdict", "nearest true", "matched to", "error (m)"], rows))
    parts.append("<p>The error is the 3-D distance to the nearer of the true survivor's head and "
                 "torso centres; the reported point is the head-like warm blob of the body's "
                 "thermal region (or the face).</p>")  # fmt: skip
    if r["false_reports"]:
        parts.append("<h3>False reports</h3>" + _table(
            ["survivor", "position", "what was there"],
            [[f["survivor"], str(f["position"]), f["what"]] for f in r["false_reports"]]))
    for key, name in sorted((k, v) for k, v in files.items() if k.startswith("survivor_")):
        index = int(key.split("_")[1])
        m = r["survivor_matches"][index]
        parts.append(f"<h3>Survivor {index}: {'hit' if m['hit'] else 'false report'}, "
                     f"error {m['error_m']} m ({e(str(m['true']))}, {e(str(m['matched_to']))})</h3>"
                     f"<p>visible | thermal | fused (green: face at skin temperature; yellow: "
                     f"person-sized thermal region)</p><p><img src='{name}' alt='{key}'></p>")  # fmt: skip
    if r.get("relooks"):
        parts.append("<h2>Second looks</h2><p>Candidates seen from one direction only (or whose "
                     "sightings disagreed) were looked at again from another stand-point.</p>"
                     + _table(["track", "target (m)", "stand-point (m)", "reached", "why not",
                               "confirmed after"],
                              [[x["track"], str(x["target"]), str(x.get("stand", "")),
                                x.get("reached"), x.get("reason") or "", x.get("confirmed", "")]
                               for x in r["relooks"]]))  # fmt: skip
    if r.get("rejected_after_confirmation"):
        parts.append("<h3>Rejected after two views</h3>" + _table(
            ["track", "position (m)", "reason"],
            [[x["track"], str(x["position"]), x["reason"]] for x in r["rejected_after_confirmation"]]))
    parts.append("<h2>Fires</h2>" + _table(
        ["position (m)", "peak °C", "seen by"],
        [[str(f["position"]), f["peak_c"], f.get("seen_by", "capture")] for f in r["fires_found"]]))
    parts.append("<h2>Rejected (and why)</h2>" + _table(
        ["kind", "position (m)", "reason"],
        [[x["kind"], str(x["position"]), x["reason"]] for x in r["rejections"]]))
    parts.append("<h2>Rooms</h2><p>Searched: " + e(", ".join(r["rooms_searched"]) or "none")
                 + f". Floor seen by the depth camera: {_coverage_text(r['floor_coverage'])}.</p>"
                 + _table(["unsearched room", "reason"],
                          [[u["room"], u["reason"] + _looked_in(u)] for u in r["rooms_unsearched"]]))  # fmt: skip
    partly = r.get("rooms_partly_searched", [])
    if partly:
        parts.append("<p>Searched only in part (a planned viewpoint was not reached):</p>" + _table(
            ["room", "why a viewpoint was not reached", "viewpoints missed", "floor seen"],
            [[u["room"], u["reason"], u["viewpoints_missed"],
              "–" if u["floor_coverage"] is None else f"{u['floor_coverage']:.0%}"] for u in partly]))  # fmt: skip
    missed = r.get("missed_survivors", [])
    if missed:
        parts.append("<h2>Missed survivors (from the ground truth)</h2>" + _table(
            ["survivor", "pose", "room", "room status", "within reach of the keep-out", "nearest fire (m)",
             "nearest track kept", "its reason"],
            [[m["name"], m["pose"], m["room"], m["room_status"] + (f": {m['room_reason']}" if m["room_reason"] else ""),
              {True: "yes", False: "no: no spot the keep-out allows sees her"}.get(m.get("within_reach"), "–"),
              "–" if m["nearest_fire_m"] is None else m["nearest_fire_m"],
              "–" if not m["nearest_track"] else
              f"{m['nearest_track']['verdict']} {m['nearest_track']['kind']} at {m['nearest_track']['distance_m']} m",
              (m["nearest_track"] or {}).get("reason", "")] for m in missed]))  # fmt: skip
    if "timeline" in files:
        parts.append(f"<h2>Timeline</h2><p><img src='{files['timeline']}' alt='timeline'></p>")
    parts.append("<h2>Timing (wall s)</h2>" + _table(list(r["timing_s"]), [list(r["timing_s"].values())]))
    if "gait" in files:
        parts.append(f"<h2>Gait and localisation</h2><p><img src='{files['gait']}' alt='gait'></p>")
    if "gif" in files:
        parts.append(f"<h2>The robot's view</h2><p><img src='{files['gif']}' alt='view'></p>")
    parts.append("<p><a href='results.json'>results.json</a> · <a href='tracks.json'>tracks.json</a> · "
                 "<a href='events.jsonl'>events.jsonl</a></p>")
    parts.append(_CHECK_SCRIPT + "</body></html>")
    return atomic_write_text(out / "report.html", "\n".join(parts))


def write_outputs(state, out: Path) -> dict:
    """results.json, tracks.json (every track and its observations), the pictures, view.gif
    and report.html; returns the results."""
    results = evaluate(state)
    write_json(out / "results.json", results)
    if state.tracker is not None:
        reported = {t.id for t in state.tracker.survivors()}
        write_json(out / "tracks.json", [{**t.record(), "survivor": t.id in reported}
                                         for t in state.tracker.tracks])  # fmt: skip
    files: dict[str, str] = {}
    if state.building is not None:
        try:
            _floor_map(state, results, out / "map.png")
            files["map"] = "map.png"
            events = state.events.events if state.events is not None else []
            _timeline(events, out / "timeline.png")
            files["timeline"] = "timeline.png"
            if _gait_figure(state, out / "gait.png"):
                files["gait"] = "gait.png"
            tracks = state.tracker.survivors() if state.tracker is not None else []
            for k, track in enumerate(tracks):
                frame = state.key_frames.get(track.id)
                if frame is None:
                    continue
                name = f"survivor_{k}.png"
                atomic_write_bytes(out / name, _png(view_panels(
                    frame["rgb"], frame["thermal"], frame["fused"], frame["boxes"])))
                files[f"survivor_{k}"] = name
            if _write_gif(state.gif, out / "view.gif"):
                files["gif"] = "view.gif"
        except Exception as error:  # noqa: BLE001 -- results.json is written; say what failed
            results["report_error"] = f"{type(error).__name__}: {error}"
            write_json(out / "results.json", results)
    write_html(state, results, out, files)
    return results


def results_without_wall_time(results: dict) -> str:
    """results.json's content minus wall-clock and memory fields, as canonical JSON (the
    determinism check)."""
    data = {k: v for k, v in results.items() if k not in ("wall_time_s", "timing_s", "peak_rss_mb")}
    return json.dumps(data, sort_keys=True)
