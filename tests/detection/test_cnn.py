"""The paper's network and the deep variant: layer shapes, saving, loading, bad weight files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from firebot.detection.cnn import (
    DeepCNN,
    DeepCNNConfig,
    ModelCard,
    PaperCNN,
    PaperCNNConfig,
    build_model,
    face_probability,
    load_model,
    save_model,
)
from firebot.detection.detector import DEFAULT_WEIGHTS, PAPER_WEIGHTS, Detector


def test_paper_network_layers_match_the_paper():
    """Input 1×150×130, 20 5×5 kernels, 2×2 pooling to 20×73×63, FC to 2 outputs."""
    model = PaperCNN()
    assert model.conv.in_channels == 1 and model.conv.out_channels == 20
    assert model.conv.kernel_size == (5, 5)
    assert PaperCNNConfig().pooled_shape() == (73, 63)
    assert model.fc.in_features == 20 * 73 * 63 and model.fc.out_features == 2
    x = torch.zeros(3, 1, 150, 130)
    assert model(x).shape == (3, 2)
    assert sum(p.numel() for p in model.parameters()) == 20 * 25 + 20 + 2 * 20 * 73 * 63 + 2


def test_deep_variant_is_fully_convolutional():
    """The deep net's head kernel covers the last map, so a window gives one score."""
    model = DeepCNN()
    assert model(torch.zeros(2, 1, 150, 130)).shape == (2, 2)
    assert model.score_map(torch.zeros(1, 1, 30 + 8, 26 + 12)).shape == (1, 2, 3, 4)
    assert DeepCNNConfig().map_stride == 20


def test_face_probability_is_a_softmax_in_unit_range():
    """Face probabilities lie in [0, 1] and equal softmax of the logits."""
    torch.manual_seed(0)
    model = PaperCNN().eval()
    x = torch.rand(5, 1, 150, 130)
    p = face_probability(model, x, batch=2)
    with torch.no_grad():
        expected = torch.softmax(model(x), 1)[:, 1]
    assert torch.allclose(p, expected)
    assert float(p.min()) >= 0 and float(p.max()) <= 1


@pytest.mark.parametrize("arch", ["paper", "deep"])
def test_save_load_round_trip(tmp_path, arch):
    """Saved weights load back to a model with identical outputs and the card intact."""
    torch.manual_seed(1)
    model = build_model(arch).eval()
    card = ModelCard(arch=arch, config=dict(vars(model.config)), seed=3, metrics={"a": 1.0})
    path = save_model(model, tmp_path / "m.safetensors", card)
    loaded, card2 = load_model(path)
    x = torch.rand(2, 1, 150, 130)
    with torch.no_grad():
        assert torch.equal(model(x), loaded(x))
    assert card2.seed == 3 and card2.metrics == {"a": 1.0} and len(card2.weights_sha256) == 64


def test_corrupt_weights_file_is_a_clear_error(tmp_path):
    """A truncated weights file raises a ValueError naming it as corrupt."""
    model = build_model("deep")
    path = save_model(
        model, tmp_path / "m.safetensors", ModelCard(arch="deep", config=dict(vars(model.config)))
    )
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="corrupt or not a safetensors file"):
        load_model(path)
    with pytest.raises(ValueError, match="corrupt"):
        Detector.load(path)


def test_weights_from_a_different_config_is_a_clear_error(tmp_path):
    """Weights of a 10-kernel paper net with a card claiming 20 kernels are refused."""
    small = PaperCNN(PaperCNNConfig(n_kernels=10))
    path = save_model(
        small, tmp_path / "m.safetensors", ModelCard(arch="paper", config=dict(vars(small.config)))
    )
    card = json.loads(path.with_suffix(".json").read_text())
    card["config"]["n_kernels"] = 20
    path.with_suffix(".json").write_text(json.dumps(card))
    with pytest.raises(ValueError, match="does not match its paper configuration"):
        load_model(path)


def test_missing_weights_and_unknown_config_key(tmp_path):
    """A missing file and an unknown config field each fail with the problem named."""
    with pytest.raises(FileNotFoundError, match="does not exist"):
        Detector.load(tmp_path / "nope.safetensors")
    with pytest.raises(ValueError, match="unknown PaperCNNConfig field"):
        build_model("paper", {"n_kernals": 20})
    with pytest.raises(ValueError, match="unknown architecture"):
        build_model("resnet")


@pytest.mark.parametrize("path", [DEFAULT_WEIGHTS, PAPER_WEIGHTS])
def test_shipped_weights_are_small_and_load(path):
    """The shipped models load, carry a card with validation metrics and stay under 5 MB."""
    model, card = load_model(path)
    assert path.stat().st_size + path.with_suffix(".json").stat().st_size < 5_000_000
    assert card.metrics["val"]["clean"]["accuracy"] > 0.9
    assert np.isfinite(card.metrics["val"]["clean"]["accuracy"])
    assert isinstance(model, (PaperCNN, DeepCNN))


def test_mining_rounds_and_cosine_step_size():
    """Mining runs after the first round's epoch and every `mine_every` after, never after the
    last epoch; the cosine step size falls from the base rate to 2 % of it."""
    from firebot.detection.training.train import TrainConfig, _mines_after, _step_size

    cfg = TrainConfig(epochs=10, mine_after_epoch=2, mine_every=3)
    assert [e for e in range(1, 11) if _mines_after(cfg, e)] == [2, 5, 8]
    once = TrainConfig(epochs=10, mine_after_epoch=2, mine_every=0)
    assert [e for e in range(1, 11) if _mines_after(once, e)] == [2]
    never = TrainConfig(epochs=10, mine_after_epoch=0)
    assert not any(_mines_after(never, e) for e in range(1, 11))
    steps = [_step_size(cfg, p) for p in np.linspace(0, 1, 11)]
    assert steps[0] == pytest.approx(cfg.learning_rate)
    assert steps[-1] == pytest.approx(0.02 * cfg.learning_rate)
    assert all(a > b for a, b in zip(steps, steps[1:], strict=False))
    with pytest.raises(ValueError, match="lr_schedule"):
        _step_size(TrainConfig(lr_schedule="linear"), 0.5)


def test_every_shipped_network_together_stays_under_5_mb():
    """Issue 11: the shipped networks, weights and cards, < 5 MB in all."""
    from firebot.detection.detector import WEIGHTS_DIR

    files = [*WEIGHTS_DIR.glob("*.safetensors"), *WEIGHTS_DIR.glob("*.json")]
    assert len(files) >= 8
    assert sum(f.stat().st_size for f in files) < 5_000_000
