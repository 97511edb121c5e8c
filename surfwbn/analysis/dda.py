"""Differential domain analysis (DDA) of samples on a surface (Wei & Wang 2011; pure, no plotting).

The spectrum of the differentials s_j - s_i, taken in each sample's tangent plane over a
local neighbourhood, optionally rescaled by the local sample density (adaptive sampling).
Frequencies are relative to sqrt(N / A), as in :mod:`.plane_spectrum`, so that the
blue-noise ring sits near 1 for any N and any area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import j0

from .._geometry import tangent_frames
from .plane_spectrum import blackman, ring_statistics

__all__ = ["DifferentialSpectrum", "differential_spectrum"]


@dataclass(frozen=True)
class DifferentialSpectrum:
    """Differential domain analysis (DDA) of samples on a surface.

    Attributes
    ----------
    frequency : (n_f,) float array
        Radial frequencies, relative to sqrt(N / A).
    radial_power : (n_f,) float array
        Radial mean of the DDA spectrum (1 for white noise).
    image : (n_i, n_i) float array
        The 2D DDA spectrum on the tangent planes' (t1, t2) frequencies.
    image_frequency : (n_i,) float array
        Frequencies along each image axis, relative to sqrt(N / A).
    ring_frequency, image_mean, anisotropy_db : (n_r,) float arrays
        Ring centres, radial mean and anisotropy (dB) of the image. The image is smooth
        (the window averages over about 1 / window of a frequency unit), so its anisotropy
        lies far below the 0 dB of a single periodogram; compare it between sets only.
    anchors : int
        Samples whose neighbourhoods were used.
    neighbours : float
        Mean number of differentials per anchor.
    window : float
        Neighbourhood radius, in units of the hexagonal spacing d_hex.
    """

    frequency: np.ndarray
    radial_power: np.ndarray
    image: np.ndarray
    image_frequency: np.ndarray
    ring_frequency: np.ndarray
    image_mean: np.ndarray
    anisotropy_db: np.ndarray
    anchors: int
    neighbours: float
    window: float


def _differentials(anchor_points, anchor_normals, scale, points, normals, unit, radius, *, same, chunk=2048):
    """Tangent-plane differentials from each anchor to the points within ``radius`` (units of ``unit``).

    Returns (uv, anchor, target): the differentials, shape (m, 2), and their ends.
    """
    # t1 along x projected: a flat mesh in the x-y plane has its image lined up with the 2D spectrum
    t1, t2 = tangent_frames(anchor_normals, reference="x")
    tree = cKDTree(points)
    out_uv, out_anchor, out_target = [], [], []
    for start in range(0, len(anchor_points), chunk):
        rows = np.arange(start, min(start + chunk, len(anchor_points)))
        reach = radius * unit / scale[rows].min()
        pairs = cKDTree(anchor_points[rows]).sparse_distance_matrix(tree, reach, output_type="ndarray")
        i, j, chord = rows[pairs["i"]], pairs["j"], pairs["v"]
        keep = np.sum(anchor_normals[i] * normals[j], axis=1) > 0.5  # not across a thin part
        if same is not None:
            keep &= same[i] != j
        i, j, chord = i[keep], j[keep], chord[keep]
        delta = points[j] - anchor_points[i]
        uv = np.column_stack([np.sum(delta * t1[i], axis=1), np.sum(delta * t2[i], axis=1)])
        length = np.linalg.norm(uv, axis=1)
        # direction in the tangent plane, length of the chord (a cap of chord radius c on a
        # sphere has area pi c^2 exactly, so chord lengths keep the density of neighbours)
        uv *= (chord * scale[i] / unit / np.maximum(length, 1e-300))[:, None]
        inside = np.hypot(uv[:, 0], uv[:, 1]) < radius
        out_uv.append(uv[inside])
        out_anchor.append(i[inside])
        out_target.append(j[inside])
    return np.concatenate(out_uv), np.concatenate(out_anchor), np.concatenate(out_target)


def _window_transform(frequency: np.ndarray, radius: float, steps: int = 4000) -> np.ndarray:
    # 2D Fourier transform of the radial window, 2 pi int_0^R w(r) J0(2 pi nu r) r dr
    r = (np.arange(steps) + 0.5) * radius / steps
    weights = blackman(r, radius) * r * (2 * np.pi * radius / steps)
    out = np.empty(len(frequency))
    for start in range(0, len(frequency), 512):
        block = frequency[start : start + 512, None]
        out[start : start + 512] = j0(2 * np.pi * block * r[None, :]) @ weights
    return out


def differential_spectrum(
    points: np.ndarray,
    normals: np.ndarray,
    area: float,
    *,
    density: np.ndarray | None = None,
    anchors: np.ndarray | None = None,
    window: float = 6.0,
    max_frequency: float = 2.5,
    image_pixels: int = 129,
    reference: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    reference_anchors: int = 500,
) -> DifferentialSpectrum:
    """DDA spectrum of samples on a surface (Wei & Wang 2011).

    For each anchor s_i and each sample s_j within the window, the differential
    d_ij is s_j - s_i expressed in s_i's tangent frame (its direction projected, its
    length the chord), scaled by sqrt(rho_i / mean rho) for adaptive sampling, and in
    units of sqrt(A / N). Then

    .. math::

        P(f) = 1 + \\frac{1}{N_a} \\sum_i \\sum_j w(|d_{ij}|) \\cos(2 \\pi f \\cdot d_{ij})
        - \\frac{N - 1}{N} \\hat w(f)

    with w the Blackman window of radius ``window`` d_hex and hat w its Fourier
    transform: the last term removes what a uniform random set would contribute, so
    white noise gives P = 1 and blue noise a low-frequency hole and a peak near 1. The
    radial mean uses J0 in place of the cosine (its angular mean); the image deposits the
    windowed differentials bilinearly on a grid and takes its FFT, divided by the
    deposit's own transform.

    Parameters
    ----------
    points : (N, 3) float array
        Samples on the surface.
    normals : (N, 3) float array
        Unit surface normals at the samples.
    area : float
        Area of the surface.
    density : (N,) float array, optional
        Target density at each sample (any scale) for adaptive sampling; the
        differentials are rescaled to unit mean density. Uniform when omitted.
    anchors : (N,) bool array, optional
        Samples whose neighbourhoods are used (e.g. those farther than the window from a
        boundary); all by default. Every sample is a neighbour.
    window : float
        Neighbourhood radius in units of d_hex = sqrt(2 A / (sqrt(3) N)).
    max_frequency : float
        Largest frequency, relative to sqrt(N / A).
    image_pixels : int
        Pixels along each side of the image.
    reference : (points (m, 3), normals (m, 3), areas (m,)[, density (m,)]), optional
        A fine partition of the surface (m >> N). The background term is then measured,
        not assumed flat: the same differentials taken from a subset of the anchors to
        the pieces, each weighted by the samples it should hold, (N - 1) times its area
        over A (times rho / mean rho with ``density``, which then needs the fourth array,
        the density on the pieces). This is what white noise contributes on this surface,
        near its boundary and where it curves, so it stays at 1 there too.
    reference_anchors : int
        At most this many anchors (evenly spread over the list) measure the background.

    Returns
    -------
    DifferentialSpectrum
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    n = len(points)
    if density is None:
        scale = np.ones(n)
    else:
        density = np.asarray(density, dtype=np.float64)
        if density.shape != (n,) or not np.all(np.isfinite(density)) or np.any(density <= 0):
            raise ValueError(f"density must be {n} positive finite values, one per sample")
        # the expected sample density at s_i is N rho_i / int rho dA, and
        # int rho dA = A / mean_i(1 / rho_i) (the samples follow rho)
        scale = np.sqrt(density * np.mean(1.0 / density))
    anchors = np.ones(n, dtype=bool) if anchors is None else np.asarray(anchors, dtype=bool)
    if not anchors.any():
        raise ValueError("no anchor samples: every sample is within the window of a boundary")
    radius = window * np.sqrt(2.0 / np.sqrt(3.0))  # window d_hex in units of sqrt(A / N)
    unit = np.sqrt(area / n)
    rows = np.flatnonzero(anchors)
    uv, _, _ = _differentials(
        points[rows], normals[rows], scale[rows], points, normals, unit, radius, same=rows
    )
    count = len(rows)
    background = (n - 1) / n
    measured = reference is not None and (density is None or len(reference) == 4)
    if measured:
        ref_points, ref_normals, ref_areas = (np.asarray(a, dtype=np.float64) for a in reference[:3])
        ref_normals = ref_normals / np.linalg.norm(ref_normals, axis=1, keepdims=True)
        pick = rows[np.linspace(0, count - 1, min(count, reference_anchors)).round().astype(np.int64)]
        ref_uv, _, target = _differentials(
            points[pick], normals[pick], scale[pick], ref_points, ref_normals, unit, radius, same=None
        )
        ref_length = np.hypot(ref_uv[:, 0], ref_uv[:, 1])
        # expected samples on each piece: (N - 1) rho area / int rho dA
        ref_mass = ref_areas[target] * (n - 1) / area
        if density is not None:
            ref_mass *= np.asarray(reference[3], dtype=np.float64)[target] * np.mean(1.0 / density)

    # radial mean: histogram of lengths, Hankel transform (J0 is the angular mean of cos)
    length = np.hypot(uv[:, 0], uv[:, 1])
    bins = 2000
    dr = radius / bins
    histogram = np.bincount(np.minimum((length / dr).astype(np.int64), bins - 1), minlength=bins)
    r = (np.arange(bins) + 0.5) * dr
    frequency = np.linspace(0.0, max_frequency, 251)
    kernel = j0(2 * np.pi * frequency[:, None] * r[None, :]) * blackman(r, radius)[None, :]
    if measured:
        ref_histogram = np.bincount(
            np.minimum((ref_length / dr).astype(np.int64), bins - 1), weights=ref_mass, minlength=bins
        )
        flat = kernel @ ref_histogram / len(pick)
    else:
        flat = background * _window_transform(frequency, radius)
    radial = 1.0 + kernel @ histogram / count - flat

    # image: bilinear deposit of the windowed differentials, FFT, deconvolution
    h = 1.0 / (4.0 * max_frequency)  # grid step: the image reaches half the grid's Nyquist
    half = max((image_pixels - 1) // 2, 2)
    stride = int(np.ceil(1.05 * 2 * radius / h / (4 * half)))  # the grid must hold the window
    size = 4 * half * stride
    weights = blackman(length, radius)
    gx, gy = uv[:, 0] / h + size / 2, uv[:, 1] / h + size / 2
    x0, y0 = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    fx, fy = gx - x0, gy - y0
    grid = np.zeros(size * size)
    corners = ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy))
    for dx, dy, share in corners:
        grid += np.bincount((y0 + dy) * size + (x0 + dx), weights=weights * share, minlength=size * size)
    spectrum = np.fft.fftshift(np.fft.fft2(np.fft.ifftshift(grid.reshape(size, size)))).real
    axis = (np.arange(size) - size // 2) / (size * h)
    deposit = np.sinc(axis * h) ** 2
    spectrum /= deposit[:, None] * deposit[None, :]
    pixels = size // 2 + stride * np.arange(-half, half + 1)
    axis_image = axis[pixels]
    fxx, fyy = np.meshgrid(axis_image, axis_image)
    radius_image = np.hypot(fxx, fyy)
    image = 1.0 + spectrum[np.ix_(pixels, pixels)] / count
    image -= np.interp(radius_image, frequency, flat)
    ring_width = float(axis_image[1] - axis_image[0])
    rings, mean, anisotropy = ring_statistics(
        image[radius_image > 0],
        radius_image[radius_image > 0],
        ring_width,
        count=int(max_frequency / ring_width),
    )
    return DifferentialSpectrum(
        frequency=frequency,
        radial_power=radial,
        image=image,
        image_frequency=axis_image,
        ring_frequency=rings,
        image_mean=mean,
        anisotropy_db=anisotropy,
        anchors=count,
        neighbours=float(len(uv) / count),
        window=float(window),
    )
