"""Face images for the building's survivors and posters: visible + thermal pairs of one person.

A face folder is laid out like ``../shared/data/faces_rgbt``: ``visible/NAME.jpg`` and
``thermal/NAME.jpg``, the same ``NAME`` being one capture of one person in both bands.

* :func:`scan_face_folder` lists the pairs of a folder (no pixels read) and fails clearly on a
  folder with no pairs or with files that have no partner.
* :func:`default_face_catalog` is what the building uses without ``--faces``: the faces_rgbt
  *validation* subjects (``firebot.splits.is_rgbt_val_subject``), which the detector never trained
  on; when the shared data is absent, the faces a package ships (see :func:`packaged_face_catalog`).
* :func:`choose_faces` picks one image per survivor, each from a different subject, preferring the
  frontal images of the pose set (``S-TD-A-4``, then ``-3``, ``-5``: looking at subjects 5 and 10,
  k = 3, 4, 5 face the camera, the others turn the head by up to about 90°).
* :meth:`FaceCatalog.load` reads one pair: visible (H, W, 3) uint8, thermal (H, W) float32 in
  [0, 1] (grey value of the thermal JPEG).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firebot.splits import default_data_root, is_rgbt_val_subject, rgbt_subject

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
FRONTAL_POSE_SUFFIXES = ("-TD-A-4", "-TD-A-3", "-TD-A-5")
"""faces_rgbt pose-set images that face the camera, best first (checked by eye on subjects 5, 10)."""
PACKAGED_FACE_SIZE = 128
"""Side of the packaged fallback faces after resizing, px (faces_rgbt's size)."""

SKIN_TEMPERATURE_C = 34.0
"""Facial skin surface temperature, °C (forehead 34–35 °C in thermography of resting adults)."""
SYNTHETIC_FACE_RANGE_C = (24.0, 37.0)
"""°C at grey 0 and 1 of every face thermal texture (faces_rgbt's background reads near room
temperature, the inner canthi and forehead near core temperature)."""


@dataclass(frozen=True)
class FacePair:
    """One person's face in both bands, same size."""

    name: str
    subject: str
    visible: np.ndarray
    """(H, W, 3) uint8 RGB."""
    thermal: np.ndarray
    """(H, W) float32 grey in [0, 1]; 0 ↔ ``SYNTHETIC_FACE_RANGE_C[0]``, 1 ↔ ``[1]``."""


@dataclass(frozen=True)
class FaceCatalog:
    """The faces available to a building: names, their subjects, and where the pixels come from."""

    source: str
    """``faces_rgbt_val`` (the default), ``folder:<path>`` (``--faces``) or ``packaged``."""
    names: tuple[str, ...]
    subjects: tuple[str, ...]
    """Subject of each name (one person), same order as ``names``."""
    root: Path | None = None
    """Folder holding ``visible/`` and ``thermal/``; None for the packaged faces."""
    suffixes: tuple[str, ...] = ()
    """File suffix of each name (``.jpg``), same order as ``names``; empty for packaged faces."""

    def load(self, name: str) -> FacePair:
        """Read one pair; an unreadable image or a size mismatch is a ``ValueError`` naming the file."""
        if name not in self.names:
            raise ValueError(f"face {name!r} is not in the {self.source} catalog")
        index = self.names.index(name)
        if self.root is None:
            visible, thermal = _packaged_faces()[name]
            return FacePair(name, self.subjects[index], visible, thermal)
        suffix = self.suffixes[index]
        visible = _read_image(self.root / "visible" / f"{name}{suffix}", grey=False)
        thermal = _read_image(self.root / "thermal" / f"{name}{suffix}", grey=True)
        if visible.shape[:2] != thermal.shape:
            raise ValueError(
                f"face {name!r}: visible image is {visible.shape[0]}×{visible.shape[1]} but thermal "
                f"is {thermal.shape[0]}×{thermal.shape[1]}; a pair must have one size"
            )
        return FacePair(name, self.subjects[index], visible, thermal.astype(np.float32) / 255.0)


def _read_image(path: Path, grey: bool) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return np.asarray(image.convert("L" if grey else "RGB"))
    except (UnidentifiedImageError, OSError) as error:
        raise ValueError(f"cannot read face image {str(path)!r}: {error}") from error


def _subject_of(name: str) -> str:
    """faces_rgbt subject number when the name follows ``S-...``, else the name itself."""
    try:
        return str(rgbt_subject(name))
    except ValueError:
        return name


def scan_face_folder(root: str | Path, validation_only: bool = False) -> FaceCatalog:
    """The visible/thermal pairs in ``root`` (``visible/NAME.jpg`` + ``thermal/NAME.jpg``).

    ``validation_only`` keeps the faces_rgbt validation subjects only (the default catalog's rule).
    """
    root = Path(root)
    visible_dir, thermal_dir = root / "visible", root / "thermal"
    for folder in (visible_dir, thermal_dir):
        if not folder.is_dir():
            raise ValueError(
                f"face folder {str(root)!r} has no {folder.name}/ subfolder; expected "
                "visible/NAME.jpg and thermal/NAME.jpg pairs"
            )

    def images(folder: Path) -> dict[str, str]:
        return {
            p.stem: p.suffix
            for p in sorted(folder.iterdir())
            if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
        }

    visible, thermal = images(visible_dir), images(thermal_dir)
    unpaired = sorted(
        [f"visible/{n}{s}" for n, s in visible.items() if n not in thermal]
        + [f"thermal/{n}{s}" for n, s in thermal.items() if n not in visible]
    )
    if unpaired:
        shown = ", ".join(unpaired[:5]) + (f" and {len(unpaired) - 5} more" if len(unpaired) > 5 else "")
        raise ValueError(
            f"face folder {str(root)!r} has unpaired images (no file of the same name in the other "
            f"band): {shown}"
        )
    names = sorted(visible)
    if validation_only:
        names = [n for n in names if _is_rgbt_val_name(n)]
    if not names:
        raise ValueError(
            f"face folder {str(root)!r} has no visible/thermal image pairs"
            + (" of validation subjects" if validation_only else "")
        )
    return FaceCatalog(
        source="faces_rgbt_val" if validation_only else f"folder:{root}",
        names=tuple(names),
        subjects=tuple(_subject_of(n) for n in names),
        root=root,
        suffixes=tuple(visible[n] for n in names),
    )


def _is_rgbt_val_name(name: str) -> bool:
    try:
        return is_rgbt_val_subject(rgbt_subject(name))
    except ValueError:
        return False


@functools.lru_cache(maxsize=4)
def default_face_catalog(data_root: str | None = None) -> FaceCatalog:
    """faces_rgbt validation subjects from the shared data; the packaged faces when it is absent."""
    root = Path(data_root) if data_root is not None else default_data_root()
    folder = root / "faces_rgbt"
    if (folder / "visible").is_dir() and (folder / "thermal").is_dir():
        return scan_face_folder(folder, validation_only=True)
    return packaged_face_catalog()


# ------------------------------------------------------------------ packaged fallback faces
def synthesize_thermal_face(grey: np.ndarray) -> np.ndarray:
    """A plausible thermal face (H, W) float32 in [0, 1] from a grey visible face (H, W) in [0, 1].

    Temperature model (°C, mapped to grey through ``SYNTHETIC_FACE_RANGE_C``): background at
    24; inside an ellipse covering the face, skin at ``SKIN_TEMPERATURE_C`` (34), forehead and eye
    region +1.5 (near core temperature), nose tip and cheeks −2 (poorer perfusion), dark visible
    pixels inside the face (hair, brows) −4 (hair insulates). Smooth edges, so no hard rim.
    """
    from scipy.ndimage import gaussian_filter

    grey = np.asarray(grey, dtype=np.float32)
    rows, cols = grey.shape
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float32)
    yn = (y - 0.52 * rows) / (0.46 * rows)  # (H, W) ellipse-normalised, face centre slightly low
    xn = (x - 0.5 * cols) / (0.36 * cols)
    face = gaussian_filter((xn**2 + yn**2 <= 1.0).astype(np.float32), sigma=rows / 40)
    forehead_eyes = np.exp(-(((yn + 0.35) / 0.25) ** 2)) * (np.abs(xn) < 0.8)
    nose_cheeks = np.exp(-((yn - 0.15) ** 2 / 0.04)) * np.exp(-(xn**2) / 0.5)
    hair = np.clip((0.3 - grey) / 0.3, 0.0, 1.0)
    skin_c = SKIN_TEMPERATURE_C + 1.5 * forehead_eyes - 2.0 * nose_cheeks - 4.0 * hair
    low, high = SYNTHETIC_FACE_RANGE_C
    celsius = low + face * (skin_c - low)
    return np.clip((celsius - low) / (high - low), 0.0, 1.0).astype(np.float32)


@functools.lru_cache(maxsize=1)
def _packaged_faces() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Name → (visible (128, 128, 3) uint8, thermal (128, 128) float32) from scikit-image's data.

    ``astronaut`` is cropped to Eileen Collins' face (rows 20–200, columns 140–320 of 512×512);
    the 100 ``lfw_subset`` faces are 25×25 grey and are *upscaled* fivefold, so they are blurry.
    """
    import cv2
    from skimage import data as skdata

    size = PACKAGED_FACE_SIZE
    faces: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    crop = skdata.astronaut()[20:200, 140:320]
    visible = cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA)
    grey = visible.mean(axis=2).astype(np.float32) / 255.0
    faces["astronaut"] = (visible, synthesize_thermal_face(grey))
    lfw = skdata.lfw_subset()[:100]  # the first 100 are faces, the last 100 are not
    for index, small in enumerate(lfw):
        grey = cv2.resize(small.astype(np.float32), (size, size), interpolation=cv2.INTER_CUBIC)
        grey = np.clip(grey, 0.0, 1.0)
        visible = np.repeat((grey * 255).round().astype(np.uint8)[..., None], 3, axis=2)
        faces[f"lfw_{index:03d}"] = (visible, synthesize_thermal_face(grey))
    return faces


def packaged_face_catalog() -> FaceCatalog:
    """The fallback faces (no shared data): scikit-image's astronaut + 100 upscaled LFW faces."""
    names = tuple(_packaged_faces())
    return FaceCatalog(source="packaged", names=names, subjects=names)


def choose_faces(catalog: FaceCatalog, count: int, rng: np.random.Generator) -> list[str]:
    """``count`` face names, each of a different subject, the most frontal image per subject.

    Fails when the catalog has fewer subjects than faces asked for (one person must not appear as
    two survivors).
    """
    best: dict[str, str] = {}
    for name, subject in zip(catalog.names, catalog.subjects, strict=True):
        if subject not in best or _frontal_rank(name) < _frontal_rank(best[subject]):
            best[subject] = name
    subjects = sorted(best)
    if count > len(subjects):
        raise ValueError(
            f"{catalog.source} faces have {len(subjects)} subject(s) but the building needs "
            f"{count} different faces; give a --faces folder with more people"
        )
    picked = rng.choice(len(subjects), size=count, replace=False)
    return [best[subjects[i]] for i in picked]


def _frontal_rank(name: str) -> int:
    for rank, suffix in enumerate(FRONTAL_POSE_SUFFIXES):
        if name.endswith(suffix):
            return rank
    return len(FRONTAL_POSE_SUFFIXES)


def face_subjects(catalog: FaceCatalog, names: Sequence[str]) -> list[str]:
    """Subject of each of ``names``."""
    return [catalog.subjects[catalog.names.index(n)] for n in names]
