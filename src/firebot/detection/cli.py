"""``firebot detect`` and ``firebot detector train`` (evaluate / noise come from ``evaluation.cli``)."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
from pathlib import Path

from firebot.cli_options import add_out, add_resume, add_seed

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}
PIPELINES = ("paired", "windows", "paper", "visible", "thermal")


def register(subparsers: argparse._SubParsersAction) -> None:
    det = subparsers.add_parser(
        "detect",
        help="find faces in a visible and/or thermal image (or folders of them)",
        description="Detect faces. Both images -> the paired pipeline by default (the single-shot "
        "pair model: one pass over both cameras; --pipeline windows: each camera searched by the "
        "window detector, boxes merged by weighted box fusion); --pipeline paper fuses the pair first "
        "(the paper's order); either image alone works. Single mode writes DIR/detections.json and DIR/overlay.png; folder mode writes "
        "DIR/<stem>.json per image (pairs matched by file stem).",
    )
    det.add_argument("--visible", help="visible image file")
    det.add_argument("--thermal", help="thermal image file (same size as --visible)")
    det.add_argument("--visible-dir", help="folder of visible images (batch mode)")
    det.add_argument("--thermal-dir", help="folder of thermal images (batch mode)")
    add_out(det)
    det.add_argument("--weights", help="weights file (default: the shipped model)")
    det.add_argument(
        "--min-face",
        type=float,
        default=None,
        help="smallest face width, px (default 40, or a tenth of a small frame's "
        "shorter side, at least 12)",
    )
    det.add_argument(
        "--threshold",
        type=float,
        default=None,
        help="score threshold (default: each model's own, chosen on validation data)",
    )
    det.add_argument(
        "--pipeline",
        choices=list(PIPELINES),
        default=None,
        help="paired (default with both images): the single-shot pair model; windows: each "
        "camera's window detections, then weighted box fusion; paper: Kalman-fuse, then "
        "detect; visible / thermal: that image only",
    )
    det.add_argument(
        "--no-refine",
        action="store_true",
        help="report the raw pyramid windows, without the box refiner",
    )
    det.set_defaults(func=run_detect)

    group = subparsers.add_parser("detector", help="train and evaluate the face detector")
    sub = group.add_subparsers(dest="detector_command", metavar="COMMAND", required=True)
    tr = sub.add_parser("train", help="train the face/non-face CNN on the real data")
    add_seed(tr)
    add_out(tr, "output folder (checkpoints, cache, weights)")
    tr.add_argument(
        "--arch",
        choices=["deep", "paper", "proposal", "box", "centre"],
        default="deep",
        help="network: deep (default detector), paper (the paper's exactly), proposal (the "
        "cascade's first stage), box (the box refiner; writes box.safetensors) or centre (the "
        "single-shot thermal detector; writes thermal_centre.safetensors)",
    )
    tr.add_argument(
        "--recipe",
        choices=["default", "thermal", "pair", "visible"],
        default=None,
        help="training data: default (every camera) or thermal (the thermal camera's model, "
        "weights/thermal.safetensors); with --arch centre: thermal (default, "
        "thermal_centre.safetensors), pair (a registered pair, pair_centre.safetensors) or "
        "visible (photographs, visible_centre.safetensors)",
    )
    tr.add_argument("--epochs", type=int, default=None, help="epochs (default 10)")
    tr.add_argument(
        "--steps", type=int, default=None, help="training steps (centre only; default 3000)"
    )
    tr.add_argument(
        "--thermal-composites",
        type=int,
        default=None,
        help="centre, thermal recipe: add the thermal halves of this many composite pairs "
        "(other thermal cameras) to the Lepton frames (default 0)",
    )
    tr.add_argument(
        "--threads", type=int, default=None, help="torch CPU threads (default 2; not for box)"
    )
    tr.add_argument("--data", default=None, help="shared data folder (default ../shared/data)")
    tr.add_argument("--n-negatives", type=int, default=None, help="random scene negatives")
    tr.add_argument("--lfw-limit", type=int, default=None, help="faces_lfw photos used")
    tr.add_argument("--web-limit", type=int, default=None, help="faces_web crops used")
    tr.add_argument("--hard-negatives", type=int, default=None, help="most hard negatives")
    tr.add_argument(
        "--mine-after-epoch",
        type=int,
        default=None,
        help="mine hard negatives after this epoch (0 = never)",
    )
    tr.add_argument(
        "--mine-every",
        type=int,
        default=None,
        help="mine again every this many epochs (default 1; 0 = one round)",
    )
    tr.add_argument(
        "--context-per-photo",
        type=int,
        default=None,
        help="context negatives per training photo of people (default 2)",
    )
    tr.add_argument(
        "--windows-per-epoch",
        type=int,
        default=None,
        help="random subset of windows per epoch (default: all; box: jittered windows drawn, 40000)",
    )
    tr.add_argument(
        "--mine-min-face",
        type=float,
        default=None,
        help="smallest face width searched when mining (default 40; paper 80)",
    )
    add_resume(tr, "an existing checkpoint", on_by_default=True)
    tr.set_defaults(func=run_train)
    if importlib.util.find_spec("firebot.detection.evaluation.cli") is not None:
        evaluation_cli = importlib.import_module("firebot.detection.evaluation.cli")
        if hasattr(evaluation_cli, "register_detector_commands"):
            evaluation_cli.register_detector_commands(sub)


def run_train_box(args: argparse.Namespace) -> int:
    from firebot.detection.training.refine import BoxTrainConfig, train_box_refiner

    ignored = [
        flag
        for flag, value in (
            ("--n-negatives", args.n_negatives),
            ("--web-limit", args.web_limit),
            ("--hard-negatives", args.hard_negatives),
            ("--mine-after-epoch", args.mine_after_epoch),
            ("--mine-every", args.mine_every),
            ("--context-per-photo", args.context_per_photo),
            ("--mine-min-face", args.mine_min_face),
        )
        if value is not None
    ]
    ignored += [f for f, v in (("--recipe", args.recipe), ("--threads", args.threads)) if v]
    if ignored:
        raise ValueError(f"{', '.join(ignored)} do not apply to --arch box")
    overrides = {
        "epochs": args.epochs,
        "lfw_limit": args.lfw_limit,
        "samples_per_epoch": args.windows_per_epoch,
    }
    config = BoxTrainConfig(**{k: v for k, v in overrides.items() if v is not None})
    _model, card = train_box_refiner(
        config, args.out, seed=args.seed, data_root=args.data, resume=args.resume
    )
    val = card.metrics["val"]
    print(
        f"wrote {Path(args.out) / 'box.safetensors'}: validation windows at IoU >= 0.5 with "
        f"their face {val['iou_at_least_0.5_before']:.3f} -> "
        f"{val['iou_at_least_0.5_after']:.3f} after refinement (mean IoU "
        f"{val['mean_iou_before']:.3f} -> {val['mean_iou_after']:.3f})"
    )
    return 0


def run_train_centre(args: argparse.Namespace) -> int:
    from firebot.detection.training.singleshot import CentreTrainConfig, train_centre

    ignored = [
        flag
        for flag, value in vars(args).items()
        if value is not None
        and flag
        in (
            "epochs", "n_negatives", "lfw_limit", "web_limit", "hard_negatives",
            "mine_after_epoch", "mine_every", "context_per_photo", "windows_per_epoch",
            "mine_min_face",
        )
    ]  # fmt: skip
    if ignored:
        flags = ", ".join("--" + f.replace("_", "-") for f in ignored)
        raise ValueError(f"{flags} do not apply to --arch centre")
    if args.recipe == "default":
        raise ValueError("--arch centre takes --recipe thermal, pair or visible")
    overrides = {
        "steps": args.steps,
        "threads": args.threads,
        "recipe": args.recipe,
        "thermal_composite_frames": args.thermal_composites,
    }
    config = CentreTrainConfig(**{k: v for k, v in overrides.items() if v is not None})
    out = Path(args.out)
    if not args.resume:
        for name in ("checkpoint.json", "checkpoint.safetensors"):
            (out / name).unlink(missing_ok=True)
    path = train_centre(config, out, seed=args.seed, data_root=args.data)
    import json

    from firebot.detection.cnn import card_path

    validation = json.loads(card_path(path).read_text())["metrics"]["validation"]
    for what, val in validation.items():
        print(
            f"wrote {path}: {what} AP@0.5 {val['ap_iou_0.5']:.3f} (AP@0.3 "
            f"{val['ap_iou_0.3']:.3f}), precision {val['precision']:.3f} recall "
            f"{val['recall']:.3f} at the chosen threshold {val['threshold']}"
        )
    return 0


def run_train(args: argparse.Namespace) -> int:
    from firebot.detection.training.train import TrainConfig, train_detector

    if args.arch == "box":
        return run_train_box(args)
    if args.arch == "centre":
        return run_train_centre(args)
    if args.steps is not None or args.thermal_composites is not None:
        raise ValueError("--steps and --thermal-composites apply to --arch centre only")

    overrides = {
        "arch": args.arch,
        "recipe": args.recipe,
        "epochs": args.epochs,
        "torch_threads": args.threads,
        "n_negatives": args.n_negatives,
        "lfw_limit": args.lfw_limit,
        "web_limit": args.web_limit,
        "hard_negatives": args.hard_negatives,
        "mine_after_epoch": args.mine_after_epoch,
        "mine_every": args.mine_every,
        "context_per_photo": args.context_per_photo,
        "windows_per_epoch": args.windows_per_epoch,
    }
    config = TrainConfig(**{k: v for k, v in overrides.items() if v is not None})
    if args.mine_min_face is not None:
        config.mine_min_face = args.mine_min_face
    elif config.arch == "paper":
        config.mine_min_face = 80.0  # the paper net upscales the frame for small faces: slow
    _model, card = train_detector(
        config, args.out, seed=args.seed, data_root=args.data, resume=args.resume
    )
    val = card.metrics["val"]
    noisy = next(v for k, v in val.items() if k.startswith("salt_pepper"))
    print(
        f"wrote {Path(args.out) / 'detector.safetensors'}: val accuracy clean "
        f"{val['clean']['accuracy']:.4f}, salt-and-pepper {noisy['accuracy']:.4f}"
    )
    return 0


def _images_by_stem(folder: str | None) -> dict[str, Path]:
    if folder is None:
        return {}
    path = Path(folder)
    if not path.is_dir():
        raise FileNotFoundError(f"image folder {folder!r} does not exist")
    return {p.stem: p for p in sorted(path.iterdir()) if p.suffix.lower() in IMAGE_SUFFIXES}


def _write_detections(path: Path, detections) -> None:
    from firebot._io import write_json

    write_json(path, {"detections": [d.to_dict() for d in detections]})


def resolve_pipeline(pipeline: str | None, has_visible: bool, has_thermal: bool) -> str:
    """The pipeline to run: ``pipeline`` checked against the images given, or the default
    (paired with both images, else the one camera given)."""
    if pipeline is None:
        if has_visible and has_thermal:
            return "paired"
        return "visible" if has_visible else "thermal"
    needs = {
        "paired": (True, True),
        "windows": (True, True),
        "paper": (True, True),
        "visible": (True, False),
        "thermal": (False, True),
    }[pipeline]
    if (needs[0] and not has_visible) or (needs[1] and not has_thermal):
        wanted = " and ".join(
            n for n, need in zip(("visible", "thermal"), needs, strict=True) if need
        )
        raise ValueError(f"--pipeline {pipeline} needs the {wanted} image(s)")
    return pipeline


def _run_pipeline(pipeline: str, detector, paired, vis, th):
    """(detections, the grey frame to draw them on) of one image or pair."""
    from firebot.detection.detector import prepare_frame

    if pipeline in ("paired", "windows"):
        method = "windows" if pipeline == "windows" else "single-shot"
        return paired.detect(vis, th, method=method), prepare_frame(visible=vis)
    if pipeline == "paper":
        frame = prepare_frame(vis, th)
        return detector.detect_frame(frame), frame
    if pipeline == "visible":
        return paired.detect(visible=vis), prepare_frame(visible=vis)
    return paired.detect(thermal=th), prepare_frame(thermal=th)  # the thermal model if shipped


def run_detect(args: argparse.Namespace) -> int:
    from firebot._io import prepare_out_dir
    from firebot.detection.detector import DetectConfig, Detector, draw_detections
    from firebot.detection.paired import (
        PairedConfig,
        PairedDetector,
        pair_single_shot,
        thermal_alone_detector,
        visible_alone_detector,
    )
    from firebot.imageio import load_image, save_png

    single = args.visible is not None or args.thermal is not None
    batch = args.visible_dir is not None or args.thermal_dir is not None
    if single == batch:
        raise ValueError(
            "give --visible and/or --thermal (one image) or --visible-dir and/or --thermal-dir "
            "(folders), not both and not neither"
        )
    config = DetectConfig(
        min_face=args.min_face, score_threshold=args.threshold, refine_boxes=not args.no_refine
    )
    detector = Detector.load(args.weights, config)  # loaded once for every image
    paired_overrides = {"min_face": args.min_face}
    if args.weights is not None:  # the visible-alone threshold was chosen for the shipped model
        paired_overrides["visible_alone_threshold"] = None
    if args.threshold is not None:
        paired_overrides["score_threshold"] = args.threshold
        paired_overrides["single_threshold"] = args.threshold
        paired_overrides["single_shot_threshold"] = args.threshold
    thermal = thermal_alone_detector(config) if args.weights is None else None
    single_shot = pair_single_shot() if args.weights is None else None
    visible = visible_alone_detector() if args.weights is None else None
    paired = PairedDetector(
        detector, PairedConfig(**paired_overrides), thermal, single_shot, visible
    )
    if single:
        pipeline = resolve_pipeline(
            args.pipeline, args.visible is not None, args.thermal is not None
        )
        out = prepare_out_dir(args.out)
        vis = load_image(args.visible) if args.visible and pipeline != "thermal" else None
        th = load_image(args.thermal) if args.thermal and pipeline != "visible" else None
        dets, frame = _run_pipeline(pipeline, detector, paired, vis, th)
        _write_detections(out / "detections.json", dets)
        save_png(out / "overlay.png", draw_detections(frame, dets))
        print(
            f"{len(dets)} face(s) ({pipeline}) -> {out / 'detections.json'}, {out / 'overlay.png'}"
        )
        return 0
    vis_files, th_files = _images_by_stem(args.visible_dir), _images_by_stem(args.thermal_dir)
    pipeline = resolve_pipeline(args.pipeline, bool(vis_files), bool(th_files))
    if pipeline == "visible":
        th_files = {}
    elif pipeline == "thermal":
        vis_files = {}
    if vis_files and th_files:
        stems = sorted(set(vis_files) & set(th_files))
        unmatched = sorted(set(vis_files) ^ set(th_files))
        if unmatched:
            raise ValueError(
                f"{len(unmatched)} image(s) have no partner of the same file stem in the other "
                f"folder, e.g. {unmatched[:3]}"
            )
    else:
        stems = sorted(vis_files or th_files)
    if not stems:
        raise ValueError("no images (.png/.jpg/...) found in the given folder(s)")
    out = prepare_out_dir(args.out)
    total = 0
    for stem in stems:
        vis = load_image(vis_files[stem]) if stem in vis_files else None
        th = load_image(th_files[stem]) if stem in th_files else None
        dets, _frame = _run_pipeline(pipeline, detector, paired, vis, th)
        _write_detections(out / f"{stem}.json", dets)
        total += len(dets)
    print(f"{len(stems)} image(s) ({pipeline}), {total} face(s) -> {out}")
    return 0
