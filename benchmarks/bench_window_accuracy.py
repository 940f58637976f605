"""Window classification accuracy of the shipped networks on the validation windows.

The validation set is what ``firebot detector train`` validates on: the faces_rgbt crops (fused,
visible, thermal) of the validation subjects and as many crops of the held-out scenes. Prints
the Markdown table of ``benchmarks/RESULTS.md`` (clean, 30 % and 50 % salt-and-pepper, noise
seeded) for the paper's network, the proposal stage, the deep network and the cascade.

    python benchmarks/bench_window_accuracy.py [--data DIR]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def main(argv=None) -> int:
    from firebot.detection.cnn import face_probability, load_model
    from firebot.detection.detector import PAPER_WEIGHTS, WEIGHTS_DIR, Detector
    from firebot.detection.training import data as vdata

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=None, help="shared data folder")
    parser.add_argument("--seed", type=int, default=0, help="the training run's seed (0)")
    args = parser.parse_args(argv)
    torch.set_num_threads(2)
    # The same validation windows as train.load_or_build_windows builds for this seed.
    val = vdata.build_window_set("val", args.data, seed=args.seed + 10_000)
    clean = val.float_windows()
    sets = {
        "clean": clean,
        "30 %": vdata.salt_and_pepper(clean, 0.3, np.random.default_rng(args.seed + 7)),
        "50 %": vdata.salt_and_pepper(clean, 0.5, np.random.default_rng(args.seed + 7)),
    }
    faces = val.labels == 1

    def accuracy(probs: np.ndarray, threshold: float) -> str:
        return f"{100 * np.mean((probs >= threshold) == faces):.2f} %"

    rows = []
    for name, path in (
        ("paper's CNN", PAPER_WEIGHTS),
        ("proposal CNN, cascade stage 1", WEIGHTS_DIR / "proposal.safetensors"),
        ("deep CNN, **default**", WEIGHTS_DIR / "detector.safetensors"),
    ):
        model, card = load_model(path)
        n_params = sum(p.numel() for p in model.parameters())
        cells = []
        for windows in sets.values():
            probs = face_probability(model, torch.from_numpy(windows)[:, None]).numpy()
            cells.append(accuracy(probs, model.config.threshold))
        grouped = f"{n_params:,}".replace(",", " ")
        rows.append((f"{name} ({grouped})", cells))
    cascade = Detector.load()
    cells = [accuracy(cascade.classify_windows(w), cascade.threshold) for w in sets.values()]
    rows.append(("cascade: proposal ≥ 0.3, then deep (what `detect` runs)", cells))

    print(f"{len(val.labels)} validation windows ({int(faces.sum())} faces)\n")
    print("| network (parameters) | " + " | ".join(sets) + " |")
    print("|---|" + "---|" * len(sets))
    for name, cells in rows:
        print(f"| {name} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
