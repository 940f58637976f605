"""Face (survivor) detection: fuse, build an image pyramid, score windows, merge by NMS.

``detect(visible=None, thermal=None)`` fuses the pair with ``kalman_fuse`` when both are given
(sizes must match) or uses either image alone, as grey float32 in [0, 1] — the same
preprocessing as the training windows. A face of width ``f`` pixels fills the 130×150 window at
pyramid scale 130/f. The default (deep) network averages 5×5 blocks first, so a level is simply
the frame resized by 26/f: 40 px faces need no upscaling of the frame. The paper's network needs
the frame at 130/f (3.25× for 40 px faces) and is much slower on small faces.

Boxes are (x0, y0, x1, y1) pixels in the input image, x = column; ``score`` is the window's
softmax face probability. With a box refiner (``refine.py``, shipped beside the default
model) every window that passes the threshold is moved onto the face inside it before
non-maximum suppression; without one a box is the window itself (face box stretched to 130:150,
width : height).
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from firebot.config import with_overrides
from firebot.detection.boxes import THERMAL_BOX_CONTEXT, nms
from firebot.detection.cnn import (
    WINDOW_COLS,
    WINDOW_ROWS,
    BoxCNN,
    DeepCNN,
    PaperCNN,
    ProposalCNN,
    face_probability,
    flush_denormals,
    load_model,
)
from firebot.detection.denoise import remove_impulse_noise
from firebot.detection.windows import (
    PAPER_STRIDE_COLS,
    PAPER_STRIDE_ROWS,
    block_mean,
    conv_score_map,
    deep_fast_scores,
    deep_scores_at,
    paper_fast_scores,
)

WEIGHTS_DIR = Path(__file__).with_name("weights")
DEFAULT_WEIGHTS = WEIGHTS_DIR / "detector.safetensors"
"""The shipped default model (the deep variant, trained by ``firebot detector train``)."""
CROP_FRACTION_LIMIT = 0.04
"""Above this fraction of a level's windows proposed, the cascade's second stage runs over the
whole level instead of on crops (a crop costs about 20 windows of a shared full-level pass)."""
USE_SPARSE_SECOND_STAGE = True
"""Score the cascade's proposals with ``deep_scores_at`` (the deep net evaluated only where
the proposed windows read; 1.5–2× faster than the paths below on textured 640×480 frames).
False: the earlier paths, a full-level pass or crops (kept as the comparison in the tests)."""
SPARSE_MIN_WINDOWS = 600
"""Levels with fewer deep-map windows run the dense pass instead: there the sparse path's
fixed cost (index bookkeeping, ~0.6 ms) exceeds what it saves (measured crossover ≈ 104×139
level pixels, 551 windows)."""
CROP_MAX_WINDOWS = 24
"""Levels with at most this many proposals score their crops as one batch instead."""
PROPOSAL_NAME = "proposal.safetensors"
"""The cascade's first stage, looked up beside a deep model's weights."""
BOX_NAME = "box.safetensors"
"""The box refiner, looked up beside a deep model's weights."""
PAPER_WEIGHTS = WEIGHTS_DIR / "paper_cnn.safetensors"
"""The shipped paper network (same command, ``--arch paper``)."""


@dataclass(frozen=True)
class Detection:
    """One detected face: box (x0, y0, x1, y1) in input-image pixels (x = column), score."""

    box: tuple[float, float, float, float]
    score: float

    def to_dict(self) -> dict:
        return {"box": [round(float(v), 2) for v in self.box], "score": round(float(self.score), 6)}


@dataclass
class DetectConfig:
    """Pyramid and merging options."""

    min_face: float | None = None
    """Smallest face width searched, in input pixels. None: 40 px (the issue's figure), or a
    tenth of the frame's shorter side when that is smaller (the 160×120 thermal camera's faces
    are 8–20 px wide), but never below ``SMALLEST_FACE``."""
    max_face: float | None = None
    """Largest face width searched; None = the whole frame."""
    scale_step: float = 1.2
    """Ratio between the face widths of consecutive pyramid levels."""
    score_threshold: float | None = None
    """Keep windows scoring at least this; None = the model's classification threshold."""
    nms_iou: float = 0.3
    """Non-maximum suppression: drop a box overlapping a better one by more than this IoU."""
    nms_containment: float = 0.6
    """Also drop a box when more than this fraction of it lies inside a better box (face
    parts found at a smaller scale inside a detected face)."""
    refine_boxes: bool = True
    """Move each window that passes the threshold onto its face with the box refiner (when
    the detector has one) before non-maximum suppression."""
    refine_passes: int = 1
    """Times the refiner is run, each pass on the box the last one gave (cascaded regression,
    as MTCNN's stages or iterative bounding-box regression). The refiner learnt from windows
    up to 1.6× the face and ±30 % off; a window far off lands nearer in one pass and on the
    face in the next. 1: the pipeline every threshold and mission rule was chosen with; a
    visible image alone uses ``PairedConfig.visible_alone_refine_passes``."""
    box_scale: float | None = None
    """Scale each returned box about its centre. 1 = the box as found: the refined box (the
    facial region, brow to chin, of the refiner's LFW training faces) or, without refinement,
    the window. None: 1, except for a thermal image alone, where the boxes follow the thermal
    training faces' convention: their windows (and the refiner's thermal targets) are the
    skin-tight YOLO boxes widened by ``boxes.THERMAL_BOX_CONTEXT`` (1.25), so the face box is
    the box × 1/1.25 = 0.8."""
    max_detections: int = 200
    """Keep at most this many boxes after NMS (best first)."""
    paper_stride: tuple[int, int] = (PAPER_STRIDE_ROWS, PAPER_STRIDE_COLS)
    """Rows, columns per window step for the paper's network (paper: 15, 13)."""
    cascade: bool = True
    """Use the proposal stage in front of the deep net when the model has one."""
    cascade_threshold: float = 0.3
    """Windows whose proposal-stage probability is below this are rejected unseen."""
    denoise: bool = True
    """Estimate salt-and-pepper noise (``denoise.impulse_noise_density``) and, from 0.5 %,
    replace the impulses by their median before the search (``denoise.remove_impulse_noise``;
    a clean frame is left as it is). For a visible + thermal pair each image is cleaned
    before fusion."""
    torch_threads: int = 1
    """CPU threads for inference. One: the per-level tensors are small, and on a busy 2-core
    machine thread hand-offs cost more than they gain (measured: 1.4 ms vs 41 ms for the
    first convolution of a 208×156 level). More than one (with the cascade): the pyramid
    levels are scored on that many threads, one torch thread each; the same outputs."""

    def __post_init__(self) -> None:
        if self.refine_passes < 1:
            raise ValueError(f"refine_passes must be >= 1, got {self.refine_passes}")


SMALLEST_FACE = 12.0
"""Default floor of ``min_face``: the deep net's level is then the frame upscaled 26/12 ≈ 2.2×."""


def resolved_min_face(shape: tuple[int, int], config: DetectConfig) -> float:
    """``config.min_face``, or the default rule when it is None (see ``DetectConfig``)."""
    if config.min_face is not None:
        return float(config.min_face)
    return max(SMALLEST_FACE, min(40.0, min(shape) / 10.0))


def pyramid_face_widths(shape: tuple[int, int], config: DetectConfig) -> list[float]:
    """Face widths (input pixels) of the pyramid levels, from ``min_face`` to the frame."""
    rows, cols = shape
    largest = min(cols, rows * WINDOW_COLS / WINDOW_ROWS)
    if config.max_face is not None:
        largest = min(largest, config.max_face)
    widths = []
    f = resolved_min_face(shape, config)
    while f <= largest + 1e-9:
        widths.append(f)
        f *= config.scale_step
    return widths


def _resize(frame: np.ndarray, out_rows: int, out_cols: int) -> np.ndarray:
    import cv2

    shrink = out_rows < frame.shape[0]
    interp = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    return cv2.resize(frame, (out_cols, out_rows), interpolation=interp)


def prepare_frame(visible=None, thermal=None) -> np.ndarray:
    """Grey float32 [0, 1] frame: the Kalman fusion of both images, or either one alone."""
    from firebot.imageio import check_image, to_grey_float

    if visible is None and thermal is None:
        raise ValueError("give a visible image, a thermal image, or both")
    if visible is not None and thermal is not None:
        from firebot.fusion.kalman import kalman_fuse

        v, t = check_image(visible, "visible image"), check_image(thermal, "thermal image")
        if v.shape[:2] != t.shape[:2]:
            raise ValueError(
                f"thermal image size {t.shape[0]}×{t.shape[1]} (rows × columns) does not match "
                f"visible image size {v.shape[0]}×{v.shape[1]}; register the pair first"
            )
        return kalman_fuse(v, t)
    if visible is not None:
        return to_grey_float(visible, name="visible image")
    return to_grey_float(thermal, name="thermal image")


class Detector:
    """A loaded face/non-face network with the pyramid search around it.

    With a ``proposal`` network (``ProposalCNN``) in front of a ``DeepCNN`` it is a two-stage
    cascade: the cheap proposal net scores every window of every level, and only windows it
    scores at least ``cascade_threshold`` are scored by the deep net. Both nets share one grid
    (20 window pixels): a level is the frame resized to the deep net's resolution (26/f) and
    the proposal net reads its 2×2 block means, so a proposal at map entry (i, j) is the deep
    window at (4i, 4j) of the same level.
    """

    def __init__(
        self,
        model: torch.nn.Module,
        card=None,
        config: DetectConfig | None = None,
        proposal: ProposalCNN | None = None,
        box_refiner: BoxCNN | None = None,
    ):
        if not isinstance(model, (PaperCNN, DeepCNN, ProposalCNN)):
            raise TypeError(
                f"model must be a PaperCNN, DeepCNN or ProposalCNN, got {type(model).__name__}"
            )
        if proposal is not None:
            if not isinstance(model, DeepCNN) or not isinstance(proposal, ProposalCNN):
                raise TypeError("a cascade is a ProposalCNN in front of a DeepCNN")
            if proposal.config.stem_pool != 2 * model.config.stem_pool or (
                proposal.config.map_stride != model.config.map_stride
            ):
                raise ValueError("the proposal net must read 2×2 means of the deep net's level")
            proposal.eval()
        if box_refiner is not None:
            if not isinstance(box_refiner, BoxCNN):
                raise TypeError(f"box_refiner must be a BoxCNN, got {type(box_refiner).__name__}")
            box_refiner.eval()
        self.box_refiner = box_refiner
        self.model = model.eval()
        self.proposal = proposal
        self.card = card
        self.config = config or DetectConfig()

    @classmethod
    def load(
        cls,
        path=None,
        config: DetectConfig | None = None,
        proposal_path="auto",
        box_path="auto",
    ) -> Detector:
        """Load weights (None → the shipped default model); errors name the bad file.

        A deep model gets the ``proposal.safetensors`` beside it as its cascade's first stage
        and the ``box.safetensors`` beside it as its box refiner when those files exist
        (``"auto"``); pass a path or None to choose.
        """
        path = DEFAULT_WEIGHTS if path is None else Path(path)
        model, card = load_model(path)

        def companion(given, name: str, kind: type, what: str):
            if given == "auto":
                auto = path.with_name(name)
                given = auto if isinstance(model, DeepCNN) and auto.exists() else None
            if given is None:
                return None
            net = load_model(given)[0]
            if not isinstance(net, kind):
                raise ValueError(f"{given!s} is a {type(net).__name__}, not {what}")
            return net

        proposal = companion(proposal_path, PROPOSAL_NAME, ProposalCNN, "a proposal net")
        box_refiner = companion(box_path, BOX_NAME, BoxCNN, "a box refiner")
        return cls(model, card, config, proposal, box_refiner)

    @property
    def threshold(self) -> float:
        return float(self.model.config.threshold)

    def _use_cascade(self, cfg: DetectConfig) -> bool:
        return self.proposal is not None and cfg.cascade

    def classify_windows(self, windows: np.ndarray, batch: int = 256) -> np.ndarray:
        """Face probabilities (N,) of grey float windows (N, 150, 130) in [0, 1].

        For a cascade, a window the proposal stage rejects scores 0 (as in ``detect``)."""
        windows = np.asarray(windows)
        if windows.ndim != 3 or windows.shape[1:] != (WINDOW_ROWS, WINDOW_COLS):
            raise ValueError(
                f"windows must be (N, {WINDOW_ROWS}, {WINDOW_COLS}) (rows × columns), got {windows.shape}"
            )
        if not np.issubdtype(windows.dtype, np.floating):
            raise TypeError(f"windows must be float in [0, 1], got dtype {windows.dtype}")
        x = torch.from_numpy(np.ascontiguousarray(windows, dtype=np.float32))[:, None]
        with flush_denormals():
            probs = face_probability(self.model, x, batch).numpy()
            if self._use_cascade(self.config):
                first = face_probability(self.proposal, x, batch).numpy()
                keep = first >= self.config.cascade_threshold
                probs = np.where(keep, probs, 0.0).astype(np.float32)
        return probs

    def score_levels(self, frame: np.ndarray, config: DetectConfig | None = None):
        """All scored windows of the pyramid: (boxes (M, 4) input pixels, scores (M,))."""
        cfg = config or self.config
        _check_frame_size(frame.shape, cfg)
        if cfg.torch_threads > 1 and self._use_cascade(cfg):
            # Levels in parallel, one thread each: the per-level tensors are small, so this
            # uses the cores far better than splitting every operation (intra-op threads).
            with _torch_threads(1):
                return self._score_levels_parallel(frame, cfg)
        with _torch_threads(cfg.torch_threads):
            return self._score_levels(frame, cfg)

    def _score_levels_parallel(self, frame: np.ndarray, cfg: DetectConfig):
        """``_score_levels`` for the cascade with the levels scored on ``cfg.torch_threads``
        threads (largest levels first); the same boxes and scores, in the same order."""
        from concurrent.futures import ThreadPoolExecutor

        levels, source = [], frame
        for face in pyramid_face_widths(frame.shape, cfg):
            level = self._level(frame, face, self.model.config.stem_pool, source)
            levels.append(level)
            source = level[0]
        if not levels:
            return np.zeros((0, 4)), np.zeros(0)

        def score(level):
            torch.set_num_threads(1)  # OpenMP's thread count is per calling thread
            with flush_denormals():  # the flag is per thread too
                return self._cascade_scores(*level, cfg.cascade_threshold)

        order = sorted(range(len(levels)), key=lambda i: -levels[i][0].size)
        with ThreadPoolExecutor(min(cfg.torch_threads, len(levels))) as pool:
            futures = {i: pool.submit(score, levels[i]) for i in order}
            results = [futures[i].result() for i in range(len(levels))]
        return np.concatenate([b for b, _ in results]), np.concatenate([s for _, s in results])

    def _score_levels(self, frame: np.ndarray, cfg: DetectConfig):
        boxes, scores = [], []
        source = frame  # each downscaled level is resized from the previous (cheaper)
        for face in pyramid_face_widths(frame.shape, cfg):
            if isinstance(self.model, PaperCNN):
                b, s = self._paper_level(frame, face, cfg.paper_stride)
            elif self._use_cascade(cfg):
                b, s, source = self._cascade_level(frame, face, cfg.cascade_threshold, source)
            else:
                b, s = self._conv_level(frame, face)
            boxes.append(b)
            scores.append(s)
        if not boxes:
            return np.zeros((0, 4)), np.zeros(0)
        return np.concatenate(boxes), np.concatenate(scores)

    def _level(self, frame: np.ndarray, face: float, stem_pool: int, source=None):
        """The frame resized so that a face of width ``face`` is 130/stem_pool pixels wide.

        ``source`` (a bigger level of the same frame) is resized instead of the frame when it
        is a downscale of both: area interpolation of a previous level is much cheaper."""
        k = (WINDOW_COLS / face) / stem_pool
        win_r, win_c = WINDOW_ROWS // stem_pool, WINDOW_COLS // stem_pool
        out_r = max(int(round(frame.shape[0] * k)), win_r)
        out_c = max(int(round(frame.shape[1] * k)), win_c)
        if source is None or source.shape[0] < out_r or source.shape[1] < out_c:
            source = frame
        level = _resize(source, out_r, out_c)
        return level, out_r / frame.shape[0], out_c / frame.shape[1]

    def _pair_level(self, pair: np.ndarray, face: float, stem_pool: int, source):
        """``_level`` of a (rows, columns, 2) pair image, the same source and interpolation
        for each camera as ``_level`` picks for that camera alone. Area interpolation
        (a downscale) gives each channel of a two-channel image the values of the channel
        alone, so it is one call; linear upscaling does not quite (2e-5), so there each
        camera is resized on its own."""
        k = (WINDOW_COLS / face) / stem_pool
        win_r, win_c = WINDOW_ROWS // stem_pool, WINDOW_COLS // stem_pool
        out_r = max(int(round(pair.shape[0] * k)), win_r)
        out_c = max(int(round(pair.shape[1] * k)), win_c)
        if source is None or source.shape[0] < out_r or source.shape[1] < out_c:
            source = pair
        if out_r < source.shape[0]:  # _resize shrinks: INTER_AREA
            level = _resize(source, out_r, out_c)
        else:
            level = np.dstack([_resize(source[:, :, c], out_r, out_c) for c in (0, 1)])
        return level, out_r / pair.shape[0], out_c / pair.shape[1]

    @staticmethod
    def _grid_boxes(ii, jj, step, win_r, win_c, ky, kx):
        y0, x0 = ii * step / ky, jj * step / kx
        return np.stack([x0, y0, x0 + win_c / kx, y0 + win_r / ky], axis=1)

    def _conv_level(self, frame: np.ndarray, face: float):
        mc = self.model.config
        level, ky, kx = self._level(frame, face, mc.stem_pool)
        step = mc.map_stride // mc.stem_pool
        win_r, win_c = mc.window_rows // mc.stem_pool, mc.window_cols // mc.stem_pool
        n_r = (level.shape[0] - win_r) // step + 1  # whole windows only (see _cascade_level)
        n_c = (level.shape[1] - win_c) // step + 1
        scores = deep_fast_scores(self.model, level)[:n_r, :n_c]  # (h', w') on the map grid
        ii, jj = np.meshgrid(np.arange(scores.shape[0]), np.arange(scores.shape[1]), indexing="ij")
        return self._grid_boxes(ii.ravel(), jj.ravel(), step, win_r, win_c, ky, kx), scores.ravel()

    def _cascade_level(self, frame: np.ndarray, face: float, threshold: float, source=None):
        """(boxes, scores, level image) of one pyramid level through both stages."""
        level, ky, kx = self._level(frame, face, self.model.config.stem_pool, source)
        return (*self._cascade_scores(level, ky, kx, threshold), level)

    def _cascade_scores(
        self, level: np.ndarray, ky: float, kx: float, threshold: float, first=None
    ):
        """(boxes, scores) of one level image (at the deep net's resolution, scale ky, kx).

        ``first``: the proposal net's probability map of the level, when already computed."""
        mc = self.model.config
        if first is None:
            coarse = block_mean(level, 2)  # the proposal net's resolution
            first = conv_score_map(self.proposal, coarse[None])[0]
        win_r, win_c = mc.window_rows // mc.stem_pool, mc.window_cols // mc.stem_pool
        step = mc.map_stride // mc.stem_pool
        # The proposal net reads only 14×12 of its 15×13 window (2×2 pooling floors), so its
        # map can run one entry past the last whole deep window: keep whole windows only.
        n_r = (level.shape[0] - win_r) // step + 1
        n_c = (level.shape[1] - win_c) // step + 1
        ii, jj = np.nonzero(first[:n_r, :n_c] >= threshold)
        if len(ii) == 0:
            return np.zeros((0, 4)), np.zeros(0)
        if USE_SPARSE_SECOND_STAGE and len(ii) <= CROP_MAX_WINDOWS:
            # A handful of proposals: their crops as one batch (each crop 30×26) cost less
            # than the fixed cost of the sparse path or a pass over the level; same scores.
            view = np.lib.stride_tricks.sliding_window_view(level, (win_r, win_c))
            second = conv_score_map(self.model, view[ii * step, jj * step])[:, 0, 0]
        elif USE_SPARSE_SECOND_STAGE and n_r * n_c >= SPARSE_MIN_WINDOWS:
            # Only what the proposed windows read (see windows.deep_scores_at); same scores.
            second = deep_scores_at(self.model, level, ii, jj)
        elif USE_SPARSE_SECOND_STAGE or len(ii) > CROP_FRACTION_LIMIT * n_r * n_c:
            # Many proposals: one fully convolutional pass over the level is cheaper than
            # scoring the crops one by one (it shares the convolutions); same scores.
            second = deep_fast_scores(self.model, level)[ii, jj]
        else:
            view = np.lib.stride_tricks.sliding_window_view(level, (win_r, win_c))
            second = np.concatenate(
                [
                    conv_score_map(
                        self.model, view[ii[k : k + 256] * step, jj[k : k + 256] * step]
                    )[:, 0, 0]
                    for k in range(0, len(ii), 256)
                ]
            )
        return self._grid_boxes(ii, jj, step, win_r, win_c, ky, kx), second

    def _paper_level(self, frame: np.ndarray, face: float, stride):
        k = WINDOW_COLS / face
        out_r = max(int(round(frame.shape[0] * k)), WINDOW_ROWS)
        out_c = max(int(round(frame.shape[1] * k)), WINDOW_COLS)
        level = _resize(frame, out_r, out_c)
        scores, rows, cols = paper_fast_scores(self.model, level, *stride)
        ky, kx = out_r / frame.shape[0], out_c / frame.shape[1]
        rr, cc = np.meshgrid(rows, cols, indexing="ij")
        y0, x0 = rr.ravel() / ky, cc.ravel() / kx
        boxes = np.stack([x0, y0, x0 + WINDOW_COLS / kx, y0 + WINDOW_ROWS / ky], axis=1)
        return boxes, scores.ravel()

    def detect_frame(self, frame: np.ndarray, **overrides) -> list[Detection]:
        """Detections on a grey float32 [0, 1] frame (rows × columns)."""
        cfg = with_overrides(self.config, overrides, "detection option")
        frame = np.asarray(frame, dtype=np.float32)
        if frame.ndim != 2:
            raise ValueError(f"frame must be grey rows × columns, got shape {frame.shape}")
        if cfg.denoise:
            frame = remove_impulse_noise(frame)[0]
        return self._merge(*self.score_levels(frame, cfg), cfg, frame)

    def detect_pair(
        self, visible_grey: np.ndarray, thermal_grey: np.ndarray, **overrides
    ) -> tuple[list[Detection], list[Detection]]:
        """``(detect_frame(visible_grey), detect_frame(thermal_grey))`` of a registered pair of
        equal-size grey float [0, 1] frames, sharing what the two cameras can share.

        With the cascade: each pyramid level of both frames is resized in one call (area
        interpolation of a two-channel image, the same values), the proposal net scores the
        two levels as one batch, and the box refiner runs once on the windows of both. The
        detections equal the two ``detect_frame`` calls (scores to 1e-6, tested). Keyword
        overrides are ``DetectConfig`` fields and apply to both cameras; the thermal boxes
        are in the detector's (visible) box convention unless ``box_scale`` says otherwise.
        """
        cfg = with_overrides(self.config, overrides, "detection option")
        frames = []
        for name, image in (("visible", visible_grey), ("thermal", thermal_grey)):
            image = np.asarray(image)
            if image.ndim != 2 or not np.issubdtype(image.dtype, np.floating):
                raise ValueError(
                    f"{name} frame must be grey float rows × columns in [0, 1], got shape "
                    f"{image.shape} dtype {image.dtype}; convert it with imageio.to_grey_float"
                )
            frames.append(np.ascontiguousarray(image, dtype=np.float32))
        visible, thermal = frames
        if visible.shape != thermal.shape:
            raise ValueError(
                f"thermal frame size {thermal.shape[0]}×{thermal.shape[1]} (rows × columns) "
                f"does not match visible frame size {visible.shape[0]}×{visible.shape[1]}; "
                "register the pair first"
            )
        if cfg.denoise:
            visible, thermal = (remove_impulse_noise(f)[0] for f in (visible, thermal))
        if not self._use_cascade(cfg) or cfg.torch_threads > 1:
            one = {**overrides, "denoise": False}
            return self.detect_frame(visible, **one), self.detect_frame(thermal, **one)
        _check_frame_size(visible.shape, cfg)
        with _torch_threads(cfg.torch_threads):
            scored = self._score_pair_levels(visible, thermal, cfg)
            merged = self._merge_many(
                [(b, s, f) for (b, s), f in zip(scored, (visible, thermal), strict=True)], cfg
            )
        return merged[0], merged[1]

    def _score_pair_levels(self, visible: np.ndarray, thermal: np.ndarray, cfg: DetectConfig):
        """``_score_levels`` (cascade) of two equal-size frames: [(boxes, scores)] × 2."""
        stem = self.model.config.stem_pool
        out = [([], []), ([], [])]
        pair = np.dstack([visible, thermal])  # (rows, columns, 2)
        source = pair
        for face in pyramid_face_widths(visible.shape, cfg):
            source, ky, kx = self._pair_level(pair, face, stem, source)
            levels = [np.ascontiguousarray(source[:, :, c]) for c in (0, 1)]
            coarse = np.stack([block_mean(lv, 2) for lv in levels])
            first = conv_score_map(self.proposal, coarse)  # (2, h', w'): one batch
            for camera, (level, camera_first) in enumerate(zip(levels, first, strict=True)):
                b, sc = self._cascade_scores(level, ky, kx, cfg.cascade_threshold, camera_first)
                out[camera][0].append(b)
                out[camera][1].append(sc)
        return [
            (np.concatenate(b), np.concatenate(sc)) if b else (np.zeros((0, 4)), np.zeros(0))
            for b, sc in out
        ]

    def detect_frames(self, frames, batch: int = 32, **overrides) -> list[list[Detection]]:
        """``detect_frame`` for a stack of equal-size grey frames (N, rows, columns).

        A fully convolutional net without the cascade scores each pyramid level of up to
        ``batch`` frames in one call (about 1.7× faster than frame by frame, the same
        detections); the cascade and the paper's network run frame by frame."""
        cfg = with_overrides(self.config, overrides, "detection option")
        frames = np.asarray(frames, dtype=np.float32)
        if frames.ndim != 3:
            raise ValueError(
                f"frames must be a stack N × rows × columns of grey frames, got shape {frames.shape}"
            )
        if self._use_cascade(cfg) or isinstance(self.model, PaperCNN) or len(frames) == 0:
            return [self.detect_frame(f, **overrides) for f in frames]
        if cfg.denoise:
            frames = np.stack([remove_impulse_noise(f)[0] for f in frames])
        _check_frame_size(frames.shape[1:], cfg)
        out = []
        with _torch_threads(cfg.torch_threads):
            for start in range(0, len(frames), batch):
                chunk = frames[start : start + batch]
                per_frame = [([], []) for _ in chunk]
                for face in pyramid_face_widths(frames.shape[1:], cfg):
                    boxes, scores = self._conv_levels(chunk, face)
                    for k, (b, sc) in enumerate(zip(boxes, scores, strict=True)):
                        per_frame[k][0].append(b)
                        per_frame[k][1].append(sc)
                for (b, sc), frame in zip(per_frame, chunk, strict=True):
                    if not b:
                        out.append([])
                        continue
                    out.append(self._merge(np.concatenate(b), np.concatenate(sc), cfg, frame))
        return out

    def _conv_levels(self, frames: np.ndarray, face: float):
        """``_conv_level`` for a stack of equal-size frames: per frame (boxes, scores)."""
        mc = self.model.config
        levels = [self._level(f, face, mc.stem_pool) for f in frames]
        _, ky, kx = levels[0]
        stack = np.stack([lv[0] for lv in levels])
        step = mc.map_stride // mc.stem_pool
        win_r, win_c = mc.window_rows // mc.stem_pool, mc.window_cols // mc.stem_pool
        n_r = (stack.shape[1] - win_r) // step + 1
        n_c = (stack.shape[2] - win_c) // step + 1
        maps = conv_score_map(self.model, stack)[:, :n_r, :n_c]
        ii, jj = np.meshgrid(np.arange(n_r), np.arange(n_c), indexing="ij")
        boxes = self._grid_boxes(ii.ravel(), jj.ravel(), step, win_r, win_c, ky, kx)
        return [boxes] * len(frames), [m.ravel() for m in maps]

    def _merge(
        self, boxes: np.ndarray, scores: np.ndarray, cfg: DetectConfig, frame: np.ndarray
    ) -> list[Detection]:
        """Threshold, box refinement, non-maximum suppression and box scaling of a frame's
        scored windows."""
        return self._merge_many([(boxes, scores, frame)], cfg)[0]

    def _merge_many(self, scored, cfg: DetectConfig) -> list[list[Detection]]:
        """``_merge`` of several frames' (boxes, scores, frame), the box refiner run once on
        all their windows (one batch instead of one per frame; the same offsets)."""
        thr = self.threshold if cfg.score_threshold is None else cfg.score_threshold
        kept = [(b[s >= thr], s[s >= thr], frame) for b, s, frame in scored]
        if self.box_refiner is not None and cfg.refine_boxes and any(len(b) for b, _, _ in kept):
            for _ in range(cfg.refine_passes):
                kept = self._refine_once(kept, cfg)
        return [self._suppress(b, s, cfg) for b, s, _ in kept]

    def _refine_once(self, kept, cfg: DetectConfig):
        """One box-refiner pass over every frame's (boxes, scores, frame), in one batch."""
        from firebot.detection.boxes import apply_offsets
        from firebot.detection.refine import crop_region, predict_offsets

        # A box clipped to a sliver at the frame's edge by the last pass is left where it is.
        sized = [(b[:, 2] - b[:, 0] >= 1) & (b[:, 3] - b[:, 1] >= 1) for b, _, _ in kept]
        crops = [
            crop_region(f, box) for (b, _, f), ok in zip(kept, sized, strict=True) for box in b[ok]
        ]
        if not crops:
            return kept
        with _torch_threads(cfg.torch_threads):
            offsets = predict_offsets(self.box_refiner, np.stack(crops))
        refined, start = [], 0
        for (b, s, frame), ok in zip(kept, sized, strict=True):
            moved = np.array(b, dtype=np.float64, copy=True)
            moved[ok] = apply_offsets(b[ok], offsets[start : start + ok.sum()])
            start += int(ok.sum())
            # A face at the border may be predicted to run past it: keep boxes inside.
            rows, cols = frame.shape
            refined.append((np.clip(moved, 0.0, [cols, rows, cols, rows]), s, frame))
        return refined

    def _suppress(self, boxes: np.ndarray, scores: np.ndarray, cfg: DetectConfig):
        """Non-maximum suppression and box scaling of refined, thresholded windows."""
        idx = nms(boxes, scores, cfg.nms_iou, cfg.max_detections, cfg.nms_containment)
        box_scale = 1.0 if cfg.box_scale is None else float(cfg.box_scale)
        if box_scale <= 0:
            raise ValueError(f"box_scale must be positive, got {box_scale}")
        if box_scale != 1.0:
            centre = (boxes[:, :2] + boxes[:, 2:]) / 2
            half = (boxes[:, 2:] - boxes[:, :2]) / 2 * box_scale
            boxes = np.concatenate([centre - half, centre + half], axis=1)
        return [Detection(tuple(float(v) for v in boxes[i]), float(scores[i])) for i in idx]

    def detect(self, visible=None, thermal=None, **overrides) -> list[Detection]:
        """Detections on a visible and/or thermal image (both → Kalman-fused first).

        Keyword overrides are ``DetectConfig`` fields (e.g. ``min_face=24``,
        ``score_threshold=0.05`` for a precision–recall sweep).
        """
        cfg = with_overrides(self.config, overrides, "detection option")
        if cfg.denoise and visible is not None and thermal is not None:
            # Impulses are removed from each camera before fusion: fused, they are no longer
            # at the extremes, and no median can find them.
            from firebot.imageio import to_grey_float

            visible, _ = remove_impulse_noise(to_grey_float(visible, name="visible image"))
            thermal, _ = remove_impulse_noise(to_grey_float(thermal, name="thermal image"))
            overrides = {**overrides, "denoise": False}
        frame = prepare_frame(visible, thermal)
        if visible is None and cfg.box_scale is None:
            overrides = {**overrides, "box_scale": 1.0 / THERMAL_BOX_CONTEXT}
        return self.detect_frame(frame, **overrides)


def _check_frame_size(shape: tuple[int, int], cfg: DetectConfig) -> None:
    rows, cols = shape
    min_face = resolved_min_face(shape, cfg)
    min_rows = min_face * WINDOW_ROWS / WINDOW_COLS
    if rows < min_rows - 1e-9 or cols < min_face - 1e-9:
        raise ValueError(
            f"image {rows}×{cols} (rows × columns) is smaller than one detection window "
            f"({min_rows:.0f}×{min_face:.0f} px at min_face={min_face:g}); give a "
            "bigger image or a smaller min_face"
        )


@contextlib.contextmanager
def _torch_threads(n: int):
    """``n`` torch threads and subnormals flushed to zero for the block; the caller's
    settings come back afterwards (see ``cnn.flush_denormals``)."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        with flush_denormals():
            yield
    finally:
        torch.set_num_threads(before)




@functools.lru_cache(maxsize=1)
def default_detector() -> Detector:
    """The shipped default detector, loaded once."""
    return Detector.load(None)


def detect(visible=None, thermal=None, **overrides) -> list[Detection]:
    """Faces in a visible and/or thermal image with the shipped model (see ``Detector.detect``)."""
    return default_detector().detect(visible, thermal, **overrides)


def draw_detections(frame: np.ndarray, detections: list[Detection]) -> np.ndarray:
    """RGB uint8 picture of the frame with each box and its score drawn."""
    import cv2

    from firebot.imageio import to_uint8

    rgb = np.repeat(to_uint8(frame)[:, :, None], 3, axis=2).copy()
    thick = max(1, int(round(min(frame.shape) / 240)))
    for d in detections:
        x0, y0, x1, y1 = (int(round(v)) for v in d.box)
        cv2.rectangle(rgb, (x0, y0), (x1, y1), (255, 40, 40), thick)
        cv2.putText(
            rgb,
            f"{d.score:.2f}",
            (x0 + 2, max(y0 - 3, 10)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4 * thick,
            (255, 220, 0),
            1,
            cv2.LINE_AA,
        )
    return rgb


__all__ = [
    "Detection",
    "DetectConfig",
    "Detector",
    "detect",
    "default_detector",
    "draw_detections",
    "nms",
    "prepare_frame",
    "pyramid_face_widths",
]
