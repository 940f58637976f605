"""Throughput of the Kalman fusion and the streaming filter, as ratios to plain averaging.

    .venv/bin/python benchmarks/bench_fusion.py [--frames 1000] [--repeats 30]

Frames are 640×480 grey uint8 (a thermal camera's and a grey visible camera's native format;
``--rgb`` makes the visible frame RGB). Every timing is the median over ``--repeats`` calls
after one warm-up call, in one process, so the ratio to ``average_fuse`` measured in the same run
is what to compare across machines. The streaming filter's memory is checked over ``--frames``
frames via the process's peak resident set size (``resource.getrusage``).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from firebot.fusion.baselines import average_fuse
from firebot.fusion.kalman import (
    KalmanFusionConfig,
    KalmanFusionStream,
    KalmanStreamConfig,
    kalman_fuse,
)

ROWS, COLS = 480, 640


def _frames(rng: np.random.Generator, n: int, rgb: bool):
    """n distinct frame pairs: a moving bright blob on a textured background plus noise."""
    yy, xx = np.mgrid[0:ROWS, 0:COLS]
    base = 80 + 60 * np.sin(xx / 23.0) * np.cos(yy / 31.0)
    out = []
    for k in range(n):
        blob = 120 * np.exp(-((xx - 40 - 5 * k % COLS) ** 2 + (yy - 240) ** 2) / 800.0)
        v = np.clip(base + rng.normal(0, 3, base.shape), 0, 255).astype(np.uint8)
        t = np.clip(0.5 * base + blob + rng.normal(0, 3, base.shape), 0, 255).astype(np.uint8)
        if rgb:
            v = np.repeat(v[:, :, None], 3, axis=2)
        out.append((v, t))
    return out


def _median_seconds(fn, pairs, repeats: int) -> float:
    fn(*pairs[0])  # warm-up
    times = []
    for i in range(repeats):
        v, t = pairs[i % len(pairs)]
        t0 = time.perf_counter()
        fn(v, t)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000, help="frames for the memory check")
    parser.add_argument("--repeats", type=int, default=30, help="timed calls per measurement")
    parser.add_argument("--rgb", action="store_true", help="visible frames as RGB")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    pairs = _frames(rng, 8, args.rgb)
    mpix = ROWS * COLS / 1e6

    global_all_rows = KalmanFusionConfig(noise_model="global", noise_row_step=1)
    global_fast = KalmanFusionConfig(noise_model="global")  # noise estimate on 1/4 of the rows
    rows = []
    t_avg = _median_seconds(average_fuse, pairs, args.repeats)
    rows.append(("average_fuse (baseline)", t_avg))
    rows.append(("kalman_fuse, global R (paper), default", _median_seconds(
        lambda v, t: kalman_fuse(v, t, global_fast), pairs, args.repeats)))  # fmt: skip
    rows.append(("kalman_fuse, global R, noise on all rows", _median_seconds(
        lambda v, t: kalman_fuse(v, t, global_all_rows), pairs, args.repeats)))  # fmt: skip
    rows.append(("kalman_fuse, activity R (default)", _median_seconds(
        kalman_fuse, pairs, max(5, args.repeats // 5))))  # fmt: skip
    stream_global = KalmanFusionStream(KalmanStreamConfig(fusion=global_fast))
    rows.append(("KalmanFusionStream.update, global R", _median_seconds(
        stream_global.update, pairs, args.repeats)))  # fmt: skip
    stream_activity = KalmanFusionStream()  # activity weights on a half-resolution grid
    rows.append(("KalmanFusionStream.update, activity R", _median_seconds(
        stream_activity.update, pairs, max(5, args.repeats // 5))))  # fmt: skip

    print(f"{ROWS}×{COLS} frames ({'RGB' if args.rgb else 'grey'} visible), median of "
          f"{args.repeats} calls")  # fmt: skip
    print(f"{'what':44s} {'ms':>8s} {'Mpix/s':>8s} {'fps':>8s} {'time / average':>15s}")
    for name, seconds in rows:
        print(f"{name:44s} {1e3 * seconds:8.2f} {mpix / seconds:8.1f} {1 / seconds:8.1f} "
              f"{seconds / t_avg:15.1f}")  # fmt: skip

    # Memory over a long stream: peak RSS after the first 10 % of frames vs after all.
    for label, stream in (
        ("global R", KalmanFusionStream(KalmanStreamConfig(fusion=global_fast))),
        ("activity R", KalmanFusionStream()),
    ):
        early = None
        t0 = time.perf_counter()
        for k in range(args.frames):
            v, t = pairs[k % len(pairs)]
            stream.update(v, t)
            if k == args.frames // 10:
                early = _peak_rss_mib()
        elapsed = time.perf_counter() - t0
        late = _peak_rss_mib()
        print(f"stream ({label}) memory: peak RSS {early:.1f} MiB after {args.frames // 10 + 1} "
              f"frames, {late:.1f} MiB after {args.frames} (growth {late - early:+.1f} MiB); "
              f"{args.frames / elapsed:.1f} fps over the run")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
