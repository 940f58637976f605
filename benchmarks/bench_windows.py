"""Sliding-window speed on a 640×480 frame, every figure against a baseline measured in this run.

1. The paper's network at the paper's stride (13 columns, 15 rows): crop-every-window reference
   vs the shared-convolution fast path (issue: ≥ 30× faster, equal scores).
2. A full pyramid detection (faces 40 px to the whole frame) with the default detector vs
   OpenCV's Haar cascade ``detectMultiScale`` on the same frame (issue: faster), and the peak
   memory of the process (issue: < 1 GB).

Usage: python benchmarks/bench_windows.py [--repeats N]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import numpy as np
import torch


def _frame() -> np.ndarray:
    """A real 640×480 grey frame: VIFB's labMan (fused) when ../shared/data exists, else the
    scikit-image astronaut resized."""
    import cv2

    from firebot.detection.training.data import default_data_root

    root = default_data_root()
    vis = root / "vifb" / "visible" / "labMan.jpg"
    if vis.exists():
        from firebot.fusion.kalman import kalman_fuse
        from firebot.imageio import load_image

        frame = kalman_fuse(load_image(vis), load_image(root / "vifb" / "infrared" / "labMan.jpg"))
        source = "VIFB labMan, Kalman-fused"
    else:
        from skimage import data

        frame = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
        source = "scikit-image astronaut"
    frame = cv2.resize(frame, (640, 480), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(frame, np.float32), source


def _frames():
    """Several real 640×480 frames: fused held-out VIFB scenes and the astronaut photo."""
    import cv2
    from skimage import data

    from firebot.detection.training.data import default_data_root

    root = default_data_root()
    out = []
    for scene in ("manCall", "snow", "labMan", "fight"):
        vis = root / "vifb" / "visible" / f"{scene}.jpg"
        if vis.exists():
            from firebot.fusion.kalman import kalman_fuse
            from firebot.imageio import load_image

            fused = kalman_fuse(load_image(vis), load_image(root / "vifb" / "infrared" / vis.name))
            out.append((f"VIFB {scene} (fused)", cv2.resize(fused, (640, 480))))
    grey = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
    out.append(("scikit-image astronaut", cv2.resize(grey, (640, 480))))
    return [(n, np.ascontiguousarray(f, np.float32)) for n, f in out]


def _time_interleaved(fns: dict, repeats: int) -> dict:
    """Median time of each callable, run in turn within every repeat, so that a change of
    the machine's load during the run affects all of them alike."""
    for fn in fns.values():
        fn()  # warm-up (thread pools, allocator, oneDNN primitives)
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(t) for name, t in times.items()}


def _time(fn, repeats: int) -> float:
    fn()  # warm-up (thread pools, allocator)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="CPU threads for torch (the detector too) and OpenCV (1: the machine is shared)",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    import cv2

    from firebot.detection import detector as detect
    from firebot.detection import windows
    from firebot.detection.cnn import load_model
    from firebot.detection.detector import PAPER_WEIGHTS, Detector
    from firebot.detection.windows import paper_fast_scores, reference_scores
    from firebot.imageio import to_uint8

    frame, source = _frame()
    detector = Detector.load()
    haar = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")
    cv2.setNumThreads(args.threads)
    print(
        f"threads: torch {torch.get_num_threads()} (detector torch_threads={args.threads}), "
        f"OpenCV cv2.getNumThreads() = {cv2.getNumThreads()}"
    )

    def plain(img):
        # The plain module calls with a full-level / crop second stage (the code before the
        # oneDNN and sparse paths): the same outputs, timed for comparison.
        fast = windows.USE_MKLDNN, detect.USE_SPARSE_SECOND_STAGE
        windows.USE_MKLDNN = detect.USE_SPARSE_SECOND_STAGE = False
        try:
            return detector.detect_frame(img, torch_threads=args.threads)
        finally:
            windows.USE_MKLDNN, detect.USE_SPARSE_SECOND_STAGE = fast

    print("full pyramid, faces 40 px to the whole frame (640×480 each):")
    print(
        f"  {'frame':30s} {'cascade CNN':>11s} {'plain paths':>11s} {'Haar min 40':>11s} "
        f"{'Haar default':>12s}  Haar(40)/CNN"
    )
    for name, img in _frames():
        grey8 = to_uint8(img)
        t = _time_interleaved(
            {
                "cnn": lambda img=img: detector.detect_frame(img, torch_threads=args.threads),
                "plain": lambda img=img: plain(img),
                "haar40": lambda g=grey8: haar.detectMultiScale(g, minSize=(40, 40)),
                "haar": lambda g=grey8: haar.detectMultiScale(g),
            },
            args.repeats,
        )
        print(
            f"  {name:30s} {t['cnn'] * 1000:8.0f} ms {t['plain'] * 1000:8.0f} ms "
            f"{t['haar40'] * 1000:8.0f} ms {t['haar'] * 1000:9.0f} ms  {t['haar40'] / t['cnn']:.2f}"
        )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory after the detector runs (max RSS of this process): {peak_mb:.0f} MB")

    paper, _ = load_model(PAPER_WEIGHTS)
    torch.set_num_threads(args.threads)
    print(f"paper net on {source}, 640×480, paper stride (13 columns, 15 rows):")
    t0 = time.perf_counter()
    ref, rows, cols = reference_scores(paper, frame)
    t_ref = time.perf_counter() - t0
    t_fast = _time(lambda: paper_fast_scores(paper, frame), args.repeats)
    fast, _, _ = paper_fast_scores(paper, frame)
    print(f"  {len(rows)}×{len(cols)} = {ref.size} windows")
    print(f"  reference (crop every window): {t_ref * 1000:8.1f} ms")
    print(f"  fast path (shared conv):       {t_fast * 1000:8.1f} ms")
    print(f"  speed-up: {t_ref / t_fast:.1f}×   max |Δ score| = {np.max(np.abs(fast - ref)):.2e}")
    paper_det = Detector(paper, config=detector.config)
    t_paper_det = _time(lambda: paper_det.detect_frame(frame), 1)
    print(
        f"  paper CNN through the full pyramid: {t_paper_det * 1000:.0f} ms "
        "(it upscales the frame 3.25× for 40 px faces)"
    )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory including the paper-net runs: {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
