"""The temporal filter on the TNO fire sequences: noise reduction, ghosting and scene cuts.

Two measurements, both against plain frame-by-frame ``kalman_fuse``:

1. **Real frames.** The frame-to-frame RMS change of the fused output on pixels that are static
   (the frame-by-frame fusion of the clean frames changes by < 2/255 there), and Immerkær's noise
   estimate of each output frame.
2. **Real frames + known sensor noise.** Gaussian noise of std ``noise_std`` (seeded) is added to
   both cameras, twice, independently. Half the mean square difference between the two fused
   outputs is the output's noise variance — for frame-by-frame fusion and for the stream; the
   ratio of the two noise stds is the noise reduction.
3. **Ghosting.** On *moving* pixels (the clean frame-by-frame fusion changes by > 0.1 from the
   previous frame) the RMS difference between the stream and the current frame's fusion: a
   filter that lags leaves a trail there.

The parts are also run back to back as one stream: each part boundary is a scene jump, which
the stream must detect and reset on.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firebot._io import write_csv, write_json
from firebot.config import to_dict
from firebot.fusion.kalman import (
    KalmanFusionStream,
    KalmanStreamConfig,
    kalman_fuse,
)
from firebot.imageio import load_image, save_png


def _frame_index(path: Path) -> int:
    digits = re.findall(r"(\d+)$", path.stem)
    if not digits:
        raise ValueError(f"frame file {path.name} has no trailing frame number")
    return int(digits[0])


def load_sequence(part_dir: str | Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """(visible, thermal) uint8 frames of one part, paired by the trailing frame number."""
    part = Path(part_dir)
    vis = {_frame_index(p): p for p in (part / "visible").glob("*.png")}
    the = {_frame_index(p): p for p in (part / "thermal").glob("*.png")}
    if not vis or not the:
        raise FileNotFoundError(f"{str(part)!r} needs visible/*.png and thermal/*.png frames")
    if set(vis) != set(the):
        raise ValueError(
            f"{part.name}: frame numbers differ between visible and thermal "
            f"(only visible: {sorted(set(vis) - set(the))[:5]}, "
            f"only thermal: {sorted(set(the) - set(vis))[:5]})"
        )
    return [(load_image(vis[k]), load_image(the[k])) for k in sorted(vis)]


@dataclass
class StreamEvalConfig:
    noise_std: float = 4.0 / 255.0
    """Std of the Gaussian sensor noise added to both cameras for measurement 2."""
    seed: int = 0
    """Seed of that noise."""
    static_threshold: float = 2.0 / 255.0
    """A pixel is static when the clean frame-by-frame fusion changes less than this."""
    moving_threshold: float = 0.1
    """A pixel is moving when the clean frame-by-frame fusion changes more than this."""


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x, dtype=np.float64)))) if x.size else float("nan")


def _noisy(img8: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    x = img8.astype(np.float32) / np.float32(255) + rng.normal(0, std, img8.shape).astype(
        np.float32
    )
    return np.clip(x, 0, 1, out=x)


def evaluate_sequence(
    frames: list[tuple[np.ndarray, np.ndarray]],
    stream_config: KalmanStreamConfig | None = None,
    config: StreamEvalConfig | None = None,
) -> dict:
    """Per-frame numbers for one part (see the module doc)."""
    cfg = config or StreamEvalConfig()
    rng = np.random.default_rng(cfg.seed)
    fusion_cfg = KalmanFusionStream(stream_config).fusion_config  # the stream's own noise model
    clean_stream = KalmanFusionStream(stream_config)
    noisy_streams = (KalmanFusionStream(stream_config), KalmanFusionStream(stream_config))
    per_frame = []
    prev_ref = prev_clean_stream = None
    for k, (v8, t8) in enumerate(frames):
        ref = kalman_fuse(v8, t8, fusion_cfg)  # clean, frame by frame
        out_clean = clean_stream.update(v8, t8)
        # Two independent noise draws: half the mean square difference of the two outputs is
        # the output's noise variance, whatever the fusion does with the weights.
        framewise, streamed = [], []
        for stream in noisy_streams:
            v, t = _noisy(v8, cfg.noise_std, rng), _noisy(t8, cfg.noise_std, rng)
            framewise.append(kalman_fuse(v, t, fusion_cfg))
            streamed.append(stream.update(v, t))
        row = {
            "frame": k,
            "noise_framewise": _rms(framewise[0] - framewise[1]) / np.sqrt(2),
            "noise_stream": _rms(streamed[0] - streamed[1]) / np.sqrt(2),
            "moving_fraction": clean_stream.last_moving_fraction,
            "scene_cut": clean_stream.last_scene_cut,
        }
        if prev_ref is not None:
            change = np.abs(ref - prev_ref)
            static = change < cfg.static_threshold
            moving = change > cfg.moving_threshold
            row["static_fraction"] = float(static.mean())
            row["flicker_framewise"] = _rms((ref - prev_ref)[static])
            row["flicker_stream"] = _rms((out_clean - prev_clean_stream)[static])
            row["moving_pixels"] = int(moving.sum())
            # Lag on moving pixels: a ghosting filter departs from the current frame there.
            row["lag_moving"] = _rms((out_clean - ref)[moving])
        per_frame.append(row)
        prev_ref = ref
        prev_clean_stream = out_clean.copy()
    return {"frames": per_frame}


def _mean(rows, key, skip_first: int = 0):
    vals = [r[key] for r in rows[skip_first:] if key in r and np.isfinite(r[key])]
    return float(np.mean(vals)) if vals else float("nan")


def summarise(rows: list[dict], warmup: int = 5) -> dict:
    """Means after ``warmup`` frames (the stream needs a few frames to average)."""
    fw, st = _mean(rows, "noise_framewise", warmup), _mean(rows, "noise_stream", warmup)
    return {
        "frames": len(rows),
        "noise_framewise": fw,
        "noise_stream": st,
        "noise_reduction_factor": fw / st if st > 0 else float("nan"),
        "lag_moving": _mean(rows, "lag_moving", warmup),
        "flicker_framewise": _mean(rows, "flicker_framewise", warmup),
        "flicker_stream": _mean(rows, "flicker_stream", warmup),
    }


def run_sequences(
    sequence_dir: str | Path,
    out: Path,
    stream_config: KalmanStreamConfig | None = None,
    config: StreamEvalConfig | None = None,
    write_frames: bool = False,
) -> dict:
    """Evaluate every ``part_*`` and the parts back to back; write CSV/JSON/PNG/HTML to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from firebot._io import save_figure
    from firebot.report import html_table, image, write_report

    cfg = config or StreamEvalConfig()
    seq = Path(sequence_dir)
    parts = sorted(p for p in seq.iterdir() if p.is_dir() and p.name.startswith("part_"))
    if not parts:
        raise FileNotFoundError(f"no part_* folders in {str(seq)!r}")
    frames_by_part = {p.name: load_sequence(p) for p in parts}
    summary, csv_rows = {}, []
    for name, frames in frames_by_part.items():
        rows = evaluate_sequence(frames, stream_config, cfg)["frames"]
        summary[name] = summarise(rows)
        csv_rows += [[name, r["frame"], r["noise_framewise"], r["noise_stream"],
                      r.get("flicker_framewise", ""), r.get("flicker_stream", ""),
                      r.get("lag_moving", ""), r["moving_fraction"], r["scene_cut"]]
                     for r in rows]  # fmt: skip
    # Back to back: every boundary between parts is a scene jump the stream must reset on.
    stream = KalmanFusionStream(stream_config)
    cuts, boundaries, k = [], [], 0
    for frames in frames_by_part.values():
        boundaries.append(k)
        for v, t in frames:
            stream.update(v, t)
            if stream.last_scene_cut:
                cuts.append(k)
            k += 1
    summary["scene_cuts"] = {"detected_at": cuts, "part_starts": boundaries[1:], "frames": k}
    if write_frames:
        stream.reset()
        for name, frames in frames_by_part.items():
            for i, (v, t) in enumerate(frames):
                save_png(out / "frames" / f"{name}_{i:03d}.png", stream.update(v, t))
    write_csv(out / "stream_frames.csv",
              ["part", "frame", "noise_framewise", "noise_stream", "flicker_framewise",
               "flicker_stream", "lag_moving", "moving_fraction", "scene_cut"],
              csv_rows)  # fmt: skip
    write_json(out / "stream_summary.json",
               {"summary": summary, "eval_config": to_dict(cfg),
                "stream_config": to_dict(stream_config or KalmanStreamConfig())})  # fmt: skip
    fig, axes = plt.subplots(1, len(parts), figsize=(4 * len(parts), 3), squeeze=False)
    for ax, name in zip(axes[0], frames_by_part, strict=True):
        rows = [r for r in csv_rows if r[0] == name]
        ax.plot([r[1] for r in rows], [255 * r[2] for r in rows], label="frame by frame")
        ax.plot([r[1] for r in rows], [255 * r[3] for r in rows], label="stream")
        ax.set_title(f"{name}: output noise (σ added {255 * cfg.noise_std:.0f}/255)", fontsize=8)
        ax.set_xlabel("frame")
        ax.set_ylabel("noise std of fused frame (grey levels)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "stream_noise.png")
    table = [[n, s["frames"], 255 * s["noise_framewise"], 255 * s["noise_stream"],
              s["noise_reduction_factor"], 255 * s["lag_moving"], 255 * s["flicker_framewise"],
              255 * s["flicker_stream"]] for n, s in summary.items() if n.startswith("part_")]  # fmt: skip
    header = ["part", "frames", "noise frame-by-frame", "noise stream", "noise reduction ×",
              "lag on moving pixels", "flicker frame-by-frame", "flicker stream"]  # fmt: skip
    write_report(
        out / "report.html",
        "Temporal Kalman fusion on the TNO fire sequences",
        [("Noise left (grey levels, 0–255)", html_table(header, table)),
         ("Per frame", image("stream_noise.png")),
         ("Scene cuts", f"<p>detected at frames {cuts}; parts start at {boundaries[1:]}</p>")],
    )  # fmt: skip
    return {"summary": summary, "table": table, "header": header}
