"""Do the building's rendered survivors look real to the project's own detector, and do the two
cameras line up on them? Measured on generated buildings, from 1 to 4 m.

For every survivor whose face can be seen, the robot is placed (teleported, standing) at 1, 1.5,
2, 2.5 and 3 m in front of the face, on a free floor cell with a clear line of sight, head tilted
onto the face. One frame set is captured and registered, and the shipped detector, unchanged,
runs on the visible image, on the thermal image (160×120, as the thermal training scenes) and on
the Kalman-fused pair, searching faces down to ``--min-face`` pixels (16 by default: from the
head's camera a face is about 54 px wide at 1 m and 18 px at 3 m). A face counts as found when a detection overlaps the face plate's true
box (from the segmentation render) with IoU ≥ 0.3. This checks that the rendered faces are
realistic; it is not a bar the detector was tuned to.

Registration: each survivor's mask in the thermal camera (segmentation), registered onto the
colour pixels with the measured depth, against the colour camera's own mask, at 1–4 m (IoU);
also without the pixels the thermal camera cannot see (``thermal_occlusion``, which
``register_frame`` leaves without a reading), and how many of the survivor's registered pixels
that fall on something else ("ghost") those are.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_building_sensors.py [--seeds 0-4] [--out DIR]
    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_building_sensors.py --seeds 0 \
        --figure docs/images/building.png      # the README picture

Writes ``DIR/faces.csv`` (one row per capture and modality), ``DIR/registration.csv`` and
``DIR/summary.json``; prints the recall table and the IoU distribution.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from firebot._io import write_csv, write_json  # noqa: E402
from firebot.detection.boxes import box_iou  # noqa: E402
from firebot.detection.detector import Detector  # noqa: E402
from firebot.detection.paired import pair_single_shot, thermal_alone_detector  # noqa: E402
from firebot.fusion.kalman import kalman_fuse  # noqa: E402
from firebot.imageio import to_grey_float  # noqa: E402
from firebot.sim.building import BuildingConfig, build_building, occupancy_grid  # noqa: E402
from firebot.sim.cameras import SensorHead, SensorHeadConfig  # noqa: E402
from firebot.sim.head import RGBD_CAMERA  # noqa: E402
from firebot.sim.physics import HexapodPhysics  # noqa: E402
from firebot.sim.thermal_registration import mask_iou, register_thermal, thermal_occlusion  # noqa: E402

DISTANCES_M = (1.0, 1.5, 2.0, 2.5, 3.0)
REGISTRATION_DISTANCES_M = (1.0, 2.0, 3.0, 4.0)
DIRECTIONS = 16
MIN_FACE_PIXELS = 30
HIT_IOU = 0.3
MODALITIES = ("visible", "thermal", "fused", "thermal_single_shot", "pair_single_shot")


def _parse_seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def _bbox(mask: np.ndarray) -> np.ndarray | None:
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return None
    return np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1], np.float64)


def _camera_offset(physics: HexapodPhysics, model) -> tuple[np.ndarray, float]:
    """The colour camera's position relative to the torso (torso frame) and its height."""
    camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, RGBD_CAMERA)
    data = physics.data
    mujoco.mj_forward(model, data)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    offset = data.xmat[torso].reshape(3, 3).T @ (data.cam_xpos[camera] - data.xpos[torso])
    return offset, float(data.cam_xpos[camera][2])


def _viewpoints(building, data, face_geom, free, grid, camera_height, distances=DISTANCES_M):
    """Per distance, the robot position (x, y) and yaw with the best view of the face's front."""
    model = building.model
    face = data.geom_xpos[face_geom].copy()
    prefix = model.geom(face_geom).name.rsplit("/", 1)[0]
    same_head = {f"{prefix}/face", f"{prefix}/head"}
    normal = data.geom_xmat[face_geom].reshape(3, 3)[:, 0]
    found = {}
    for distance in distances:
        best = None
        for angle in np.linspace(0, 2 * np.pi, DIRECTIONS, endpoint=False):
            direction = np.array([np.cos(angle), np.sin(angle)])
            camera = np.array([*(face[:2] + distance * direction), camera_height])
            to_camera = (camera - face) / np.linalg.norm(camera - face)
            facing = float(normal @ to_camera)
            if facing < 0.2:
                continue
            cell = grid.cell_of(camera[None, :2])[0]
            if not (0 <= cell[0] < free.shape[0] and 0 <= cell[1] < free.shape[1]):
                continue
            if not free[cell[0], cell[1]]:
                continue
            geom_hit = np.zeros(1, np.int32)
            # Line of sight from the camera to the face: the first geom hit must be the face.
            ray = face - camera
            mujoco.mj_ray(model, data, camera, ray / np.linalg.norm(ray), None, 1, -1, geom_hit)
            # (the face plate sits in the head's surface: a ray may meet the head first)
            if geom_hit[0] < 0 or model.geom(int(geom_hit[0])).name not in same_head:
                continue
            if best is None or facing > best[0]:
                best = (facing, camera[:2], float(np.arctan2(-direction[1], -direction[0])))
        if best is not None:
            found[distance] = best
    return found


def _detect_hits(detector, image, truth_box, min_face: float) -> tuple[bool, float]:
    detections = detector.detect(visible=image, min_face=min_face)
    if not detections:
        return False, 0.0
    boxes = np.array([d.box for d in detections])
    iou = box_iou(truth_box[None], boxes)[0]
    return bool(iou.max() >= HIT_IOU), float(iou.max())


def run(seeds: list[int], out: Path, min_face: float = 16.0) -> dict:
    detector = Detector.load()
    pair_model = pair_single_shot()
    thermal_model = thermal_alone_detector()
    face_rows, registration_rows = [], []
    started = time.perf_counter()
    for seed in seeds:
        for smoke in ("none", "dense"):
            building = build_building(BuildingConfig(seed=seed, smoke=smoke))
            model = building.model
            physics = HexapodPhysics(model)
            head = SensorHead(model, physics.data, SensorHeadConfig(truth=True))
            offset, camera_height = _camera_offset(physics, model)
            grid = occupancy_grid(building, inflate=0.25)
            free = ~grid.occupied
            survivor_geoms = {
                s.name: np.array(
                    [g for g in range(model.ngeom) if model.geom(g).name.startswith(f"{s.name}/")]
                )
                for s in building.layout.survivors
            }
            for survivor in building.layout.survivors:
                face_geom = next(
                    g for g in survivor_geoms[survivor.name] if model.geom(g).name.endswith("/face")
                )
                views = _viewpoints(building, physics.data, face_geom, free, grid, camera_height)
                for distance, (_, xy, yaw) in views.items():
                    rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
                    torso_xy = xy - rotation @ offset[:2]
                    physics.set_torso_pose(
                        np.array([*torso_xy, 0.1]),
                        np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]),
                    )
                    face = physics.data.geom_xpos[face_geom]
                    tilt = float(np.clip(np.arctan2(camera_height - face[2], distance), -0.5, 1.2))
                    head.set_head(0.0, tilt)
                    frame = head.capture(building, rng=np.random.default_rng(seed))
                    truth = frame.truth
                    pair = head.register(frame)
                    visible_box = _bbox(truth.rgbd_geoms == face_geom)
                    thermal_box = _bbox(truth.thermal_geoms == face_geom)
                    visible_px = int((truth.rgbd_geoms == face_geom).sum())
                    if visible_box is None or visible_px < MIN_FACE_PIXELS:
                        continue
                    grey = to_grey_float(frame.rgb)
                    fused = kalman_fuse(grey, pair.thermal_display)
                    base = {"seed": seed, "smoke": smoke, "survivor": survivor.name,
                            "pose": survivor.pose, "distance_m": distance,
                            "face_px": visible_px,
                            "face_width_px": float(visible_box[2] - visible_box[0])}  # fmt: skip
                    hit, iou = _detect_hits(detector, grey, visible_box, min_face)
                    face_rows.append({**base, "modality": "visible", "found": hit, "iou": iou})
                    hit, iou = _detect_hits(detector, fused, visible_box, min_face)
                    face_rows.append({**base, "modality": "fused", "found": hit, "iou": iou})
                    if thermal_box is not None:
                        thermal = detector.detect(thermal=frame.thermal_display)
                        boxes = np.array([d.box for d in thermal]).reshape(-1, 4)
                        iou = (
                            float(box_iou(thermal_box[None], boxes)[0].max()) if len(boxes) else 0.0
                        )
                        face_rows.append({**base, "modality": "thermal", "found": iou >= HIT_IOU,
                                          "iou": iou})  # fmt: skip
                        if thermal_model is not None:
                            found = thermal_model.detect(thermal=frame.thermal_display)
                            boxes = np.array([d.box for d in found]).reshape(-1, 4)
                            iou = (
                                float(box_iou(thermal_box[None], boxes)[0].max())
                                if len(boxes) else 0.0
                            )  # fmt: skip
                            face_rows.append({**base, "modality": "thermal_single_shot",
                                              "found": iou >= HIT_IOU, "iou": iou})  # fmt: skip
                    if pair_model is not None:
                        found = pair_model.detect_frame(
                            np.stack([grey, to_grey_float(pair.thermal_display)]), min_face=min_face
                        )
                        boxes = np.array([d.box for d in found]).reshape(-1, 4)
                        iou = float(box_iou(visible_box[None], boxes)[0].max()) if len(boxes) else 0.0
                        face_rows.append({**base, "modality": "pair_single_shot",
                                          "found": iou >= HIT_IOU, "iou": iou})  # fmt: skip
                if smoke != "none":
                    continue
                # Registration IoU of the whole survivor at 1–4 m (clear air).
                views = _viewpoints(building, physics.data, face_geom, free, grid, camera_height,
                                    REGISTRATION_DISTANCES_M)  # fmt: skip
                torso = physics.data.geom_xpos[survivor_geoms[survivor.name]].mean(axis=0)
                for distance, (_, xy, yaw) in views.items():
                    rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
                    physics.set_torso_pose(
                        np.array([*(xy - rotation @ offset[:2]), 0.1]),
                        np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]),
                    )
                    tilt = float(np.clip(np.arctan2(camera_height - torso[2], distance), -0.5, 1.2))
                    head.set_head(0.0, tilt)
                    frame = head.capture(building, rng=np.random.default_rng(seed))
                    truth = frame.truth
                    measured = frame.depth[frame.depth > 0]
                    labels, inside = register_thermal(
                        truth.thermal_geoms, frame.depth, frame.rgbd_intrinsics, frame.rgbd_pose,
                        frame.thermal_intrinsics, frame.thermal_pose,
                        hole_depth_m=float(np.median(measured)) if measured.size else 3.0,
                        nearest=True,
                    )  # fmt: skip
                    ids = survivor_geoms[survivor.name]
                    colour_mask = np.isin(truth.rgbd_geoms, ids) & inside
                    if colour_mask.sum() < 200:
                        continue
                    thermal_mask = np.isin(labels, ids) & inside
                    # what register_frame withholds: pixels the thermal camera cannot see
                    occluded = thermal_occlusion(frame.depth, frame.rgbd_intrinsics, frame.rgbd_pose,
                                                 frame.thermal_intrinsics, frame.thermal_pose)  # fmt: skip
                    ghost = thermal_mask & ~colour_mask  # her reading on something else's pixels
                    registration_rows.append({
                        "seed": seed, "survivor": survivor.name, "pose": survivor.pose,
                        "distance_m": distance,
                        "iou": mask_iou(colour_mask, thermal_mask),
                        "iou_without_occluded": mask_iou(colour_mask & ~occluded, thermal_mask & ~occluded),
                        "ghost_px": int(ghost.sum()), "ghost_px_occluded": int((ghost & occluded).sum()),
                        "survivor_px_occluded": int((colour_mask & occluded).sum()),
                    })  # fmt: skip
            head.close()
    summary = _summarise(face_rows, registration_rows, time.perf_counter() - started)
    out.mkdir(parents=True, exist_ok=True)
    if face_rows:
        write_csv(out / "faces.csv", list(face_rows[0]), [list(r.values()) for r in face_rows])
    if registration_rows:
        write_csv(
            out / "registration.csv",
            list(registration_rows[0]),
            [list(r.values()) for r in registration_rows],
        )
    write_json(out / "summary.json", summary)
    return summary


def _summarise(face_rows, registration_rows, wall_s: float) -> dict:
    recall = {}
    for smoke in ("none", "dense"):
        for modality in MODALITIES:
            rows = [r for r in face_rows if r["smoke"] == smoke and r["modality"] == modality]
            if rows:
                recall[f"{modality}/{smoke}"] = {
                    "faces": len(rows),
                    "recall": round(float(np.mean([r["found"] for r in rows])), 3),
                }
    ious = np.array([r["iou"] for r in registration_rows])
    registration = {}
    if ious.size:
        registration = {
            "n": int(ious.size),
            "mean": round(float(ious.mean()), 3),
            "median": round(float(np.median(ious)), 3),
            "p10": round(float(np.quantile(ious, 0.1)), 3),
            "min": round(float(ious.min()), 3),
            "mean_without_occluded": round(float(np.mean([r["iou_without_occluded"] for r in registration_rows])), 3),
            "ghost_px": int(sum(r["ghost_px"] for r in registration_rows)),
            "ghost_px_occluded": int(sum(r["ghost_px_occluded"] for r in registration_rows)),
            "survivor_px_occluded": int(sum(r["survivor_px_occluded"] for r in registration_rows)),
        }
    return {
        "recall_iou_0_3": recall,
        "registration_iou": registration,
        "wall_time_s": round(wall_s, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seeds", default="0-4", help="building seeds, e.g. 0-4 or 0,3 (default 0-4)"
    )
    parser.add_argument("--out", default="runs/bench_building_sensors", help="output folder")
    parser.add_argument(
        "--min-face", type=float, default=16.0,
        help="smallest face width searched in the 640×480 frames, px (default 16: a face is "
        "about 54 px at 1 m and 18 px at 3 m from the head's camera)",
    )  # fmt: skip
    parser.add_argument(
        "--figure", default=None,
        help="only write the README picture (floor plan + views, clear and dense) to this PNG",
    )  # fmt: skip
    args = parser.parse_args()
    if args.figure:
        print(f"wrote {write_figure(_parse_seeds(args.seeds)[0], Path(args.figure))}")
        return
    summary = run(_parse_seeds(args.seeds), Path(args.out), args.min_face)
    print("detector recall on faces in view at 1–3 m (IoU ≥ 0.3 with the face plate):")
    print("| modality | clear air | dense smoke |")
    print("|---|---|---|")
    for modality in MODALITIES:
        cells = []
        for smoke in ("none", "dense"):
            cell = summary["recall_iou_0_3"].get(f"{modality}/{smoke}")
            cells.append(f"{cell['recall']:.2f} ({cell['faces']})" if cell else "–")
        print(f"| {modality} | {cells[0]} | {cells[1]} |")
    print(f"registration IoU of survivor masks at 1–4 m: {json.dumps(summary['registration_iou'])}")
    print(f"wall time {summary['wall_time_s']} s")



def write_figure(seed: int, path: Path, distance_m: float = 1.5) -> Path:
    """The README picture: the floor plan beside one viewpoint's visible, thermal and fused
    views of a survivor, in clear air (top) and in dense smoke (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from firebot.fusion.colour import fuse_colour
    from firebot.sim.building import draw_floor_plan
    from firebot.sim.thermal import false_colour

    rows = []
    for smoke in ("none", "dense"):
        building = build_building(BuildingConfig(seed=seed, smoke=smoke))
        model = building.model
        physics = HexapodPhysics(model)
        head = SensorHead(model, physics.data, SensorHeadConfig())
        offset, camera_height = _camera_offset(physics, model)
        grid = occupancy_grid(building, inflate=0.25)
        for survivor in building.layout.survivors:
            face_geom = model.geom(f"{survivor.name}/face").id
            views = _viewpoints(
                building, physics.data, face_geom, ~grid.occupied, grid, camera_height, (distance_m,)
            )
            if views:
                break
        else:
            raise ValueError(f"building seed {seed} has no survivor face in view at {distance_m} m")
        _, xy, yaw = views[distance_m]
        rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        physics.set_torso_pose(
            np.array([*(xy - rotation @ offset[:2]), 0.1]),
            np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]),
        )
        face = physics.data.geom_xpos[face_geom]
        head.set_head(0.0, float(np.arctan2(camera_height - face[2], distance_m)) + 0.15)
        frame = head.capture(building, rng=np.random.default_rng(seed))
        pair = head.register(frame)
        rows.append((smoke, frame.rgb, false_colour(frame.thermal_display),
                     fuse_colour(frame.rgb, pair.thermal_display)))  # fmt: skip
        head.close()
    plan = path.with_name(path.stem + "_plan.png")
    draw_floor_plan(building.layout, plan)
    fig = plt.figure(figsize=(10, 10.2))
    grid_spec = fig.add_gridspec(3, 3, height_ratios=[1.45, 1, 1], wspace=0.03, hspace=0.06)
    ax = fig.add_subplot(grid_spec[0, :])
    ax.imshow(plt.imread(plan))
    ax.set_axis_off()
    for r, (smoke, visible, thermal, fused) in enumerate(rows):
        for c, (title, picture) in enumerate(
            (("visible", visible), ("thermal (false colour)", thermal), ("fused (colour)", fused))
        ):
            ax = fig.add_subplot(grid_spec[1 + r, c])
            ax.imshow(picture)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(title, fontsize=10)
            if c == 0:
                ax.set_ylabel("clear air" if smoke == "none" else "dense smoke", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    plan.unlink()
    return path


if __name__ == "__main__":
    main()
