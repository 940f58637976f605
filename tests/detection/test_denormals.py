"""No subnormal weights are shipped or loaded, and inference runs with denormals flushed."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import torch
from safetensors.torch import load, save

from firebot.detection import cnn
from firebot.detection.cnn import (
    FLOAT32_TINY,
    count_subnormal,
    denormals_flushed,
    flush_denormals,
    load_model,
    save_model,
)
from firebot.detection.detector import WEIGHTS_DIR, Detector

SHIPPED = sorted(WEIGHTS_DIR.glob("*.safetensors"))


@pytest.fixture(autouse=True)
def _flush_off():
    """Every test starts and ends with flushing off (the interpreter's default)."""
    torch.set_flush_denormal(False)
    yield
    torch.set_flush_denormal(False)


def _subnormals_in_file(path) -> int:
    state = load(path.read_bytes())  # the raw tensors, not through load_model
    tiny = torch.finfo(torch.float32).tiny
    total = 0
    for name, value in state.items():
        if not value.is_floating_point():
            assert name.endswith("num_batches_tracked"), name  # batch norm's step counter
            continue
        assert value.dtype == torch.float32, name
        magnitude = value.abs()
        total += int(((magnitude > 0) & (magnitude < tiny)).sum())
    return total


def test_every_network_is_shipped():
    """The shipped weights folder holds the detector, proposal, box and paper networks and
    the single-shot thermal and pair models."""
    assert {p.stem for p in SHIPPED} == {
        "detector",
        "proposal",
        "box",
        "paper_cnn",
        "thermal_centre",
        "pair_centre",
    }


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_file_has_no_subnormal_weight(path):
    """Every shipped safetensors file holds 0 values with 0 < |w| < float32 tiny."""
    assert _subnormals_in_file(path) == 0


def _planted(tmp_path):
    """The shipped proposal net written to tmp_path with 50 subnormal weights planted."""
    model, card = load_model(WEIGHTS_DIR / "proposal.safetensors")
    state = {k: v.clone() for k, v in model.state_dict().items()}
    rng = np.random.default_rng(0)
    flat = state["conv2.weight"].view(-1)
    idx = torch.from_numpy(rng.choice(flat.numel(), 50, replace=False))
    flat[idx] = torch.from_numpy(rng.uniform(-1, 1, 50).astype(np.float32)) * (FLOAT32_TINY / 3)
    assert count_subnormal(state) == 50
    path = tmp_path / "planted.safetensors"
    path.write_bytes(save(state))
    cnn.card_path(path).write_text((WEIGHTS_DIR / "proposal.json").read_text())
    return path, state, idx


def test_loading_zeroes_planted_subnormals(tmp_path):
    """A file with planted subnormals loads with those weights 0 and every other weight equal."""
    path, state, idx = _planted(tmp_path)
    assert _subnormals_in_file(path) == 50
    model, _ = load_model(path)
    assert count_subnormal(model) == 0
    loaded = model.state_dict()
    assert torch.all(loaded["conv2.weight"].view(-1)[idx] == 0)
    for name, value in state.items():
        keep = (value.abs() >= FLOAT32_TINY) | (value == 0)
        assert torch.equal(loaded[name][keep], value[keep]), name


def test_saving_writes_no_subnormal(tmp_path):
    """save_model zeroes subnormals in the file it writes and leaves the model alone."""
    model, card = load_model(WEIGHTS_DIR / "proposal.safetensors")
    with torch.no_grad():
        model.conv1.weight.view(-1)[:7] = FLOAT32_TINY / 8
    out = save_model(model, tmp_path / "out.safetensors", card)
    assert _subnormals_in_file(out) == 0
    assert count_subnormal(model) == 7


def test_zeroing_changes_no_detection_on_the_astronaut(monkeypatch):
    """The shipped nets (subnormals zeroed) and the same nets with a subnormal of random sign
    in every zero weight (as the weights were trained, 22 % subnormal) find the same faces on
    the astronaut, within 1e-6 in score, with flushing off."""
    from skimage import data

    zeroed = Detector.load()
    planted = Detector.load()
    rng = np.random.default_rng(1)
    with torch.no_grad():
        for net in (planted.model, planted.proposal):
            for p in net.parameters():
                flat = p.view(-1)
                sign = torch.from_numpy(rng.choice([-1.0, 1.0], flat.numel()).astype(np.float32))
                flat[flat == 0] = (sign * FLOAT32_TINY / 4)[flat == 0]
    assert count_subnormal(planted.model) > 10_000
    from firebot.detection import detector as detector_module

    # Flushing would read the planted subnormals as 0: compare the arithmetic itself.
    monkeypatch.setattr(detector_module, "flush_denormals", lambda: flush_denormals(False))
    a, b = zeroed.detect(visible=data.astronaut()), planted.detect(visible=data.astronaut())
    assert len(a) == len(b) >= 1
    for da, db in zip(a, b, strict=True):
        assert np.allclose(da.box, db.box, atol=1e-3)
        assert abs(da.score - db.score) < 1e-6


def test_denormals_flushed_reads_the_cpu_flag():
    """denormals_flushed follows torch.set_flush_denormal."""
    assert not denormals_flushed()
    if not torch.set_flush_denormal(True):
        pytest.skip("this CPU cannot flush denormals")
    assert denormals_flushed()
    torch.set_flush_denormal(False)
    assert not denormals_flushed()


@pytest.mark.parametrize("caller", [False, True])
def test_flush_context_restores_the_callers_setting(caller):
    """flush_denormals turns flushing on inside and gives back the caller's setting."""
    if not torch.set_flush_denormal(caller) and caller:
        pytest.skip("this CPU cannot flush denormals")
    with flush_denormals() as on:
        assert on and denormals_flushed()
        x = torch.full((4,), FLOAT32_TINY / 4)
        assert torch.all(x * 2.0 == 0)  # a subnormal input reads as 0
    assert denormals_flushed() == caller
    with flush_denormals(False) as on:
        assert not on and not denormals_flushed()
    assert denormals_flushed() == caller


def test_flush_context_restores_on_exception():
    """An exception inside the block still restores the caller's (off) setting."""
    with pytest.raises(RuntimeError, match="boom"):
        with flush_denormals():
            assert denormals_flushed()
            raise RuntimeError("boom")
    assert not denormals_flushed()


def test_flush_context_undoes_a_change_made_inside():
    """A set_flush_denormal call inside the block does not leak out of it."""
    with flush_denormals():
        torch.set_flush_denormal(False)
        torch.set_flush_denormal(True)
    assert not denormals_flushed()


def test_detection_flushes_and_restores(monkeypatch):
    """detect_frame scores with flushing on (checked inside the network's forward pass),
    on one thread and on two level threads, and the caller's setting is off afterwards,
    also when the detection raises."""
    from skimage import data

    from firebot.detection.detector import prepare_frame

    detector = Detector.load()
    frame = prepare_frame(data.astronaut())
    seen: list[tuple[str, bool]] = []
    original = cnn.ProposalCNN.score_map

    def spy(self, x):
        seen.append((threading.current_thread().name, denormals_flushed()))
        return original(self, x)

    from firebot.detection import windows

    monkeypatch.setattr(windows, "USE_MKLDNN", False)  # the plain path calls score_map
    monkeypatch.setattr(cnn.ProposalCNN, "score_map", spy)
    one = detector.detect_frame(frame)
    two = detector.detect_frame(frame, torch_threads=2)
    assert seen and all(flushed for _, flushed in seen)
    assert len({name for name, _ in seen}) >= 2  # the level threads were checked too
    assert [d.box for d in one] == [d.box for d in two]
    assert not denormals_flushed()

    def broken(self, x):
        assert denormals_flushed()
        raise RuntimeError("network failed")

    monkeypatch.setattr(cnn.ProposalCNN, "score_map", broken)
    with pytest.raises(RuntimeError, match="network failed"):
        detector.detect_frame(frame)
    assert not denormals_flushed()


def test_classify_windows_flushes_and_restores():
    """classify_windows gives the same probabilities with the caller's flushing on or off,
    and leaves it as it was."""
    from firebot.detection.training.data import salt_and_pepper

    rng = np.random.default_rng(0)
    windows = salt_and_pepper(rng.random((4, 150, 130), dtype=np.float32) * 0.5, 0.1, rng)
    detector = Detector.load()
    off = detector.classify_windows(windows)
    assert not denormals_flushed()
    torch.set_flush_denormal(True)
    on = detector.classify_windows(windows)
    assert denormals_flushed() or not torch.set_flush_denormal(True)
    np.testing.assert_array_equal(off, on)
