"""Reading images: RGB values in [0, 1], for densities and stippling."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = [
    "read_image",
]


def read_image(path: str | os.PathLike, *, what: str = "image") -> np.ndarray:
    """An image as RGB values in [0, 1], top row first.

    Parameters
    ----------
    path : str or path-like
        Any image matplotlib can read (PNG; JPEG with Pillow). Grayscale is repeated over
        the three channels; an alpha channel is composited onto white.
    what : str
        How errors name the file.

    Returns
    -------
    (rows, cols, 3) float array

    Raises
    ------
    FileNotFoundError, ValueError
        A missing or unreadable image.
    """
    import matplotlib.image

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    try:
        pixels = np.asarray(matplotlib.image.imread(path), dtype=np.float64)
    except Exception as error:  # matplotlib and Pillow raise many types
        raise ValueError(f"{path}: could not read an image ({type(error).__name__})") from None
    if pixels.ndim not in (2, 3) or min(pixels.shape[:2]) < 1:
        raise ValueError(f"{path}: not a 2D image (shape {pixels.shape})")
    if pixels.max() > 1:
        pixels = pixels / 255.0
    if pixels.ndim == 2:
        pixels = np.repeat(pixels[..., None], 3, axis=2)
    if pixels.shape[2] == 4:
        alpha = pixels[..., 3:]
        pixels = pixels[..., :3] * alpha + (1 - alpha)
    return np.clip(pixels[..., :3], 0.0, 1.0)
