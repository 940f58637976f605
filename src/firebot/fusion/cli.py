"""``firebot fuse`` (one pair) and ``firebot fusion bench|stream`` (VIFB benchmark, TNO video)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from firebot._io import prepare_out_dir, write_csv, write_json
from firebot.cli_options import add_out, add_resume
from firebot.config import to_dict
from firebot.fusion.methods import FUSION_METHODS, fuse
from firebot.imageio import load_image, resize_to, save_png, to_grey_float

BENCH_METRICS = ("EN", "MI", "Qabf", "SSIM", "SD", "SF", "AG", "EI", "CE", "PSNR", "RMSE")
RANK_METRICS = ("EN", "MI", "Qabf")


def _parse_methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in methods if m not in FUSION_METHODS]
    if unknown:
        raise ValueError(f"unknown fusion method(s) {unknown}; choose from {list(FUSION_METHODS)}")
    return methods


def _load_pair(visible_path, thermal_path, register: str):
    visible = load_image(visible_path)
    thermal = load_image(thermal_path)
    if visible.shape[:2] != thermal.shape[:2]:
        if register == "resize":
            thermal = resize_to(thermal, visible.shape[:2])
        else:
            raise ValueError(
                f"thermal image {str(thermal_path)!r} is {thermal.shape[0]}×{thermal.shape[1]} "
                f"(rows × columns) but visible image {str(visible_path)!r} is "
                f"{visible.shape[0]}×{visible.shape[1]}; register them first or pass "
                "--register resize to rescale thermal to the visible size"
            )
    return visible, thermal


# ---------------------------------------------------------------------------- fuse


def _cmd_fuse(args: argparse.Namespace) -> int:
    visible, thermal = _load_pair(args.visible, args.thermal, args.register)
    kw = {}
    if args.thermal_range is not None:
        kw["thermal_range"] = tuple(args.thermal_range)
    colour = visible.ndim == 3 and not args.grey
    if colour:
        from firebot.fusion.colour import fuse_colour

        fused = fuse_colour(visible, thermal, args.method, **kw)
    else:
        fused = fuse(visible, thermal, args.method, **kw)
    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise IsADirectoryError(f"--out {str(out)!r} is a folder; give a .png file name")
    save_png(out, fused)
    kind = "colour" if colour else "grey"
    print(f"wrote {out} ({fused.shape[0]}×{fused.shape[1]} {kind}, method {args.method})")
    return 0


# ---------------------------------------------------------------------------- bench


def _montage(pairs, out_dir: Path, methods: list[str], path: Path, max_rows: int = 4) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = pairs[:: max(1, len(pairs) // max_rows)][:max_rows]
    cols = ["visible", "infrared", *methods]
    fig, axes = plt.subplots(
        len(chosen), len(cols), figsize=(1.3 * len(cols), 1.05 * len(chosen)), squeeze=False
    )
    for r, pair in enumerate(chosen):
        tiles = [
            to_grey_float(load_image(pair.visible)),
            to_grey_float(load_image(pair.infrared)),
            *[
                to_grey_float(load_image(out_dir / "fused" / f"{pair.name}_{m}.png"))
                for m in methods
            ],
        ]
        for c, tile in enumerate(tiles):
            ax = axes[r, c]
            step = max(1, tile.shape[1] // 160)  # small tiles keep the PNG light
            ax.imshow(tile[::step, ::step], cmap="gray", vmin=0, vmax=1, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(cols[c], fontsize=6)
            if c == 0:
                ax.set_ylabel(pair.name, fontsize=6)
    fig.subplots_adjust(left=0.03, right=0.995, top=0.93, bottom=0.01, wspace=0.03, hspace=0.05)
    # Everything in the montage is grey: an 8-bit grey PNG is a third of matplotlib's RGBA.
    import io

    from PIL import Image

    from firebot._io import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    buf.seek(0)
    grey = io.BytesIO()
    Image.open(buf).convert("L").save(grey, format="PNG", optimize=True)
    return atomic_write_bytes(path, grey.getvalue())


def run_bench(
    vifb_dir: Path,
    out: Path,
    methods: list[str],
    images: list[str] | None = None,
    resume: bool = True,
    progress: bool = True,
) -> dict:
    """Fuse every pair with every method, score, rank; write all files into ``out``."""
    from tqdm import tqdm

    from firebot.fusion import bench as fb
    from firebot.fusion.metrics import MetricEvaluator
    from firebot.report import html_table, image, write_report

    out = prepare_out_dir(out)
    (out / "fused").mkdir(exist_ok=True)
    (out / "partial").mkdir(exist_ok=True)
    pairs = fb.vifb_pairs(vifb_dir)
    if images:
        wanted = set(images)
        missing = wanted - {p.name for p in pairs}
        if missing:
            raise ValueError(f"image(s) {sorted(missing)} not in {str(vifb_dir)!r}")
        pairs = [p for p in pairs if p.name in wanted]
    published_csv = Path(vifb_dir) / "published_metrics.csv"
    published = fb.published_means(fb.load_published(published_csv), [p.name for p in pairs])
    write_json(
        out / "config.json",
        {"vifb": str(vifb_dir), "methods": methods, "images": [p.name for p in pairs],
         "metrics": list(BENCH_METRICS), "fusion_defaults": _method_configs()},
    )  # fmt: skip
    rows: list[tuple[str, str, str, float]] = []
    seconds: dict[str, list[float]] = {m: [] for m in methods}
    bar = tqdm(pairs, desc="fusion bench", disable=not (progress and sys.stderr.isatty()))
    for pair in bar:
        partial = out / "partial" / f"{pair.name}.json"
        if resume and partial.exists():
            saved = json.loads(partial.read_text())
            if sorted(saved["methods"]) == sorted(methods):
                rows += [tuple(r) for r in saved["rows"]]
                for m, s in saved["seconds"].items():
                    seconds[m].append(s)
                continue
        visible, infrared = load_image(pair.visible), load_image(pair.infrared)
        evaluator = MetricEvaluator(visible, infrared)
        pair_rows, pair_seconds = [], {}
        for method in methods:
            t0 = time.perf_counter()
            fused = fuse(visible, infrared, method)
            pair_seconds[method] = time.perf_counter() - t0
            save_png(out / "fused" / f"{pair.name}_{method}.png", fused)
            for metric, value in evaluator.evaluate(fused, BENCH_METRICS).items():
                pair_rows.append((pair.name, method, metric, value))
        write_json(partial, {"methods": methods, "rows": pair_rows, "seconds": pair_seconds})
        rows += pair_rows
        for m, s in pair_seconds.items():
            seconds[m].append(s)
    write_csv(out / "metrics.csv", ["image", "method", "metric", "value"], rows)
    ours = fb.means_of(rows)
    table = fb.ranking_table(ours, published, methods, list(BENCH_METRICS))
    header = ["method", "metric", "mean", "rank", "of", "best_published", "best_published_mean"]
    write_csv(out / "means.csv", header, [[r[h] for h in header] for r in table])
    md = fb.markdown_means(ours, published, methods, list(RANK_METRICS) + ["SSIM", "SD", "SF"])
    (out / "means.md").write_text(md + "\n")
    timing = {m: float(np.mean(s)) for m, s in seconds.items() if s}
    write_json(out / "timing.json", {"mean_seconds_per_pair": timing})
    _montage(pairs, out, methods, out / "montage.png")
    rank_rows = [
        [m] + [f"{ours[(m, k)]:.4g} (#{fb.rank_among(ours[(m, k)], k, published)[0]})"
               for k in BENCH_METRICS]
        for m in methods
    ]  # fmt: skip
    write_report(
        out / "report.html",
        "Visible + thermal fusion on VIFB",
        [
            ("Means and ranks among VIFB's published methods",
             html_table(["method", *BENCH_METRICS], rank_rows)
             + "<p>(#k) = rank among VIFB's 25 published methods, 1 = best; CE and RMSE lower "
             "is better. PSNR, RMSE and SSIM reward plain averaging and are not used to rank.</p>"),
            ("Montage", image("montage.png", "visible, infrared and every method")),
            ("Files", "<ul><li><a href='metrics.csv'>metrics.csv</a></li>"
             "<li><a href='means.csv'>means.csv</a></li><li><a href='means.md'>means.md</a></li>"
             "<li><a href='timing.json'>timing.json</a></li><li>fused/</li></ul>"),
        ],
    )  # fmt: skip
    return {"means": ours, "table": table, "markdown": md}


def _method_configs() -> dict:
    from firebot.fusion.baselines import GFFConfig, KalmanPyramidConfig
    from firebot.fusion.kalman import KalmanFusionConfig

    return {
        "kalman": to_dict(KalmanFusionConfig()),
        "kalman_global": to_dict(KalmanFusionConfig(noise_model="global")),
        "kalman_pyramid": to_dict(KalmanPyramidConfig()),
        "gff": to_dict(GFFConfig()),
    }


def _cmd_bench(args: argparse.Namespace) -> int:
    from firebot.splits import default_data_root

    vifb = Path(args.vifb) if args.vifb else default_data_root() / "vifb"
    methods = _parse_methods(args.methods)
    images = [s for s in args.images.split(",") if s] if args.images else None
    result = run_bench(vifb, Path(args.out), methods, images, resume=args.resume)
    print(result["markdown"])
    print(f"wrote {args.out}/metrics.csv, means.csv, means.md, montage.png, report.html")
    return 0


# ---------------------------------------------------------------------------- stream


def _cmd_stream(args: argparse.Namespace) -> int:
    from firebot.fusion.stream_eval import run_sequences
    from firebot.splits import default_data_root

    seq = Path(args.sequence) if args.sequence else default_data_root() / "tno_fire_sequence"
    result = run_sequences(seq, prepare_out_dir(args.out), write_frames=args.frames)
    print(json.dumps(result["summary"], indent=2))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fuse",
        help="fuse one visible + thermal pair into a PNG",
        description="A colour visible image gives a colour PNG (its luminance fused with the "
        "thermal image, its chroma kept); --grey gives the grey fused image.",
    )
    p.add_argument("--visible", required=True, help="visible image file (RGB or grey)")
    p.add_argument("--thermal", required=True, help="thermal image file (8- or 16-bit)")
    p.add_argument("--method", default="kalman", choices=FUSION_METHODS, help="fusion method")
    add_out(p, "output PNG file")
    p.add_argument(
        "--register", default="none", choices=("none", "resize"),
        help="how to handle different sizes: none = error, resize = rescale thermal to visible",
    )  # fmt: skip
    p.add_argument(
        "--thermal-range", type=float, nargs=2, metavar=("LO", "HI"), default=None,
        help="fixed counts range for 16-bit thermal (default: the image's own min..max)",
    )  # fmt: skip
    p.add_argument(
        "--grey", action="store_true", help="write the grey fused image instead of colour"
    )
    p.set_defaults(func=_cmd_fuse)

    group = subparsers.add_parser("fusion", help="fusion benchmark (VIFB) and video (TNO)")
    sub = group.add_subparsers(dest="fusion_command", metavar="COMMAND", required=True)
    b = sub.add_parser("bench", help="fuse all VIFB pairs with every method, score and rank")
    b.add_argument("--vifb", default=None, help="VIFB folder (default: ../shared/data/vifb)")
    add_out(b)
    b.add_argument("--methods", default=",".join(FUSION_METHODS), help="comma-separated methods")
    b.add_argument("--images", default="", help="comma-separated subset of image names")
    add_resume(b, "the pairs already done", on_by_default=True)
    b.set_defaults(func=_cmd_bench)

    s = sub.add_parser("stream", help="temporal Kalman fusion of the TNO fire sequences")
    s.add_argument("--sequence", default=None, help="folder of part_*/{visible,thermal}/ frames")
    add_out(s)
    s.add_argument("--frames", action="store_true", help="also write every fused frame")
    s.set_defaults(func=_cmd_stream)
