"""Sliding-window speed on 640×480 frames, every figure against a baseline measured in this run.

0. Denormals (issue 11): the subnormal float32 weights of every shipped network (in the file
   and after ``load_model``), and the time of a detection with flushing off and on, with the
   shipped weights and with subnormals planted where the shipped weights are 0 (as the
   networks came out of training), so a regression shows.
1. Cluttered frames (issue 11): registered visible/thermal 640×480 composites (validation
   faces_rgbt pairs pasted at 30–120 px into every held-out VIFB / TNO background, as
   ``evaluation.composites`` makes them), clean and with 30 % salt-and-pepper on each camera:
   visible only, thermal only, ``Detector.detect_pair`` (both cameras), the single-shot pair
   model (``singleshot.PAIR_CENTRE_WEIGHTS``, "1-shot", when it ships) and OpenCV's Haar
   cascade on the visible frame (``evaluation.cascades`` settings: scaleFactor 1.1,
   minNeighbors 3, minSize 24). Without the shared data: the astronaut as both cameras.
2. A full pyramid detection (faces 40 px to the whole frame) with the default detector vs
   OpenCV's Haar cascade ``detectMultiScale`` on the same frame (issue: faster), and the peak
   memory of the process (issue: < 1 GB).
3. The paper's network at the paper's stride (13 columns, 15 rows): crop-every-window reference
   vs the shared-convolution fast path (issue: ≥ 30× faster, equal scores).

Methods are timed in turn within every repeat (wall clock, medians), so a change of the
machine's load affects them alike; the CPU time of the process is printed beside it.

Usage: python benchmarks/bench_windows.py [--repeats N] [--threads N] [--no-paper]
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


def _time_interleaved(fns: dict, repeats: int, cpu: dict | None = None) -> dict:
    """Median time of each callable, run in turn within every repeat, so that a change of
    the machine's load during the run affects all of them alike. ``cpu``, when given, gets
    the median process CPU time of each."""
    for fn in fns.values():
        fn()  # warm-up (thread pools, allocator, oneDNN primitives)
    times = {name: [] for name in fns}
    cpu_times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
            cpu_times[name].append(time.process_time() - c0)
    if cpu is not None:
        cpu.update({name: statistics.median(t) for name, t in cpu_times.items()})
    return {name: statistics.median(t) for name, t in times.items()}


def _clutter_pairs(rows: int = 480, cols: int = 640):
    """[(name, visible, thermal)] grey float32 640×480: one composite per held-out VIFB / TNO
    background (validation faces pasted at 30–120 px, seed 0), or the astronaut as both
    cameras without the shared data."""
    import cv2

    try:
        from firebot.detection.evaluation.composites import (
            CompositeConfig,
            ImagePair,
            heldout_scene_names,
            load_face_pairs,
            load_scene_pairs,
            make_composite_scenes,
        )

        backgrounds = load_scene_pairs(heldout_scene_names())
        faces = load_face_pairs()
    except (FileNotFoundError, OSError, ValueError) as error:
        print(f"  (no shared data: {error}; the astronaut stands in for both cameras)")
        from skimage import data

        grey = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255
        grey = np.ascontiguousarray(cv2.resize(grey, (cols, rows)), np.float32)
        return [("scikit-image astronaut", grey, grey.copy())]

    def fit(image):  # cover rows × cols, centre crop: both cameras alike, still registered
        k = max(rows / image.shape[0], cols / image.shape[1])
        out_r = max(rows, int(np.ceil(image.shape[0] * k)))
        out_c = max(cols, int(np.ceil(image.shape[1] * k)))
        interp = cv2.INTER_AREA if k < 1 else cv2.INTER_LINEAR
        big = cv2.resize(image, (out_c, out_r), interpolation=interp)
        top, left = (out_r - rows) // 2, (out_c - cols) // 2
        return np.ascontiguousarray(big[top : top + rows, left : left + cols], np.float32)

    fitted = [ImagePair(p.name, fit(p.visible), fit(p.thermal)) for p in backgrounds]
    config = CompositeConfig(
        n_scenes=len(fitted), faces_min=1, faces_max=3, paste_size_min=30, paste_size_max=120
    )
    scenes = make_composite_scenes(faces, fitted, config, seed=0)
    return [(s.meta["background"], s.visible, s.thermal) for s in scenes]


def _subnormal_report(detector, frame: np.ndarray, repeats: int) -> None:
    """Section 0: subnormal weights per network, detection time with flushing off and on."""
    from safetensors.torch import load

    from firebot.detection import cnn
    from firebot.detection import detector as detect
    from firebot.detection.detector import WEIGHTS_DIR, Detector

    print("subnormal float32 weights (0 < |w| < float32 tiny), shipped networks:")
    for path in sorted(WEIGHTS_DIR.glob("*.safetensors")):
        raw = load(path.read_bytes())
        model, _ = cnn.load_model(path)
        total = sum(v.numel() for v in raw.values())
        print(
            f"  {path.stem:10s} {total:7d} weights: {cnn.count_subnormal(raw):5d} in the file, "
            f"{cnn.count_subnormal(model)} after load_model"
        )
    # As trained: a subnormal of random sign wherever the shipped weight is 0 (weight decay
    # left 12 276 of the detector's and 842 of the proposal net's weights there).
    as_trained = Detector.load()
    rng = np.random.default_rng(0)
    with torch.no_grad():
        for net in (as_trained.model, as_trained.proposal):
            for p in net.parameters():
                zero = p == 0
                sign = torch.from_numpy(rng.choice([-1.0, 1.0], p.shape).astype(np.float32))
                p[zero] = (sign * cnn.FLOAT32_TINY / 4)[zero]
    planted = cnn.count_subnormal(as_trained.model) + cnn.count_subnormal(as_trained.proposal)
    flushing = detect.flush_denormals

    def without_flush(fn):
        def run():
            detect.flush_denormals = lambda: cnn.flush_denormals(False)
            try:
                return fn()
            finally:
                detect.flush_denormals = flushing

        return run

    supported = torch.set_flush_denormal(True)
    torch.set_flush_denormal(False)
    t = _time_interleaved(
        {
            "shipped_on": lambda: detector.detect_frame(frame),
            "shipped_off": without_flush(lambda: detector.detect_frame(frame)),
            "trained_on": lambda: as_trained.detect_frame(frame),
            "trained_off": without_flush(lambda: as_trained.detect_frame(frame)),
        },
        max(1, min(repeats, 3)),
    )
    print(
        f"detection of one 640×480 frame, flushing off → on "
        f"(torch.set_flush_denormal supported here: {supported}):"
    )
    print(
        f"  shipped weights (0 subnormal):        {t['shipped_off'] * 1000:7.0f} ms → "
        f"{t['shipped_on'] * 1000:5.0f} ms"
    )
    print(
        f"  as trained ({planted} subnormal):    {t['trained_off'] * 1000:7.0f} ms → "
        f"{t['trained_on'] * 1000:5.0f} ms"
    )


def _clutter_report(detector, haar, repeats: int, threads: int, single_shot=None) -> None:
    """Section 1: ms per 640×480 frame on cluttered pairs, clean and at 30 % noise. For each
    frame the clean and the noisy pair and all methods are timed in turn in every repeat.
    ``single_shot``: the single-shot pair model (``singleshot.SingleShotDetector``), timed as
    ``1-shot`` when it ships."""
    from firebot.detection.training.data import salt_and_pepper
    from firebot.imageio import to_uint8

    pairs = _clutter_pairs()
    families = sorted({name.split("/")[0] for name, _, _ in pairs})
    print(
        f"cluttered 640×480 pairs: {len(pairs)} ({', '.join(families)} backgrounds, one "
        f"composite each), {repeats} repeats, median ms per frame (CPU ms in brackets):"
    )
    rng = np.random.default_rng(7)
    noisy = [(salt_and_pepper(v, 0.3, rng), salt_and_pepper(t, 0.3, rng)) for _, v, t in pairs]
    methods = ("visible", "thermal", "pair", "haar") + (("1-shot",) if single_shot else ())
    for min_face in (None, 24.0):
        label = "default min_face (40 px)" if min_face is None else f"min_face={min_face:g}"
        opts = {"torch_threads": threads, "min_face": min_face}
        wall = {(d, k): [] for d in ("clean", "noisy") for k in methods}
        cpu_all = {key: [] for key in wall}
        for (_name, visible, thermal), noisy_pair in zip(pairs, noisy, strict=True):
            fns = {}
            for density, (v, th) in (("clean", (visible, thermal)), ("noisy", noisy_pair)):
                g = to_uint8(v)
                fns[density, "visible"] = lambda v=v, o=opts: detector.detect_frame(v, **o)
                fns[density, "thermal"] = lambda th=th, o=opts: detector.detect_frame(th, **o)
                fns[density, "pair"] = lambda v=v, th=th, o=opts: detector.detect_pair(v, th, **o)
                fns[density, "haar"] = lambda g=g: haar.detectMultiScale(
                    g, scaleFactor=1.1, minNeighbors=3, minSize=(24, 24)
                )
                if single_shot is not None:
                    fns[density, "1-shot"] = lambda v=v, th=th, o=opts: single_shot.detect(
                        visible=v, thermal=th, min_face=o["min_face"],
                        torch_threads=o["torch_threads"],
                    )  # fmt: skip
            cpu: dict = {}
            t = _time_interleaved(fns, repeats, cpu)
            for key in wall:
                wall[key].append(t[key])
                cpu_all[key].append(cpu[key])
        print(f"  CNN {label}; Haar minSize 24")
        extra = f" {'1-shot pair':>13s}" if single_shot else ""
        extra_ratio = "  Haar/1-shot  noisy/clean 1-shot" if single_shot else ""
        print(
            f"    {'frames':14s} {'visible':>13s} {'thermal':>13s} {'pair':>13s} "
            f"{'Haar visible':>13s}{extra}  Haar/pair  noisy/clean pair{extra_ratio}"
        )
        for name, rows in [("all", range(len(pairs)))] + [
            (f, [i for i, (n, _, _) in enumerate(pairs) if n.startswith(f)]) for f in families
        ] * (len(families) > 1):
            for density in ("clean", "noisy"):
                cells = []
                for k in methods:
                    w = statistics.median([wall[density, k][i] for i in rows]) * 1000
                    c = statistics.median([cpu_all[density, k][i] for i in rows]) * 1000
                    cells.append(f"{w:5.0f} ({c:4.0f})")
                total = {k: sum(wall[density, k][i] for i in rows) for k in methods}
                clean_pair = sum(wall["clean", "pair"][i] for i in rows)
                title = f"{name} ({len(rows)}) " + ("clean" if density == "clean" else "30 %")
                shot = ""
                if single_shot:
                    clean_shot = sum(wall["clean", "1-shot"][i] for i in rows)
                    shot = (
                        f"     {total['haar'] / total['1-shot']:6.2f}×"
                        f"          {total['1-shot'] / clean_shot:6.2f}×"
                    )
                print(
                    f"    {title:14s} {' '.join(cells)}  {total['haar'] / total['pair']:6.2f}×"
                    f"   {total['pair'] / clean_pair:6.2f}×{shot}"
                )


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
        "--no-paper", action="store_true", help="skip the paper network's sections (~15 s)"
    )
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

    _subnormal_report(detector, frame, args.repeats)
    from firebot.detection.singleshot import PAIR_CENTRE_WEIGHTS, SingleShotDetector

    single_shot = (
        SingleShotDetector.load(PAIR_CENTRE_WEIGHTS) if PAIR_CENTRE_WEIGHTS.exists() else None
    )
    _clutter_report(detector, haar, args.repeats, args.threads, single_shot)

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

    if args.no_paper:
        return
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
