"""``firebot detector evaluate`` and ``firebot detector noise``: the detector's measured results.

``evaluate --out DIR`` scores every method (our CNN, OpenCV's Haar cascade, scikit-image's LBP
cascade) on (a) the dlib photos, (b) the held-out thermal scenes, (c) the composite scenes, and
(c) with 30 % salt-and-pepper noise, without and with a 3×3 median pre-filter. It writes
``evaluation.csv`` / ``.json``, ``pr_curves.png``, ``report.html`` and ``config.json``.

``noise --out DIR`` runs the paper's noise experiment (see ``evaluation.noise``) and writes
``noise.csv`` (one row per density and filter), ``noise_windows.csv``, ``noise_ap.csv``,
``noise.json``, ``noise.png``, ``report.html`` and ``config.json``.

Both cache each (dataset, method) result under ``DIR/cache/`` keyed by the run's settings, so
an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from firebot._io import prepare_out_dir, save_figure, save_npz, write_csv, write_json
from firebot.cli_options import add_out, add_seed

METHODS = ("cnn", "cnn_windows", "paper_cnn", "haar_cascade", "haar_cascade_n1", "lbp_cascade")
"""``cnn_windows`` is the default detector without its box refiner (the raw windows)."""
EVAL_DATASETS = (
    "a_dlib",
    "b_thermal",
    "c_composite",
    "c_composite_sp30",
    "c_composite_sp30_median",
)
DATASET_HELP = {
    "a_dlib": "(a) faces_boxes_dlib photos (visible)",
    "b_thermal": "(b) thermal_faces_boxes, held-out participants 5, 6 and group shots (×4 upscaled)",
    "c_composite": "(c) composites: validation faces pasted into held-out VIFB/TNO pairs",
    "c_composite_sp30": "(c) with 30 % salt-and-pepper noise on both images",
    "c_composite_sp30_median": "(c) with 30 % noise, 3×3 median pre-filter for every method",
}


PROTOCOL_HTML = """<ul>
<li>AP: PASCAL VOC all-points, IoU &ge; 0.5, detections of all images pooled and ranked by score,
greedy matching (each face matched once); tied scores are one threshold. AP@0.3 is given as a check
that does not depend on box conventions.</li>
<li>Precision and recall: at each method's own operating threshold (CNN: the model's threshold;
LBP: 4 neighbours; Haar: all boxes OpenCV returns). AP also ranks the CNN's windows down to the
sweep threshold and LBP groups down to 1 neighbour.</li>
<li>Inputs: the CNN gets visible and thermal (Kalman-fused) when the scene has both; the cascades
the visible image (grey), or the thermal one for (b).</li>
<li>(b) frames are upscaled &times;4 (bicubic) for every method; one 0-px annotation (group1_7)
is set aside (listed in evaluation.json).</li>
<li>(c) ground truth is the central 85 % of each pasted 128&times;128 Tufts crop.</li>
</ul>"""


def register_detector_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``evaluate`` and ``noise`` under ``firebot detector``."""
    ev = sub.add_parser("evaluate", help="precision, recall, AP@0.5 vs Haar and LBP cascades")
    _common(ev)
    ev.add_argument(
        "--n-composites", type=int, default=60, help="composite scenes for (c) (default 60)"
    )
    ev.add_argument(
        "--thermal-every",
        type=int,
        default=1,
        help="use every k-th held-out thermal scene for (b) (default 1 = all)",
    )
    ev.add_argument(
        "--paper-thermal-every",
        type=int,
        default=16,
        help="the paper network (slow: no shared computation across its stride) sees every "
        "k-th scene of the (b) set only (default 16)",
    )
    ev.add_argument(
        "--paper-composite-every",
        type=int,
        default=4,
        help="and every k-th composite scene of the (c) sets (default 4)",
    )
    ev.add_argument(
        "--methods",
        default=",".join(METHODS),
        help="comma-separated subset of "
        + ", ".join(METHODS)
        + " (paper_cnn is skipped when its weights are not shipped)",
    )
    ev.set_defaults(func=run_evaluate)

    no = sub.add_parser("noise", help="the paper's salt-and-pepper experiment, 0–50 %%")
    _common(no)
    no.add_argument(
        "--n-composites",
        type=int,
        default=30,
        help="composite scenes for the AP curve (default 30)",
    )
    no.add_argument(
        "--n-negatives",
        type=int,
        default=None,
        help="non-face validation windows (default: as many as faces)",
    )
    no.add_argument(
        "--no-baselines", action="store_true", help="skip the Haar cascade reference curve"
    )
    no.add_argument(
        "--densities",
        default=None,
        help="comma-separated densities (default: the paper's 0, 0.05, ..., 0.5)",
    )
    no.set_defaults(func=run_noise)


def _common(parser: argparse.ArgumentParser) -> None:
    add_out(parser)
    add_seed(parser, "seeds composites and noise")
    parser.add_argument(
        "--data",
        default=None,
        help="shared data folder (default ../shared/data or $FIREBOT_SHARED_DATA)",
    )
    parser.add_argument(
        "--weights", default=None, help="detector weights (default: the shipped model)"
    )
    parser.add_argument(
        "--sweep-threshold",
        type=float,
        default=0.05,
        help="CNN score down to which the PR curve is traced (0.05)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


# ----------------------------------------------------------------------------- shared


def _config_key(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:12]


def _file_digest(path: Path | None) -> str | None:
    if path is None or not Path(path).is_file():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


PREDICTION_CODE = (
    "firebot.detection.evaluation.cascades",
    "firebot.detection.refine",
    "firebot.detection.boxes",
    "firebot.detection.cnn",
    "firebot.detection.training.data",
    "firebot.detection.detector",
    "firebot.detection.evaluation.methods",
    "firebot.fusion.kalman",
    "firebot.imageio",
    "firebot.detection.windows",
)
"""The modules whose code a method's predictions depend on: an edit invalidates the cache."""


def _code_digest() -> str:
    import importlib.util

    digest = hashlib.sha256()
    for name in PREDICTION_CODE:
        digest.update(Path(importlib.util.find_spec(name).origin).read_bytes())
    return digest.hexdigest()[:16]


def method_fingerprint(method) -> dict:
    """What a method's predictions depend on: its settings or weights, and the code."""
    from firebot.detection.evaluation.methods import CNNMethod

    if isinstance(method, CNNMethod):
        card = method.detector.card
        refiner = method.detector.box_refiner
        return {
            "weights_sha256": getattr(card, "weights_sha256", None),
            "box_refiner": None if refiner is None else _module_digest(refiner),
            "detect_config": dataclasses.asdict(method.detector.config),
            "sweep_threshold": method.sweep_threshold,
            "code": _code_digest(),
        }
    return {"config": dataclasses.asdict(method.detector.config), "code": _code_digest()}


def _module_digest(module) -> str:
    """sha256 (16 hex digits) of a network's parameters, in state-dict order."""
    digest = hashlib.sha256()
    for name, tensor in module.state_dict().items():
        digest.update(name.encode())
        digest.update(tensor.detach().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


class PredictionCache:
    """Per-scene predictions of one (dataset, method) in ``DIR/cache/<key>.npz``.

    Saved every ``save_every`` new scenes (atomically), so an interrupted run resumes there;
    scenes are keyed by name, so a run on a subset (``--thermal-every``) reuses them too.
    """

    def __init__(self, cache_dir: Path, dataset_key: str, method, save_every: int = 20):
        fingerprint = _config_key({"dataset": dataset_key, "method": method_fingerprint(method)})
        self.path = Path(cache_dir) / f"{dataset_key}__{method.name}__{fingerprint}.npz"
        self.method = method
        self.save_every = save_every
        self.done: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}
        if self.path.is_file():
            with np.load(self.path) as data:
                splits = np.cumsum(data["counts"])[:-1]
                boxes = np.split(data["boxes"].reshape(-1, 4), splits)
                scores = np.split(data["scores"], splits)
                for name, b, sc, sec in zip(
                    data["names"], boxes, scores, data["seconds"], strict=True
                ):
                    self.done[str(name)] = (b, sc, float(sec))

    def save(self) -> None:
        names = list(self.done)
        values = [self.done[n] for n in names]
        save_npz(
            self.path,
            names=np.array(names),
            counts=np.array([len(v[1]) for v in values], dtype=np.int64),
            boxes=np.concatenate([v[0] for v in values]) if values else np.zeros((0, 4)),
            scores=np.concatenate([v[1] for v in values]) if values else np.zeros(0),
            seconds=np.array([v[2] for v in values]),
        )

    def run(self, scenes, progress: bool = False, desc: str = ""):
        """(per-scene (boxes, scores), mean seconds per scene), computing only what is missing."""
        import time

        from tqdm import tqdm

        names = [s.name for s in scenes]
        if len(set(names)) != len(names):
            raise ValueError("scene names must be unique to cache predictions")
        fresh = 0
        todo = [s for s in scenes if s.name not in self.done]
        for scene in tqdm(todo, desc=desc, disable=not progress, leave=False):
            start = time.perf_counter()
            boxes, scores = self.method(scene)
            self.done[scene.name] = (
                np.asarray(boxes, np.float64).reshape(-1, 4),
                np.asarray(scores, np.float64).reshape(-1),
                time.perf_counter() - start,
            )
            fresh += 1
            if fresh % self.save_every == 0:
                self.save()
        if fresh:
            self.save()
        predictions = [self.done[n][:2] for n in names]
        seconds = float(np.mean([self.done[n][2] for n in names])) if names else float("nan")
        return predictions, seconds


def _build_methods(names: list[str], weights, sweep_threshold: float) -> list:
    from firebot.detection.evaluation.cascades import HaarCascadeConfig
    from firebot.detection.evaluation.methods import haar_method, lbp_method, load_cnn_method

    methods = []
    for name in names:
        if name == "cnn":
            methods.append(load_cnn_method(weights, sweep_threshold, "cnn"))
        elif name == "cnn_windows":
            method = load_cnn_method(weights, sweep_threshold, "cnn_windows")
            method.detector.config.refine_boxes = False
            methods.append(method)
        elif name == "paper_cnn":
            from firebot.detection.detector import PAPER_WEIGHTS

            if not PAPER_WEIGHTS.is_file():
                print(f"firebot: paper_cnn skipped: {PAPER_WEIGHTS} not found", file=sys.stderr)
                continue
            methods.append(load_cnn_method(PAPER_WEIGHTS, sweep_threshold, "paper_cnn"))
        elif name == "haar_cascade":
            methods.append(haar_method())
        elif name == "haar_cascade_n1":
            methods.append(haar_method(HaarCascadeConfig(min_neighbors=1), "haar_cascade_n1"))
        elif name == "lbp_cascade":
            methods.append(lbp_method())
        else:
            raise ValueError(f"unknown method {name!r}; choose from {', '.join(METHODS)}")
    return methods


def _weights_path(name: str, weights) -> Path | None:
    from firebot.detection.detector import DEFAULT_WEIGHTS, PAPER_WEIGHTS

    if name in ("cnn", "cnn_windows"):
        return Path(weights) if weights else DEFAULT_WEIGHTS
    if name == "paper_cnn":
        return PAPER_WEIGHTS
    return None


def _composites(args, n_scenes: int):
    from firebot.detection.evaluation.composites import (
        CompositeConfig,
        load_face_pairs,
        load_scene_pairs,
        make_composite_scenes,
    )

    config = CompositeConfig(n_scenes=n_scenes)
    scenes = make_composite_scenes(
        load_face_pairs(args.data), load_scene_pairs(root=args.data), config, seed=args.seed
    )
    return scenes, config


# ----------------------------------------------------------------------------- evaluate


def load_evaluation_datasets(args) -> dict[str, list]:
    """The five evaluated image sets, by name (see ``DATASET_HELP``)."""
    from firebot.detection.evaluation.datasets import load_dlib_scenes, load_thermal_scenes
    from firebot.detection.evaluation.noise import degrade_scenes

    for option in ("thermal_every", "paper_thermal_every", "paper_composite_every"):
        if getattr(args, option) < 1:
            raise ValueError(
                f"--{option.replace('_', '-')} must be >= 1, got {getattr(args, option)}"
            )
    composites, _ = _composites(args, args.n_composites)
    thermal = load_thermal_scenes(args.data, every=args.thermal_every)
    return {
        "a_dlib": load_dlib_scenes(args.data),
        "b_thermal": thermal,
        "c_composite": composites,
        "c_composite_sp30": degrade_scenes(composites, 0.30, args.seed),
        "c_composite_sp30_median": degrade_scenes(composites, 0.30, args.seed, median_size=3),
    }


def run_evaluate(args: argparse.Namespace) -> int:
    from firebot.detection.evaluation.composites import CompositeConfig
    from firebot.detection.evaluation.methods import score_predictions

    out = prepare_out_dir(args.out)
    if args.n_composites < 1:
        raise ValueError(f"--n-composites must be >= 1, got {args.n_composites}")
    names = [m.strip() for m in args.methods.split(",") if m.strip()]
    methods = _build_methods(names, args.weights, args.sweep_threshold)
    datasets = load_evaluation_datasets(args)
    config = {
        "command": "firebot detector evaluate",
        "seed": args.seed,
        "n_composites": args.n_composites,
        "thermal_every": args.thermal_every,
        "paper_thermal_every": args.paper_thermal_every,
        "paper_composite_every": args.paper_composite_every,
        "thermal_upscale": 4,
        "sweep_threshold": args.sweep_threshold,
        "composite": dataclasses.asdict(CompositeConfig(n_scenes=args.n_composites)),
        "methods": {
            m.name: {
                "operating_threshold": m.operating_threshold,
                "weights_sha256": _file_digest(_weights_path(m.name, args.weights)),
            }
            for m in methods
        },
    }
    write_json(out / "config.json", config)
    cache = out / "cache"
    progress = not args.no_progress and sys.stderr.isatty()
    results = []
    composite_key = _config_key({"seed": args.seed, "composite": config["composite"]})
    for dataset, scenes in datasets.items():
        dataset_key = {"a_dlib": "a_dlib", "b_thermal": "b_thermal_x4"}.get(
            dataset, f"{dataset}_{composite_key}"
        )
        for method in methods:
            subset = scenes
            if method.name == "paper_cnn":
                every = args.paper_thermal_every if dataset == "b_thermal" else 1
                every = args.paper_composite_every if dataset.startswith("c_") else every
                subset = scenes[::every]
            predictions, seconds = PredictionCache(cache, dataset_key, method).run(
                subset, progress, f"{dataset}/{method.name}"
            )
            result = score_predictions(
                predictions, subset, dataset, method.name, method.operating_threshold, seconds
            )
            results.append(result)
            print(
                f"{dataset:>24s} {method.name:>13s}  AP@0.5 {result.metrics.ap:.3f}  "
                f"P {result.metrics.precision:.3f}  R {result.metrics.recall:.3f}",
                file=sys.stderr,
            )
    write_evaluation_outputs(out, results, datasets, config)
    return 0


def write_evaluation_outputs(out: Path, results, datasets, config) -> None:
    rows = [r.row() for r in results]
    header = list(rows[0].keys())
    write_csv(out / "evaluation.csv", header, [[r[h] for h in header] for r in rows])
    dropped = [
        {"scene": s.name, "boxes": s.meta["degenerate_boxes"]}
        for s in datasets.get("b_thermal", [])
        if s.meta.get("degenerate_boxes")
    ]
    write_json(
        out / "evaluation.json",
        {
            "rows": rows,
            "datasets": {
                name: {
                    "description": DATASET_HELP[name],
                    "n_images": len(scenes),
                    "n_faces": int(sum(len(s.boxes) for s in scenes)),
                }
                for name, scenes in datasets.items()
            },
            "dropped_degenerate_boxes": dropped,
            "pr_curves": {
                f"{r.dataset}/{r.method}": {
                    "recall": r.metrics.recall_curve.round(5).tolist(),
                    "precision": r.metrics.precision_curve.round(5).tolist(),
                }
                for r in results
            },
            "config": config,
        },
    )
    save_figure(plot_pr_curves(results), out / "pr_curves.png")
    _write_evaluation_report(out, rows, datasets)


def plot_pr_curves(results):
    """One panel per dataset, a precision-recall curve per method (AP in the legend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    datasets = list(dict.fromkeys(r.dataset for r in results))
    ncols = min(3, len(datasets))
    nrows = -(-len(datasets) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 3.3 * nrows), squeeze=False)
    for ax in axes.flat[len(datasets) :]:
        ax.axis("off")
    for ax, dataset in zip(axes.flat, datasets, strict=False):
        for r in (r for r in results if r.dataset == dataset):
            rec, prec = r.metrics.recall_curve, r.metrics.precision_curve
            ax.step(
                np.r_[0, rec],
                np.r_[prec[:1] if len(prec) else [0], prec],
                where="post",
                label=f"{r.method} {r.metrics.ap:.2f}",
            )
        ax.set_title(dataset, fontsize=9)
        ax.set_xlabel("recall")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.legend(fontsize=7, loc="lower left", title="AP@0.5", title_fontsize=7)
    for row in axes:
        row[0].set_ylabel("precision")
    fig.tight_layout()
    return fig


def _write_evaluation_report(out: Path, rows, datasets) -> None:
    from firebot.report import html_table, image, write_report

    header = [
        "dataset",
        "method",
        "precision",
        "recall",
        "ap",
        "ap_iou_0.3",
        "n_ground_truth",
        "n_detections",
        "seconds_per_image",
    ]
    described = "".join(
        f"<li><b>{name}</b>: {DATASET_HELP[name]}, {len(scenes)} images, "
        f"{sum(len(s.boxes) for s in scenes)} faces</li>"
        for name, scenes in datasets.items()
    )
    write_report(
        out / "report.html",
        "Face detector evaluation",
        [
            ("Datasets", f"<ul>{described}</ul>"),
            (
                "Precision, recall, AP at IoU 0.5",
                html_table(header, [[r[h] for h in header] for r in rows]),
            ),
            ("Precision-recall curves", image("pr_curves.png", "precision-recall curves")),
            ("Protocol", PROTOCOL_HTML),
            ("Files", "<p>evaluation.csv, evaluation.json (with the curves), config.json</p>"),
        ],
    )


# ----------------------------------------------------------------------------- noise


def run_noise(args: argparse.Namespace) -> int:
    from firebot.detection.evaluation.methods import CNNMethod, haar_method
    from firebot.detection.evaluation.noise import (
        PAPER_DENSITIES,
        NoiseExperimentConfig,
        composite_ap_curve,
        window_accuracy_curve,
    )
    from firebot.detection.training.data import load_face_windows

    out = prepare_out_dir(args.out)
    from firebot.detection.detector import Detector

    detector = Detector.load(args.weights)
    densities = PAPER_DENSITIES
    if args.densities:
        try:
            densities = tuple(float(d) for d in args.densities.split(","))
        except ValueError:
            raise ValueError(
                f"--densities must be comma-separated numbers, got {args.densities!r}"
            ) from None
    exp = NoiseExperimentConfig(
        densities=densities,
        n_composites=args.n_composites,
        n_negative_windows=args.n_negatives,
        seed=args.seed,
        baselines=() if args.no_baselines else ("haar_cascade",),
    )
    config = {
        "command": "firebot detector noise",
        **dataclasses.asdict(exp),
        "sweep_threshold": args.sweep_threshold,
        "threshold": detector.threshold,
        "weights_sha256": _file_digest(_weights_path("cnn", args.weights)),
    }
    write_json(out / "config.json", config)
    progress = not args.no_progress and sys.stderr.isatty()

    windows, labels = load_face_windows(
        "val", args.data, n_negatives=exp.n_negative_windows, seed=exp.seed
    )
    window_rows = window_accuracy_curve(
        detector.classify_windows,
        windows,
        labels,
        detector.threshold,
        exp.densities,
        exp.median_size,
        exp.seed,
    )
    write_csv(
        out / "noise_windows.csv", list(window_rows[0]), [list(r.values()) for r in window_rows]
    )

    scenes, cconfig = _composites(args, exp.n_composites)
    methods = [CNNMethod(detector, args.sweep_threshold, "cnn")]
    if "haar_cascade" in exp.baselines:
        methods.append(haar_method())
    composite_key = _config_key({"seed": args.seed, "composite": dataclasses.asdict(cconfig)})

    def cached(method, degraded, label):
        cache = PredictionCache(out / "cache", f"noise_{label}_{composite_key}", method)
        return cache.run(degraded, progress, f"{label}/{method.name}")

    ap_rows = composite_ap_curve(
        methods, scenes, exp.densities, exp.median_size, exp.seed, progress, run=cached
    )
    write_csv(out / "noise_ap.csv", list(ap_rows[0]), [list(r.values()) for r in ap_rows])

    wide = noise_table(window_rows, ap_rows)
    write_csv(out / "noise.csv", list(wide[0]), [list(r.values()) for r in wide])
    write_json(
        out / "noise.json", {"table": wide, "windows": window_rows, "ap": ap_rows, "config": config}
    )
    save_figure(plot_noise(window_rows, ap_rows), out / "noise.png")
    from firebot.report import html_table, image, write_report

    write_report(
        out / "report.html",
        "Salt-and-pepper noise experiment",
        [
            (
                "Accuracy and AP@0.5 per density",
                html_table(list(wide[0]), [list(r.values()) for r in wide]),
            ),
            ("Plot", image("noise.png", "accuracy and AP vs noise density")),
            ("Files", "<p>noise.csv, noise_windows.csv, noise_ap.csv, noise.json, config.json</p>"),
        ],
    )
    for row in wide:
        print(", ".join(f"{k} {v}" for k, v in row.items()), file=sys.stderr)
    return 0


def noise_table(window_rows: list[dict], ap_rows: list[dict]) -> list[dict]:
    """One row per (density, median filter): window accuracy and each method's AP@0.5."""
    table = []
    for w in window_rows:
        row = {
            "density": w["density"],
            "median_filter": w["median_filter"],
            "window_accuracy": w["accuracy"],
        }
        for a in ap_rows:
            if a["density"] == w["density"] and a["median_filter"] == w["median_filter"]:
                row[f"ap_{a['method']}"] = a["ap"]
        table.append(row)
    return table


def plot_noise(window_rows: list[dict], ap_rows: list[dict]):
    """Left: window accuracy vs density; right: AP@0.5 on composites vs density."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.6))
    methods = list(dict.fromkeys(r["method"] for r in ap_rows))
    for median, style in ((False, "-o"), (True, "--s")):
        rows = [r for r in window_rows if r["median_filter"] == median]
        left.plot(
            [100 * r["density"] for r in rows],
            [r["accuracy"] for r in rows],
            style,
            color="C0",
            ms=3,
            label="3×3 median first" if median else "no filter",
        )
        for index, method in enumerate(methods):
            rows = [r for r in ap_rows if r["median_filter"] == median and r["method"] == method]
            right.plot(
                [100 * r["density"] for r in rows],
                [r["ap"] for r in rows],
                style,
                ms=3,
                color=f"C{index}",
                label=f"{method}{', 3×3 median' if median else ''}",
            )
    lowest = min(r["accuracy"] for r in window_rows)
    left.axhline(0.95, color="grey", lw=0.6, ls=":")
    left.set_ylim(max(0.0, min(lowest, 0.95) - 0.03), 1.005)
    right.set_ylim(0, 1.02)
    left.set_title("window accuracy (validation subjects)", fontsize=9)
    right.set_title("AP@0.5 on composite scenes (c)", fontsize=9)
    for ax in (left, right):
        ax.set_xlabel("salt-and-pepper density (%)")
        ax.legend(fontsize=7)
    left.set_ylabel("accuracy")
    right.set_ylabel("AP")
    fig.tight_layout()
    return fig
