"""The spectra of analysed point sets side by side, as in the paper's figures."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .figures import picture_path, save_png

__all__ = [
    "render_analysis_png",
]


def render_analysis_png(
    path: str | os.PathLike, panels, *, column_inches: float = 3.2, dpi: int = 130
) -> Path:
    """Spectra of several point sets side by side, as in the paper's figures; atomically.

    One column per set: the spectrum image (the periodogram on the square, the DDA
    spectrum on a surface), the radial mean (with, on the square, the RDF-based radial
    power of PSA and its nu_eff) and the anisotropy in dB.

    Parameters
    ----------
    path : str or path-like
        Target ``.png`` file.
    panels : sequence of (str, surfwbn.analysis.SetAnalysis)
        A title and the analysis of each set.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = picture_path(path)
    columns = max(len(panels), 1)
    figure, axes = plt.subplots(
        3, columns, figsize=(column_inches * columns, column_inches * 2.6), squeeze=False
    )
    for column, (title, result) in enumerate(panels):
        top, middle, bottom = axes[:, column]
        if result.plane is not None:
            gram = result.plane.periodogram
            extent = gram.wavenumbers[[0, -1]] / np.sqrt(result.n)
            image = gram.power.copy()
            image[len(image) // 2, len(image) // 2] = np.nan  # the DC term
            top.imshow(
                np.clip(image, 0, 4), cmap="gray", origin="lower", extent=[*extent, *extent], vmin=0, vmax=4
            )
            middle.plot(
                result.plane.periodogram_frequency,
                result.plane.periodogram_mean,
                color="0.7",
                lw=0.8,
                label="periodogram",
            )
            middle.plot(
                result.plane.radial.frequency, result.plane.radial.power, color="k", lw=1.0, label="from g(r)"
            )
            middle.axvline(
                result.plane.effective_nyquist,
                color="tab:red",
                lw=0.8,
                ls=":",
                label=f"ν_eff {result.plane.effective_nyquist:.2f}",
            )
            middle.set_xlim(0, extent[1])
            middle.legend(fontsize=6, loc="lower right")
            bottom.plot(result.plane.periodogram_frequency, result.plane.anisotropy_db, color="k", lw=0.8)
            bottom.set_xlim(0, extent[1])
            stats = f"Ω {result.plane.oscillation:.2f}"
        elif result.dda is not None:
            dda = result.dda
            extent = [dda.image_frequency[0], dda.image_frequency[-1]] * 2
            top.imshow(np.clip(dda.image, 0, 4), cmap="gray", origin="lower", extent=extent, vmin=0, vmax=4)
            middle.plot(dda.frequency, dda.radial_power, color="k", lw=1.0, label="DDA")
            middle.set_xlim(0, dda.frequency[-1])
            # the ring variance over a near-zero mean says nothing inside the hole
            shown = np.where(dda.image_mean > 0.2, dda.anisotropy_db, np.nan)
            bottom.plot(dda.ring_frequency, shown, color="k", lw=0.8)
            bottom.set_xlim(0, dda.frequency[-1])
            bottom.set_ylim(-30, 10)
            stats = f"{dda.anchors} anchors"
        else:
            top.text(
                0.5,
                0.5,
                "no spectrum\n(no sample away from the boundary)",
                ha="center",
                va="center",
                transform=top.transAxes,
                fontsize=7,
            )
            stats = ""
        top.set_title(
            f"{title}\nδ_min {result.spacing.delta_min:.2f}  δ_avg {result.spacing.delta_avg:.2f}  "
            f"Q6 {result.orientational_order:.2f}  {stats}",
            fontsize=7,
        )
        top.set_xlabel("frequency / √(N/A)", fontsize=7)
        middle.axhline(1.0, color="0.5", lw=0.5, ls="--")
        middle.set_ylim(0, 4)
        middle.set_ylabel("radial mean power", fontsize=7)
        bottom.axhline(0.0, color="0.5", lw=0.5, ls="--")
        if result.dda is None:
            bottom.set_ylim(-15, 10)
        bottom.set_ylabel("anisotropy (dB)", fontsize=7)
        bottom.set_xlabel("frequency / √(N/A)", fontsize=7)
        for axis in (top, middle, bottom):
            axis.tick_params(labelsize=6)
    figure.tight_layout()
    return save_png(figure, path, dpi=dpi)
