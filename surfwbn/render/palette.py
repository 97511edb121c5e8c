"""The colours of pictures and exported clouds: one per class, the surface's grey, the legend.

Class c takes matplotlib's ``tab10`` colour c mod 10 everywhere: in every picture, in the
viewer and in the clouds handed to other libraries (:mod:`surfwbn.convert`).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CLASS_COLOURS",
    "SURFACE_COLOUR",
    "CLOUD_COLOUR",
    "class_colours",
    "class_rgb",
    "legend_entries",
]


#: RGB colour (0-255) of each class in exported point clouds: matplotlib's ``tab10``, class c
#: taking colour c mod 10 (blue, orange, green, red, purple, brown, pink, grey, olive, cyan).
CLASS_COLOURS = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ],
    dtype=np.uint8,
)


SURFACE_COLOUR = (0.84, 0.84, 0.82)


CLOUD_COLOUR = (0.72, 0.72, 0.72)


def class_colours(classes: np.ndarray) -> np.ndarray:
    """The (n, 3) uint8 RGB colour of each sample's class (:data:`CLASS_COLOURS`)."""
    return CLASS_COLOURS[np.asarray(classes, dtype=np.int64) % len(CLASS_COLOURS)]


def class_rgb(classes: np.ndarray) -> np.ndarray:
    """The (n, 3) RGB colour in [0, 1] of each sample's class (:data:`CLASS_COLOURS`)."""
    return class_colours(classes) / 255.0


def legend_entries(classes: np.ndarray | None, n: int, noun: str = "samples") -> list[tuple[np.ndarray, str]]:
    """The legend of a picture: ``(rgb in [0, 1], "class i: count")`` per class present.

    Parameters
    ----------
    classes : (n,) int array, optional
        None for one class, whose entry reads ``"n samples"``.
    n : int
        Number of samples.
    noun : str
        What the samples are (``"objects"`` for a placement).
    """
    if classes is None:
        return [(CLASS_COLOURS[0] / 255.0, f"{n} {noun}")]
    labels, counts = np.unique(np.asarray(classes), return_counts=True)
    return [
        (CLASS_COLOURS[c % len(CLASS_COLOURS)] / 255.0, f"class {c}: {k}")
        for c, k in zip(labels.tolist(), counts.tolist(), strict=True)
    ]
