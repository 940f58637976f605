"""Impulse (salt-and-pepper) noise: measured cheaply, removed before detection.

A dead or saturated pixel reads 0 or 1 whatever the scene shows there; the paper's noise
experiment sets a fraction ``d`` of the pixels so, half each. Left in, it costs the detector
accuracy and time: at 30 % the proposal stage passed 28× more windows of cluttered frames
(52 998 against 1 889 on 12 frames), and the detector reported many false boxes.

``impulse_noise_density`` estimates ``d`` from one 3×3 median of the frame. An impulse is a pixel
at an extreme (≤ 1/255 or ≥ 254/255) whose 3×3 median lies at least ``ImpulseConfig.contrast``
away from that extreme. Salt on a bright area or pepper on a dark one cannot be told from
the scene, so each kind is counted only where it could be seen: the salt density is the salt
impulses over the pixels whose median is at least ``contrast`` below white, and the same for
pepper. The estimate is 0.000 on clean photographs and thermal frames (saturated areas equal
their median), within 0.012 of the true density from 5 to 30 % and 0.03–0.05 low at 50 % (a
median of a neighbourhood that is half impulses is sometimes one itself), measured on VIFB,
TNO, thermal-face and scikit-image frames (``tests/detection/test_noise.py``).

``remove_impulse_noise`` is a switching median filter: only the impulses (the salt and pepper
counted above) are replaced, by their 3×3 median (5×5 from
``ImpulseConfig.large_kernel_density``, where a 3×3 neighbourhood often holds more impulses
than scene), so the clean pixels stay exactly as they were.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOW = 1.0 / 255.0
"""Pixels at or below this are pepper candidates (0 in an 8-bit image, or 1)."""
HIGH = 254.0 / 255.0
"""Pixels at or above this are salt candidates (255 in an 8-bit image, or 254)."""


@dataclass(frozen=True)
class ImpulseConfig:
    """How impulses are recognised and removed."""

    contrast: float = 0.2
    """An extreme pixel is an impulse when its 3×3 median is at least this far from it."""
    min_density: float = 0.005
    """Below this estimated density the frame is left as it is (clean frames: ~0)."""
    large_kernel_density: float = 0.35
    """From this density on, impulses are replaced by their 5×5 median instead of 3×3."""


def _check_grey(frame: np.ndarray) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.ndim != 2:
        raise ValueError(f"frame must be grey rows × columns, got shape {frame.shape}")
    if not np.issubdtype(frame.dtype, np.floating):
        raise TypeError(f"frame must be float in [0, 1], got dtype {frame.dtype}")
    if frame.shape[0] < 3 or frame.shape[1] < 3:
        raise ValueError(f"frame {frame.shape[0]}×{frame.shape[1]} is smaller than 3×3")
    return np.ascontiguousarray(frame, dtype=np.float32)


def _median(frame: np.ndarray, size: int) -> np.ndarray:
    import cv2

    return cv2.medianBlur(frame, size)  # float32 is supported for sizes 3 and 5


def _impulses(frame: np.ndarray, median: np.ndarray, contrast: float):
    """(impulse mask, salt count, pepper count, pixels where salt is visible, where pepper
    is); masks are OpenCV uint8 (0/255): one pass each, no float temporaries."""
    import cv2

    salt_visible = cv2.compare(median, HIGH - contrast, cv2.CMP_LE)
    pepper_visible = cv2.compare(median, LOW + contrast, cv2.CMP_GE)
    salt = cv2.bitwise_and(cv2.compare(frame, HIGH, cv2.CMP_GE), salt_visible)
    pepper = cv2.bitwise_and(cv2.compare(frame, LOW, cv2.CMP_LE), pepper_visible)
    counts = [cv2.countNonZero(m) for m in (salt, pepper, salt_visible, pepper_visible)]
    return cv2.bitwise_or(salt, pepper), *counts


def _density(counts) -> float:
    n_salt, n_pepper, n_salt_visible, n_pepper_visible = counts
    # Each kind over the pixels where it can be seen; 1 pixel floor against an all-white frame.
    return min(n_salt / max(n_salt_visible, 1) + n_pepper / max(n_pepper_visible, 1), 1.0)


def impulse_noise_density(frame: np.ndarray, config: ImpulseConfig | None = None) -> float:
    """Estimated fraction of a grey float [0, 1] frame's pixels hit by salt-and-pepper noise."""
    cfg = config or ImpulseConfig()
    frame = _check_grey(frame)
    return _density(_impulses(frame, _median(frame, 3), cfg.contrast)[1:])


def remove_impulse_noise(
    frame: np.ndarray, config: ImpulseConfig | None = None
) -> tuple[np.ndarray, float]:
    """(frame with its impulses replaced by their median, estimated density).

    A frame whose estimated density is below ``config.min_density`` comes back unchanged (the
    same array, as float32)."""
    import cv2

    cfg = config or ImpulseConfig()
    frame = _check_grey(frame)
    median = _median(frame, 3)
    impulse, *counts = _impulses(frame, median, cfg.contrast)
    density = _density(counts)
    if density < cfg.min_density:
        return frame, density
    if density >= cfg.large_kernel_density:
        median = _median(frame, 5)
        impulse = _impulses(frame, median, cfg.contrast)[0]
    out = frame.copy()
    cv2.copyTo(median, impulse, out)  # out = median where impulse, else the frame
    return out, density


__all__ = ["ImpulseConfig", "impulse_noise_density", "remove_impulse_noise"]
