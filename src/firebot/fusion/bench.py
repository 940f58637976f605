"""Fusion against the VIFB benchmark: load pairs, fuse, score, rank among VIFB's methods.

Pure functions over arrays and rows; ``fusion.cli`` writes the files.

VIFB's ``published_metrics.csv`` lists 26 method names. ``LP_SR`` carries exactly the same value
as ``MST_SR`` for every image and metric (VIFB's MST_SR *is* the Laplacian-pyramid + sparse
representation method), so it is a duplicate; ranks are among the other 25 — VIFB's 25
published methods. Rank 1 is best; a metric where lower is better (CE, RMSE) is ranked that way.
"""

from __future__ import annotations

import csv
import os
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firebot.fusion.metrics import LOWER_IS_BETTER

DUPLICATE_PUBLISHED = {"LP_SR": "MST_SR"}
"""Published rows that repeat another method's values exactly (left out of the ranking)."""



@dataclass
class VifbPair:
    name: str
    visible: Path
    infrared: Path


def vifb_pairs(vifb_dir: str | os.PathLike) -> list[VifbPair]:
    """The image pairs in a VIFB folder (``visible/<name>.jpg`` + ``infrared/<name>.jpg``)."""
    root = Path(vifb_dir)
    vis_dir, ir_dir = root / "visible", root / "infrared"
    if not vis_dir.is_dir() or not ir_dir.is_dir():
        raise FileNotFoundError(
            f"{str(root)!r} is not a VIFB folder: it needs visible/ and infrared/ sub-folders"
        )
    pairs = []
    for vis in sorted(vis_dir.iterdir()):
        if vis.suffix.lower() not in (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff"):
            continue
        matches = sorted(ir_dir.glob(vis.stem + ".*"))
        if not matches:
            raise FileNotFoundError(f"visible image {vis.name} has no infrared partner in {ir_dir}")
        pairs.append(VifbPair(vis.stem, vis, matches[0]))
    if not pairs:
        raise FileNotFoundError(f"no images in {str(vis_dir)!r}")
    return pairs


def load_published(csv_path: str | os.PathLike) -> dict[tuple[str, str, str], float]:
    """VIFB's published values: {(image, method, metric): value}."""
    path = Path(csv_path)
    if not path.is_file():
        raise FileNotFoundError(f"published metrics file {str(path)!r} does not exist")
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out[(row["image"], row["method"], row["metric"])] = float(row["value"])
    return out


def published_means(
    published: dict[tuple[str, str, str], float], images: list[str] | None = None
) -> dict[tuple[str, str], float]:
    """Mean over images of each (method, metric), duplicates left out."""
    acc: dict[tuple[str, str], list[float]] = defaultdict(list)
    for (image, method, metric), value in published.items():
        if method in DUPLICATE_PUBLISHED:
            continue
        if images is None or image in images:
            acc[(method, metric)].append(value)
    return {k: float(np.mean(v)) for k, v in acc.items()}


def means_of(rows: list[tuple[str, str, str, float]]) -> dict[tuple[str, str], float]:
    """Rows (image, method, metric, value) → mean per (method, metric)."""
    acc: dict[tuple[str, str], list[float]] = defaultdict(list)
    for _image, method, metric, value in rows:
        acc[(method, metric)].append(value)
    return {k: float(np.mean(v)) for k, v in acc.items()}


def rank_among(
    value: float, metric: str, published: dict[tuple[str, str], float]
) -> tuple[int, int]:
    """(rank, number of published methods) of ``value`` among the published means of ``metric``."""
    others = [v for (m, k), v in published.items() if k == metric]
    if metric in LOWER_IS_BETTER:
        better = sum(v < value for v in others)
    else:
        better = sum(v > value for v in others)
    return 1 + better, len(others)


def ranking_table(
    ours: dict[tuple[str, str], float],
    published: dict[tuple[str, str], float],
    methods: list[str],
    metrics: list[str],
) -> list[dict[str, object]]:
    """One row per (our method, metric): mean, rank among the published methods, and the best
    published method with its mean."""
    rows = []
    for method in methods:
        for metric in metrics:
            if (method, metric) not in ours:
                continue
            value = ours[(method, metric)]
            rank, n = rank_among(value, metric, published)
            pub = {m: v for (m, k), v in published.items() if k == metric}
            lower = metric in LOWER_IS_BETTER
            best = min(pub, key=pub.get) if lower else max(pub, key=pub.get)
            rows.append(
                {
                    "method": method,
                    "metric": metric,
                    "mean": value,
                    "rank": rank,
                    "of": n,
                    "best_published": best,
                    "best_published_mean": pub[best],
                }
            )
    return rows


def markdown_means(
    ours: dict[tuple[str, str], float],
    published: dict[tuple[str, str], float],
    methods: list[str],
    metrics: list[str],
    reference_methods: tuple[str, ...] = ("MSVD", "ADF", "GFF", "CNN", "MST_SR", "NSCT_SR"),
) -> str:
    """Markdown table: our methods with 'mean (rank)', then a few published methods for scale."""
    n = len({m for m, _ in published})
    head = "| method | " + " | ".join(metrics) + " |"
    sep = "|---|" + "---|" * len(metrics)
    lines = [head, sep]

    def row(values: dict, method: str, pool: dict) -> str:
        cells = []
        for metric in metrics:
            value = values.get((method, metric))
            cells.append(
                "" if value is None else f"{value:.4g} (#{rank_among(value, metric, pool)[0]})"
            )
        return " | ".join(cells)

    for method in methods:
        lines.append(f"| **{method}** (ours) | " + row(ours, method, published) + " |")
    for method in reference_methods:
        # a published method's rank is among the other published methods
        others = {k: v for k, v in published.items() if k[0] != method}
        lines.append(f"| {method} (VIFB) | " + row(published, method, others) + " |")
    lines.append("")
    lines.append(
        f"Means over the images; (#k) = rank among VIFB's {n} published methods (1 = best; CE and "
        "RMSE lower is better)."
    )
    return "\n".join(lines)
