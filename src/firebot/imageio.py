"""Loading camera images and bringing them to one grey float scale.

``load_image`` reads a file into the array it holds (uint8 or uint16, rows × columns, or
rows × columns × 3) and fails with a message naming the file when it is missing, empty or not an
image. ``to_grey_float`` turns any such array into float32 grey in [0, 1]:

- uint8: ``value / 255``.
- uint16 (radiometric thermal cameras store 14–16 bit counts): linear map of a *range* to [0, 1],
  values outside clipped. By default the range is the image's own minimum and maximum, because a
  14-bit sensor in a 16-bit container would otherwise look black and the counts-to-temperature
  calibration is sensor specific. For video pass a fixed ``value_range`` (e.g. the sensor's
  calibrated counts for 0–150 °C) so the scale does not flicker from frame to frame.
- float: must already be finite and in [0, 1].
- RGB: ITU-R BT.601 luma 0.299 R + 0.587 G + 0.114 B (MATLAB's ``rgb2gray`` weights), so a grey
  image stored in three channels comes back unchanged.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

# ITU-R BT.601 luma weights, as MATLAB's rgb2gray (which VIFB's metric code uses).
LUMA_WEIGHTS = np.array([0.298936021293775, 0.587043074451121, 0.114020904255103])


def load_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file into uint8 / uint16, rows × columns or rows × columns × 3.

    RGBA and palette images become RGB; 16-bit PNG/TIFF stay uint16.
    """
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"image file {str(path)!r} does not exist")
    if path.is_dir():
        raise IsADirectoryError(f"image path {str(path)!r} is a folder, not an image file")
    if path.stat().st_size == 0:
        raise ValueError(f"image file {str(path)!r} is empty (0 bytes)")
    try:
        with Image.open(path) as im:
            im.load()
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L", "I;16N"):
                array = np.asarray(im, dtype=np.uint16)
            elif mode == "I":
                array = np.asarray(im)
                if array.min() < 0 or array.max() > 65535:
                    raise ValueError(
                        f"image file {str(path)!r} holds 32-bit integers outside 0..65535"
                    )
                array = array.astype(np.uint16)
            elif mode == "L":
                array = np.asarray(im, dtype=np.uint8)
            elif mode in ("RGB",):
                array = np.asarray(im, dtype=np.uint8)
            elif mode == "F":
                raise ValueError(
                    f"image file {str(path)!r} holds 32-bit floats; convert it to 8 or 16 bit"
                )
            else:  # P, RGBA, LA, CMYK, 1, ...
                array = np.asarray(im.convert("RGB"), dtype=np.uint8)
    except (UnidentifiedImageError, OSError, SyntaxError) as error:
        raise ValueError(f"image file {str(path)!r} cannot be read as an image: {error}") from None
    return np.ascontiguousarray(array)


def check_image(img: np.ndarray, name: str = "image") -> np.ndarray:
    """Validate an image array's shape, dtype and values; return it as an ndarray."""
    img = np.asarray(img)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
        raise ValueError(
            f"{name} must be rows × columns (grey) or rows × columns × 3 (RGB); got shape "
            f"{img.shape} (channel count {img.shape[2] if img.ndim == 3 else 'n/a'})"
        )
    if img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"{name} is empty (shape {img.shape})")
    if img.dtype == np.bool_ or not (
        np.issubdtype(img.dtype, np.integer) or np.issubdtype(img.dtype, np.floating)
    ):
        raise TypeError(f"{name} has unsupported dtype {img.dtype}; give uint8, uint16 or float")
    if np.issubdtype(img.dtype, np.floating):
        if not np.all(np.isfinite(img)):
            bad = int(np.count_nonzero(~np.isfinite(img)))
            raise ValueError(f"{name} has {bad} non-finite value(s) (NaN or inf)")
    return img


def to_grey_float(
    img: np.ndarray,
    value_range: tuple[float, float] | None = None,
    name: str = "image",
) -> np.ndarray:
    """Return ``img`` as float32 grey in [0, 1] (rows × columns); see the module doc for scales.

    ``value_range`` (lo, hi) overrides the scale for integer images wider than 8 bit.
    """
    img = check_image(img, name)
    if img.ndim == 3:
        # Weighted channel sum in float64 keeps a 3-channel grey image exactly grey.
        grey = np.tensordot(img.astype(np.float64), LUMA_WEIGHTS, axes=([2], [0]))
    else:
        grey = img
    if img.dtype == np.uint8 and value_range is None:
        out = np.asarray(grey, dtype=np.float32) / np.float32(255.0)
    elif np.issubdtype(img.dtype, np.integer):
        if value_range is None:
            if img.dtype != np.uint16 and (img.min() < 0 or img.max() > 65535):
                raise ValueError(
                    f"{name} has integer values outside 0..65535 (dtype {img.dtype}); "
                    "give uint8 / uint16 or pass value_range"
                )
            lo, hi = float(np.min(grey)), float(np.max(grey))
        else:
            lo, hi = (float(v) for v in value_range)
        if not hi > lo:
            if value_range is not None:
                raise ValueError(f"value_range {value_range} must have hi > lo")
            return np.zeros(img.shape[:2], np.float32)  # a flat image carries no contrast
        out = (np.asarray(grey, dtype=np.float64) - lo) / (hi - lo)
        out = np.clip(out, 0.0, 1.0).astype(np.float32)
    else:
        lo_v, hi_v = float(np.min(grey)), float(np.max(grey))
        if lo_v < -1e-6 or hi_v > 1 + 1e-6:
            raise ValueError(
                f"{name} is float with values in [{lo_v:.4g}, {hi_v:.4g}]; float images must "
                "be in [0, 1]"
            )
        out = np.clip(np.asarray(grey, dtype=np.float32), 0.0, 1.0)
    return np.ascontiguousarray(out, dtype=np.float32)


def to_uint8(grey: np.ndarray) -> np.ndarray:
    """Float [0, 1] → uint8 with rounding (for saving PNGs)."""
    return np.clip(np.rint(np.asarray(grey, np.float64) * 255.0), 0, 255).astype(np.uint8)


def save_png(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save a uint8 / uint16 / float [0, 1] image as PNG atomically."""
    import io

    from PIL import Image

    from firebot._io import atomic_write_bytes

    img = np.asarray(img)
    if np.issubdtype(img.dtype, np.floating):
        img = to_uint8(img)
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return atomic_write_bytes(path, buf.getvalue())


def resize_to(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Resize an image to ``shape`` (rows, columns) with bilinear interpolation, dtype kept.

    A crude registration for pairs whose cameras differ only in resolution and share the
    field of view; real rigs need a calibrated homography.
    """
    from PIL import Image

    img = check_image(img, "image to resize")
    rows, cols = int(shape[0]), int(shape[1])
    if rows < 1 or cols < 1:
        raise ValueError(f"target shape {shape} must be positive")
    if img.dtype == np.uint8:
        return np.asarray(Image.fromarray(img).resize((cols, rows), Image.BILINEAR))
    channels = [img] if img.ndim == 2 else [img[:, :, k] for k in range(3)]
    out = [
        np.asarray(Image.fromarray(c.astype(np.float32)).resize((cols, rows), Image.BILINEAR))
        for c in channels
    ]
    res = out[0] if img.ndim == 2 else np.stack(out, axis=2)
    if np.issubdtype(img.dtype, np.integer):
        info = np.iinfo(img.dtype)
        res = np.clip(np.rint(res), info.min, info.max)
    return res.astype(img.dtype)
