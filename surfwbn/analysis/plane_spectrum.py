"""PSA-style spectral analysis of planar point sets on the unit torus (pure, no plotting).

Following Schlomer & Deussen 2011 and Heck, Schlomer & Deussen 2013: the radial distribution
function g(r) turned into the radial power spectrum by a Hankel transform with a Blackman
window, the effective Nyquist frequency nu_eff and the oscillation Omega computed from it
exactly as the PSA tool does, and the plain periodogram (its image, radial mean and
anisotropy).

Frequencies are reported relative to sqrt(N / A) (on the unit square: nu / sqrt(N)), so
that the blue-noise ring sits near 1 for any N and any area; a hexagonal lattice has its
first peak at sqrt(2 / sqrt(3)) = 1.0746.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import j0

__all__ = [
    "blackman",
    "RadialDistribution",
    "radial_distribution_torus",
    "RadialPower",
    "radial_power",
    "effective_nyquist",
    "oscillation",
    "Periodogram",
    "periodogram",
    "ring_statistics",
    "PlaneSpectrum",
    "plane_spectrum",
    "low_frequency_power",
]

#: Bins per sqrt(N) of the PSA tool: its RDF and radial power use 100 sqrt(N) bins over
#: [0, 0.5] and [0, N / 2].
_PSA_BINS = 100.0
#: PSA's Blackman window reaches at most this far (half the torus times 0.5).
_PSA_MAX_WINDOW = 0.25


def blackman(r: np.ndarray, radius: float | np.ndarray) -> np.ndarray:
    """Radial Blackman window, 1 at r = 0 and 0 from r = radius on.

    .. math:: w(r) = 0.42 + 0.5 \\cos(\\pi r / R) + 0.08 \\cos(2 \\pi r / R), \\quad r < R

    (the PSA tool's code uses 0.43 for the constant, which leaves w(R) = 0.01; the
    published window is the standard one used here).
    """
    r = np.asarray(r, dtype=np.float64)
    x = np.pi * r / radius
    return np.where(r < radius, 0.42 + 0.5 * np.cos(x) + 0.08 * np.cos(2 * x), 0.0)


@dataclass(frozen=True)
class RadialDistribution:
    """Radial distribution function of a point set on the unit torus.

    Attributes
    ----------
    r : (n_bins,) float array
        Bin centres, in units of the torus side.
    g : (n_bins,) float array
        Pairs per bin over the pairs a uniform random set would put there; 1 for random
        points, 0 below the smallest distance.
    dr : float
        Bin width.
    n : int
        Number of points.
    """

    r: np.ndarray
    g: np.ndarray
    dr: float
    n: int


def _torus_pair_distances(points_2d: np.ndarray, radius: float, chunk: int = 1024):
    tree = cKDTree(points_2d, boxsize=1.0)
    for start in range(0, len(points_2d), chunk):
        sub = cKDTree(points_2d[start : start + chunk], boxsize=1.0)
        pairs = sub.sparse_distance_matrix(tree, radius, output_type="ndarray")
        keep = pairs["i"] + start < pairs["j"]  # each unordered pair once, no self pairs
        yield pairs["v"][keep]


def radial_distribution_torus(points_2d: np.ndarray, *, r_max: float = _PSA_MAX_WINDOW) -> RadialDistribution:
    """Radial distribution function g(r) on the unit torus, binned as the PSA tool bins it.

    .. math:: g(r_b) = \\frac{\\#\\{\\text{pairs with } |x_i - x_j| \\in \\text{bin } b\\}}
              {\\tfrac12 N (N - 1) \\, \\pi ((b + 1)^2 - b^2) \\, \\Delta r^2}

    with toroidal distances and bins of width Delta r = 1 / (200 sqrt(N)).

    Parameters
    ----------
    points_2d : (N, 2) float array
        Points in [0, 1)^2 (wrapped onto the torus).
    r_max : float
        Largest distance binned (the PSA window never reaches beyond 0.25).

    Returns
    -------
    RadialDistribution
    """
    points_2d = np.mod(np.asarray(points_2d, dtype=np.float64)[:, :2], 1.0)
    n = len(points_2d)
    dr = 0.5 / (_PSA_BINS * np.sqrt(n))
    bins = int(np.ceil(r_max / dr))
    counts = np.zeros(bins)
    for distances in _torus_pair_distances(points_2d, bins * dr):
        counts += np.bincount(np.minimum((distances / dr).astype(np.int64), bins - 1), minlength=bins)
    index = np.arange(bins)
    expected = n * (n - 1) / 2 * np.pi * dr * dr * (2 * index + 1)
    return RadialDistribution(r=(index + 0.5) * dr, g=counts / expected, dr=float(dr), n=n)


@dataclass(frozen=True)
class RadialPower:
    """Radial power spectrum P(nu) on a grid of frequencies.

    Attributes
    ----------
    frequency : (n_f,) float array
        nu / sqrt(N / A) (on the unit torus: nu / sqrt(N)).
    power : (n_f,) float array
        1 for white noise at every frequency.
    n : int
        Number of points.
    """

    frequency: np.ndarray
    power: np.ndarray
    n: int


def _psa_window_radius(nu: np.ndarray, n: int) -> np.ndarray:
    # PSA widens the window with the frequency: 0.5 * clamp(4 nu / sqrt(N), 0.2, 0.5)
    return 0.5 * np.clip(4.0 * nu / np.sqrt(n), 0.2, 0.5)


def radial_power(
    rdf: RadialDistribution, *, max_frequency: float = 8.0, window_radius: float | None = None
) -> RadialPower:
    """Radial power spectrum from the radial distribution function (Hankel transform).

    .. math::

        P(\\nu) = \\Big| 1 + 2 \\pi N \\int_0^{R(\\nu)} (g(r) - 1) \\, J_0(2 \\pi \\nu r)
        \\, r \\, w(r; R(\\nu)) \\, dr \\Big|

    with w the Blackman window (:func:`blackman`) and R(nu) = 0.5 clamp(4 nu / sqrt(N),
    0.2, 0.5) as in the PSA tool (Heck, Schlomer & Deussen 2013, Eq. 6 and their code),
    evaluated with the midpoint rule on the bins of ``rdf`` at frequencies nu = k sqrt(N) /
    200 (PSA's bin width).

    Parameters
    ----------
    rdf : RadialDistribution
    max_frequency : float
        Largest frequency, relative to sqrt(N) (capped at PSA's N / 2).
    window_radius : float, optional
        A fixed window radius (in units of the torus side, at most the RDF's range)
        instead of PSA's R(nu), e.g. to compare with a DDA of the same window.

    Returns
    -------
    RadialPower
    """
    n = rdf.n
    root = np.sqrt(n)
    step = root / (2 * _PSA_BINS)
    top = min(max_frequency * root, 0.5 * n)
    nu = np.arange(int(np.floor(top / step)) + 1) * step
    excess = (rdf.g - 1.0) * rdf.r * rdf.dr
    power = np.empty_like(nu)
    for start in range(0, len(nu), 256):
        block = nu[start : start + 256, None]
        reach = _psa_window_radius(block, n) if window_radius is None else window_radius
        window = blackman(rdf.r[None, :], reach)
        integral = (j0(2 * np.pi * block * rdf.r[None, :]) * window) @ excess
        power[start : start + 256] = np.abs(1.0 + 2 * np.pi * n * integral)
    return RadialPower(frequency=nu / root, power=power, n=n)


def _cumulative_disk_mean(frequency: np.ndarray, power: np.ndarray) -> np.ndarray:
    # C(nu) = (2 / nu^2) int_0^nu P(t) t dt, the mean power over the disk of radius nu
    integrand = power * frequency
    cumulative = np.concatenate(
        [[0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(frequency))]
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = 2 * cumulative / frequency**2
    mean[0] = power[0]
    return mean


def effective_nyquist(spectrum: RadialPower) -> float:
    """Effective Nyquist frequency nu_eff (Heck, Schlomer & Deussen 2013, Section 4.2).

    With C(nu) the mean power over the disk of radius nu, start at nu = sqrt(N) / 2, find
    the first nu_i with C(nu_i) > 0.5, walk down to the largest nu_j <= nu_i with
    C(nu_j) < 0.1, and report nu_j / sqrt(N) (PSA prints its nu_j / 2 times 2 / sqrt(N)).
    0 when C never drops below 0.1 (white noise).

    Known values (derivation in the tests): a hexagonal lattice, whose power sits in six
    peaks at 1.0746 sqrt(N), gives the frequency at which the windowed first peak makes
    C reach 0.1: 0.965 for N = 780, from the sum over the lattice's rings; uniform random
    points (E P = 1, so C stays near 1) give 0.
    """
    frequency, mean = spectrum.frequency, _cumulative_disk_mean(spectrum.frequency, spectrum.power)
    start = int(np.searchsorted(frequency, 0.5))
    low = np.flatnonzero(mean[1:] < 0.1) + 1
    for i in np.flatnonzero(mean[start:] > 0.5) + start:
        below = low[low <= i]
        if len(below):
            return float(frequency[below[-1]])
    return 0.0


def oscillation(spectrum: RadialPower) -> float:
    """Oscillation Omega of the radial power (Heck, Schlomer & Deussen 2013, Section 4.3).

    .. math::

        \\Omega = 10 \\sqrt{\\frac{\\int_{\\nu_o}^{\\nu_1} (P(\\nu) - 1)^2 \\, 2 \\pi \\nu \\, d\\nu}
        {\\pi (\\nu_1^2 - \\nu_o^2)}}, \\qquad \\nu_1 = \\nu_o + 5 \\sqrt N

    with nu_o the frequency at which the running maximum of P first reaches 0.98 (the
    annulus is cut at the largest frequency computed, as PSA cuts it at N / 2). 10 times
    the area-weighted RMS deviation from white noise beyond the first rise.
    """
    frequency, power = spectrum.frequency, spectrum.power
    reached = np.flatnonzero(np.maximum.accumulate(power) >= 0.98)
    first = int(reached[0]) if len(reached) else len(power) - 1
    top = min(frequency[first] + 5.0, frequency[-1])
    inside = (frequency >= frequency[first]) & (frequency <= top)
    nu, deviation = frequency[inside], (power[inside] - 1.0) ** 2 * frequency[inside]
    if len(nu) < 2:
        return 0.0
    integral = float(np.sum(0.5 * (deviation[1:] + deviation[:-1]) * np.diff(nu)))
    return float(10.0 * np.sqrt(2 * integral / (nu[-1] ** 2 - nu[0] ** 2)))


@dataclass(frozen=True)
class Periodogram:
    """The periodogram of a point set of the unit square at integer frequencies.

    .. math:: P(k) = \\frac{1}{N} \\Big| \\sum_i e^{-2 \\pi i \\, k \\cdot x_i} \\Big|^2,
              \\quad k \\in \\{-K, \\dots, K\\}^2

    Attributes
    ----------
    wavenumbers : (2K + 1,) int array
        -K .. K, along each axis.
    power : (2K + 1, 2K + 1) float array
        P at (k_y, k_x) (rows are k_y); N at k = 0.
    n : int
    """

    wavenumbers: np.ndarray
    power: np.ndarray
    n: int


def periodogram(points_2d: np.ndarray, *, max_frequency: float = 2.0, chunk: int = 2048) -> Periodogram:
    """Exact periodogram (Schlomer & Deussen 2011) for |k_x|, |k_y| <= max_frequency sqrt(N).

    The exponentials factor along the axes, so the (2K + 1)^2 sums are one matrix product
    of the (N, 2K + 1) tables e^{-2 pi i k x} and e^{-2 pi i k y}.

    Parameters
    ----------
    points_2d : (N, 2) float array
        Points in the unit square.
    max_frequency : float
        Half-width of the frequency window relative to sqrt(N).

    Returns
    -------
    Periodogram
    """
    points_2d = np.asarray(points_2d, dtype=np.float64)[:, :2]
    n = len(points_2d)
    k = np.arange(-int(np.ceil(max_frequency * np.sqrt(n))), int(np.ceil(max_frequency * np.sqrt(n))) + 1)
    total = np.zeros((len(k), len(k)), dtype=np.complex128)
    for start in range(0, n, chunk):
        block = points_2d[start : start + chunk]
        ex = np.exp(-2j * np.pi * np.outer(block[:, 0], k))
        ey = np.exp(-2j * np.pi * np.outer(block[:, 1], k))
        total += ey.T @ ex
    return Periodogram(wavenumbers=k, power=np.abs(total) ** 2 / n, n=n)


def ring_statistics(
    power: np.ndarray, radius: np.ndarray, width: float, *, count: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radial mean and anisotropy of a 2D spectrum over rings (Schlomer & Deussen 2011).

    The anisotropy is the variance within the ring over the squared mean, in decibels:
    0 dB for the periodogram of a single white-noise set (exponentially distributed
    values), lower for isotropic sets averaged over several realisations.

    Parameters
    ----------
    power : (...) float array
    radius : (...) float array
        Frequency of each entry of ``power``.
    width : float
        Ring width.
    count : int, optional
        Number of rings (the largest radius decides by default).

    Returns
    -------
    centres, mean, anisotropy_db : (n_rings,) float arrays
        NaN where a ring holds fewer than two values.
    """
    index = (np.asarray(radius).ravel() / width).astype(np.int64)
    values = np.asarray(power, dtype=np.float64).ravel()
    rings = int(index.max()) + 1 if count is None else count
    keep = index < rings
    index, values = index[keep], values[keep]
    number = np.bincount(index, minlength=rings).astype(np.float64)
    total = np.bincount(index, weights=values, minlength=rings)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = total / number
        squares = np.bincount(index, weights=(values - mean[index]) ** 2, minlength=rings)
        variance = squares / (number - 1)
        anisotropy = 10 * np.log10(variance / mean**2)
    mean[number < 1] = np.nan
    anisotropy[number < 2] = np.nan
    return (np.arange(rings) + 0.5) * width, mean, anisotropy


@dataclass(frozen=True)
class PlaneSpectrum:
    """PSA-style spectral analysis of a point set of the unit square (as a torus).

    Attributes
    ----------
    n : int
    radial : RadialPower
        From the radial distribution function (Hankel transform, Blackman window).
    effective_nyquist, oscillation : float
        nu_eff (relative to sqrt(N)) and Omega of ``radial``.
    periodogram : Periodogram
        The plain periodogram, for the image.
    periodogram_frequency, periodogram_mean, anisotropy_db : (n_rings,) float arrays
        Ring centres (relative to sqrt(N)), radial mean and anisotropy of the periodogram
        over rings one integer frequency wide; the DC term is left out.
    """

    n: int
    radial: RadialPower
    effective_nyquist: float
    oscillation: float
    periodogram: Periodogram
    periodogram_frequency: np.ndarray
    periodogram_mean: np.ndarray
    anisotropy_db: np.ndarray


def plane_spectrum(points_2d: np.ndarray, *, image_frequency: float = 2.0) -> PlaneSpectrum:
    """Radial power, nu_eff, Omega, periodogram and anisotropy of a point set in [0, 1]^2.

    Distances are toroidal, as in the PSA tool; a set made for the square (not periodic)
    gets a few spurious pairs across the border, which shows as a slight excess at low
    frequencies.

    Parameters
    ----------
    points_2d : (N, 2) float array
    image_frequency : float
        Half-width of the periodogram, relative to sqrt(N).

    Returns
    -------
    PlaneSpectrum

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> s = plane_spectrum(rng.random((256, 2)))
    >>> s.effective_nyquist, bool(abs(np.median(s.radial.power) - 1) < 0.1)
    (0.0, True)
    """
    points_2d = np.asarray(points_2d, dtype=np.float64)[:, :2]
    n = len(points_2d)
    radial = radial_power(radial_distribution_torus(points_2d))
    gram = periodogram(points_2d, max_frequency=image_frequency)
    kx, ky = np.meshgrid(gram.wavenumbers, gram.wavenumbers)
    radius = np.hypot(kx, ky)
    not_dc = radius > 0
    rings = int(gram.wavenumbers[-1])
    centres, mean, anisotropy = ring_statistics(gram.power[not_dc], radius[not_dc], 1.0, count=rings)
    return PlaneSpectrum(
        n=n,
        radial=radial,
        effective_nyquist=effective_nyquist(radial),
        oscillation=oscillation(radial),
        periodogram=gram,
        periodogram_frequency=centres / np.sqrt(n),
        periodogram_mean=mean,
        anisotropy_db=anisotropy,
    )


def low_frequency_power(points_2d: np.ndarray, *, radius: float = 0.5) -> float:
    """Mean periodogram of a point set in the unit square at low frequencies.

    .. math::

        P(k) = \\frac{1}{N} \\Big| \\sum_i e^{-2 \\pi i \\, k \\cdot x_i} \\Big|^2 ,
        \\qquad 0 < |k| \\le \\text{radius} \\sqrt{N}, \\; k \\in \\mathbb{Z}^2 .

    About 1 for uniform random points; blue noise has little power below its ring, so
    well under 1.

    Parameters
    ----------
    points_2d : (N, 2) float array
        Points in [0, 1]^2.
    radius : float
        Frequency cut-off relative to sqrt(N) (the blue-noise ring sits near 1).

    Returns
    -------
    float
    """
    points_2d = np.asarray(points_2d, dtype=np.float64)[:, :2]
    n = len(points_2d)
    limit = radius * np.sqrt(n)
    span = np.arange(-int(limit), int(limit) + 1)
    kx, ky = np.meshgrid(span, span)
    keep = (kx**2 + ky**2 > 0) & (kx**2 + ky**2 <= limit**2)
    waves = np.column_stack([kx[keep], ky[keep]])
    phase = 2 * np.pi * points_2d @ waves.T
    power = (np.cos(phase).sum(axis=0) ** 2 + np.sin(phase).sum(axis=0) ** 2) / n
    return float(power.mean())
