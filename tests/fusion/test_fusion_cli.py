"""CLI smoke tests: ``firebot fuse`` and ``firebot fusion bench`` with tiny budgets."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from PIL import Image

from firebot.cli import main
from firebot.imageio import load_image


def _write(path, array):
    Image.fromarray(array).save(path)
    return str(path)


def _pair(tmp_path, thermal_cols=80):
    rng = np.random.default_rng(0)
    visible = _write(tmp_path / "v.png", rng.integers(0, 256, (60, 80, 3)).astype(np.uint8))
    thermal = _write(tmp_path / "t.png", rng.integers(0, 256, (60, thermal_cols)).astype(np.uint8))
    return visible, thermal


def test_fuse_writes_a_png(tmp_path):
    """`firebot fuse --grey` writes a grey PNG the size of the inputs."""
    visible, thermal = _pair(tmp_path)
    out = tmp_path / "f.png"
    rc = main(["fuse", "--visible", visible, "--thermal", thermal, "--method", "kalman",
               "--out", str(out), "--grey"])  # fmt: skip
    assert rc == 0
    fused = load_image(out)
    assert fused.shape == (60, 80) and fused.dtype == np.uint8


def test_fuse_colour_by_default_keeps_the_visible_chroma(tmp_path):
    """A colour visible image gives a colour PNG whose luminance is the grey fusion's."""
    import cv2

    visible, thermal = _pair(tmp_path)
    colour = tmp_path / "c.png"
    assert main(["fuse", "--visible", visible, "--thermal", thermal, "--out", str(colour)]) == 0
    fused = load_image(colour)
    assert fused.shape == (60, 80, 3) and fused.dtype == np.uint8
    v = cv2.cvtColor(load_image(visible), cv2.COLOR_RGB2YCrCb)
    f = cv2.cvtColor(fused, cv2.COLOR_RGB2YCrCb)
    unclipped = np.all((fused > 0) & (fused < 255), axis=2)
    assert np.abs(f[..., 1:].astype(int) - v[..., 1:])[unclipped].mean() < 2
    # The fused luminance is what grey fusion of the visible luminance gives.
    from firebot.fusion.kalman import kalman_fuse

    expected = kalman_fuse(v[..., 0].astype(np.float32) / 255, load_image(thermal))
    assert np.abs(f[..., 0] / 255.0 - expected)[unclipped].mean() < 0.02


def test_fuse_size_mismatch_exits_2_and_resize_fixes_it(tmp_path, capsys):
    """Different sizes: exit 2 naming both sizes and --register resize; with it, success."""
    visible, thermal = _pair(tmp_path, thermal_cols=40)
    out = str(tmp_path / "f.png")
    rc = main(["fuse", "--visible", visible, "--thermal", thermal, "--out", out])
    assert rc == 2
    err = capsys.readouterr().err
    assert "60×40" in err and "60×80" in err and "--register resize" in err
    rc = main(["fuse", "--visible", visible, "--thermal", thermal, "--out", out,
               "--register", "resize", "--grey"])  # fmt: skip
    assert rc == 0 and load_image(out).shape == (60, 80)


def test_fuse_unreadable_file_exits_2(tmp_path, capsys):
    """An unreadable thermal file is a one-line error, not a traceback."""
    visible, _ = _pair(tmp_path)
    (tmp_path / "bad.png").write_bytes(b"\x89PNG broken")
    rc = main(["fuse", "--visible", visible, "--thermal", str(tmp_path / "bad.png"),
               "--out", str(tmp_path / "f.png")])  # fmt: skip
    assert rc == 2 and "cannot be read" in capsys.readouterr().err


@pytest.mark.slow
def test_fusion_bench_on_two_vifb_pairs(shared_data, tmp_path):
    """`firebot fusion bench` on 2 pairs × 2 methods writes fused PNGs, metrics, ranks, report."""
    out = tmp_path / "bench"
    argv = ["fusion", "bench", "--vifb", str(shared_data / "vifb"), "--out", str(out),
            "--images", "walking,manCall", "--methods", "kalman,average"]  # fmt: skip
    assert main(argv) == 0
    for image in ("walking", "manCall"):
        for method in ("kalman", "average"):
            assert (out / "fused" / f"{image}_{method}.png").is_file()
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2 * 11
    assert {r["metric"] for r in rows} >= {"EN", "MI", "Qabf", "SSIM", "PSNR"}
    with open(out / "means.csv", newline="") as f:
        means = list(csv.DictReader(f))
    ranks = {(r["method"], r["metric"]): int(r["rank"]) for r in means}
    assert all(1 <= r <= 26 for r in ranks.values())
    assert all(r["of"] == "25" for r in means)  # LP_SR (a copy of MST_SR) left out
    for name in ("means.md", "montage.png", "report.html", "config.json"):
        assert (out / name).is_file()
    mtime = (out / "partial" / "walking.json").stat().st_mtime_ns
    assert main(argv) == 0  # resumes from partial/ without recomputing
    assert (out / "partial" / "walking.json").stat().st_mtime_ns == mtime


def test_fusion_stream_on_a_tiny_sequence(tmp_path):
    """`firebot fusion stream` on two 4-frame parts writes summary, CSV, plot, report; cut found."""
    rng = np.random.default_rng(1)
    seq = tmp_path / "seq"
    for p, seed_scene in (("part_1", 0), ("part_2", 1)):
        scene = np.random.default_rng(seed_scene).integers(30, 220, (48, 64)).astype(float)
        for k in range(4):
            for cam, name in (("visible", "DHV"), ("thermal", "RAD")):
                (seq / p / cam).mkdir(parents=True, exist_ok=True)
                frame = np.clip(scene + rng.normal(0, 3, scene.shape), 0, 255).astype(np.uint8)
                _write(seq / p / cam / f"{name}{k}.png", frame)
    out = tmp_path / "out"
    assert main(["fusion", "stream", "--sequence", str(seq), "--out", str(out)]) == 0
    import json

    summary = json.loads((out / "stream_summary.json").read_text())["summary"]
    assert summary["scene_cuts"]["detected_at"] == [4]
    assert summary["part_1"]["frames"] == 4
    for name in ("stream_frames.csv", "stream_noise.png", "report.html"):
        assert (out / name).is_file()
