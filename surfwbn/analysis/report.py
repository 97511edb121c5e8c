"""One analysis of a point set on its domain: every statistic of the analysis package.

:func:`make_domain` prepares a surface once (a fine refinement for capacity, coverage and
the distance of samples to the surface; its boundary); :func:`analyze_points` then measures
one point set on it and returns a :class:`SetAnalysis` whose :meth:`~SetAnalysis.summary`
is plain JSON.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .._validate import points_array
from ..mesh.projection import SurfaceProjector, build_projector, project
from ..mesh.surface import RefinedSurface, Surface, refine
from ..progress import stage
from .dda import DifferentialSpectrum, differential_spectrum
from .order import orientational_order
from .plane_spectrum import PlaneSpectrum, plane_spectrum
from .spacing import (
    CapacityStats,
    SpacingStats,
    capacity_stats,
    hex_spacing,
    interior_mask_square,
    relative_radius,
    same_sheet_stats,
    spacing_stats,
)

__all__ = [
    "Domain",
    "make_domain",
    "SetAnalysis",
    "analyze_points",
    "dda_summary",
    "local_density",
    "boundary_distance",
    "off_surface",
    "class_sets",
    "SUMMARY_COLUMNS",
    "summary_rows",
]

#: Refinement pieces per sample for capacity, coverage and the distance to the surface.
PIECES_PER_SAMPLE = 40
#: Samples farther than this (in units of d_hex) from the surface stop the analysis.
OFF_SURFACE_ERROR = 0.25
#: Samples farther than this (in units of d_hex) get a warning.
OFF_SURFACE_WARNING = 1e-6


@dataclass(frozen=True)
class Domain:
    """A surface prepared for analysing n samples.

    Attributes
    ----------
    surface : Surface
    square : bool
        The unit square (2D statistics: PSA spectra on the torus, border margin).
    pieces : RefinedSurface
        About ``PIECES_PER_SAMPLE`` n equal-area pieces.
    projector : SurfaceProjector
    boundary : (m, 3) float array
        Points along the boundary edges (empty for a closed surface), at most a tenth of
        the sample spacing apart.
    reference : (points, normals, areas)
        The pieces merged by cells a quarter of d_hex wide (per side of the surface): the
        uniform measure the DDA's background is measured against.
    """

    surface: Surface
    square: bool
    pieces: RefinedSurface
    projector: SurfaceProjector
    boundary: np.ndarray
    reference: tuple[np.ndarray, np.ndarray, np.ndarray]


def _row_keys(rows: np.ndarray) -> np.ndarray:
    """One int64 per row of a small-integer table, equal exactly for equal rows."""
    rows = rows - rows.min(axis=0)
    key = np.zeros(len(rows), dtype=np.int64)
    for column in rows.T:
        key = key * (int(column.max()) + 1) + column
    return key


def _boundary_points(surface: Surface, spacing: float) -> np.ndarray:
    # weld coincident vertices (seams) so that only true boundary edges are used once
    scale = max(float(np.abs(surface.vertices).max()), 1e-300)
    keys = np.round(surface.vertices / (scale * 1e-9)).astype(np.int64)
    _, weld = np.unique(_row_keys(keys), return_inverse=True)
    faces = weld.reshape(-1)[surface.faces]
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    corner = np.concatenate([surface.faces[:, [0, 1]], surface.faces[:, [1, 2]], surface.faces[:, [2, 0]]])
    _, first, count = np.unique(
        edges[:, 0] * (int(edges.max()) + 1) + edges[:, 1], return_index=True, return_counts=True
    )
    once = first[count == 1]
    if len(once) == 0:
        return np.zeros((0, 3))
    a, b = surface.vertices[corner[once, 0]], surface.vertices[corner[once, 1]]
    steps = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / spacing).astype(np.int64), 1)
    edge = np.repeat(np.arange(len(once)), steps + 1)
    t = np.concatenate([np.linspace(0, 1, s + 1) for s in steps])
    return a[edge] + t[:, None] * (b[edge] - a[edge])


@stage("analysis set-up")
def make_domain(surface: object, n: int, *, square: bool = False) -> Domain:
    """Prepare ``surface`` for analysing ``n`` samples.

    Parameters
    ----------
    surface : Surface, path, or a trimesh, Open3D or PyVista mesh, or a (V, F) pair
        A triangle mesh: a file, or any object :func:`surfwbn.convert.as_surface` takes.
    n : int
        Largest number of samples to be analysed on it (sets the refinement).
    square : bool
        The surface is the unit square of the 2D setting.

    Raises
    ------
    TypeError
        If ``surface`` is not a mesh (the analysis measures cells on triangles).
    """
    import os

    from ..convert import as_surface
    from ..exchange.meshes import load_surface

    surface = load_surface(surface) if isinstance(surface, (str, os.PathLike)) else as_surface(surface)
    if not isinstance(surface, Surface):
        raise TypeError("make_domain needs a triangle mesh, got a point cloud")
    d_hex = hex_spacing(surface.area, n)
    pieces = refine(surface, np.sqrt(surface.area / (PIECES_PER_SAMPLE * n)) * 1.5)
    return Domain(
        surface=surface,
        square=square,
        pieces=pieces,
        projector=build_projector(surface, pieces),
        boundary=_boundary_points(surface, d_hex / 10),
        reference=_merged_pieces(surface, pieces, d_hex / 4),
    )


def _merged_pieces(surface: Surface, pieces: RefinedSurface, cell: float):
    normals = surface.face_normals[pieces.parent_face]
    key = np.floor(pieces.centroids / cell).astype(np.int64)
    axis = np.argmax(np.abs(normals), axis=1)
    side = axis * 2 + (normals[np.arange(len(normals)), axis] > 0)
    _, label = np.unique(_row_keys(np.column_stack([key, side])), return_inverse=True)
    label = label.reshape(-1)
    count = int(label.max()) + 1
    area = np.bincount(label, weights=pieces.areas, minlength=count)
    centre = (
        np.column_stack(
            [
                np.bincount(label, weights=pieces.areas * pieces.centroids[:, a], minlength=count)
                for a in range(3)
            ]
        )
        / area[:, None]
    )
    normal = np.column_stack(
        [np.bincount(label, weights=pieces.areas * normals[:, a], minlength=count) for a in range(3)]
    )
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    return centre, normal, area


def boundary_distance(domain: Domain, points: np.ndarray) -> np.ndarray:
    """Distance of each point to the surface's boundary (inf on a closed surface), shape (n,)."""
    if len(domain.boundary) == 0:
        return np.full(len(points), np.inf)
    distance, _ = cKDTree(domain.boundary).query(points, k=1)
    return distance


def off_surface(
    domain: Domain, points: np.ndarray, where: str = "the points", what: str = "surface"
) -> float:
    """How far ``points`` lie off the domain's surface, at most, in units of d_hex (of their count).

    Parameters
    ----------
    domain : Domain
    points : (n, 3) float array
    where, what : str
        How messages name the points (a file) and the surface.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        Some lie farther than :data:`OFF_SURFACE_ERROR` (samples of another surface).

    Warns
    -----
    UserWarning
        Some lie farther than :data:`OFF_SURFACE_WARNING`.
    """
    d_hex = hex_spacing(domain.surface.area, len(points))
    distance = project(domain.projector, points).distance / d_hex
    worst = float(distance.max())
    if worst > OFF_SURFACE_ERROR:
        count = int(np.count_nonzero(distance > OFF_SURFACE_ERROR))
        raise ValueError(
            f"{where}: {count} samples lie off the {what} (largest distance {worst:.3g} d_hex = "
            f"{worst * d_hex:.3g}); is it the right surface?"
        )
    if worst > OFF_SURFACE_WARNING:
        warnings.warn(
            f"{where}: samples lie up to {worst:.3g} d_hex off the {what}", UserWarning, stacklevel=2
        )
    return worst


def class_sets(points: np.ndarray, classes: np.ndarray | None) -> list[tuple[str, np.ndarray]]:
    """The point sets analysed of samples with classes: each class and the union, or ``all``.

    Parameters
    ----------
    points : (n, 3) float array
    classes : (n,) int array or None

    Returns
    -------
    list of (name, (n_c, 3) float array)
        ``("class c", ...)`` per class then ``("union", points)``; ``[("all", points)]``
        without classes.
    """
    if classes is None:
        return [("all", points)]
    return [(f"class {c}", points[classes == c]) for c in np.unique(classes)] + [("union", points)]


def local_density(points: np.ndarray, *, neighbours: int = 16) -> np.ndarray:
    """Sample density around each sample, k / (pi r_k^2) averaged over the k nearest, shape (n,).

    For the DDA of adaptive samples whose target density is not known.
    """
    points = np.asarray(points, dtype=np.float64)
    k = int(min(neighbours, len(points) - 1))
    distance, near = cKDTree(points).query(points, k=k + 1)
    raw = k / (np.pi * distance[:, -1] ** 2)
    return raw[near].mean(axis=1)


@dataclass(frozen=True)
class SetAnalysis:
    """Every statistic of one point set.

    Attributes
    ----------
    name : str
        E.g. ``"all"``, ``"class 0"``, ``"union"``.
    n : int
    spacing : SpacingStats
        Nearest-neighbour spacing over d_hex (on the square: points at least 0.05 from the
        border, as in the paper's tables).
    relative_radius : float
        Lagae & Dutre's rho over all points (= their delta_min).
    orientational_order : float
        PSA's orientational order (Table I's Q6); on the square on the torus.
    capacity : CapacityStats
        Area captured per sample.
    coverage_radius : float
        Largest distance from the surface to a sample, over d_hex.
    distance_max, distance_mean : float
        Distance of the samples to the surface, over d_hex.
    plane : PlaneSpectrum or None
        On the square: radial power, nu_eff, Omega, periodogram, anisotropy.
    dda : DifferentialSpectrum or None
        On other surfaces: the differential domain spectrum.
    same_sheet : SpacingStats or None
        Nearest-neighbour spacing among the samples whose normals agree (see
        :func:`surfwbn.analysis.same_sheet_stats`): on a part thinner than the spacing,
        the spacing along each side rather than across the part.
    same_sheet_capacity : CapacityStats or None
        Area captured per sample on its own sheet (each piece of the surface to the nearest
        sample whose normal agrees with its own, :func:`surfwbn.analysis.capacity_stats`).
    """

    name: str
    n: int
    spacing: SpacingStats
    relative_radius: float
    orientational_order: float
    capacity: CapacityStats
    coverage_radius: float
    distance_max: float
    distance_mean: float
    plane: PlaneSpectrum | None
    dda: DifferentialSpectrum | None
    same_sheet: SpacingStats | None = None
    same_sheet_capacity: CapacityStats | None = None

    def summary(self) -> dict:
        """The scalar statistics, JSON-ready (None where a statistic is undefined)."""
        out = {
            "name": self.name,
            "n": self.n,
            "delta_min": self.spacing.delta_min,
            "delta_avg": self.spacing.delta_avg,
            "delta_p01": self.spacing.p01,
            "same_sheet_delta_min": None if self.same_sheet is None else self.same_sheet.delta_min,
            "same_sheet_delta_avg": None if self.same_sheet is None else self.same_sheet.delta_avg,
            "d_hex": self.spacing.d_hex,
            "relative_radius": self.relative_radius,
            "q6": self.orientational_order,
            "capacity_cv": self.capacity.cv,
            "capacity_max_over_mean": self.capacity.max_over_mean,
            "same_sheet_capacity_cv": (
                None if self.same_sheet_capacity is None else self.same_sheet_capacity.cv
            ),
            "coverage_radius": self.coverage_radius,
            "distance_to_surface_max": self.distance_max,
            "distance_to_surface_mean": self.distance_mean,
        }
        if self.plane is not None:
            out["nu_eff"] = self.plane.effective_nyquist
            out["omega"] = self.plane.oscillation
        if self.dda is not None:
            out.update(dda_summary(self.dda))
        return {key: None if isinstance(v, float) and not np.isfinite(v) else v for key, v in out.items()}

    def curves(self) -> dict:
        """The spectra's curves as lists (frequencies relative to sqrt(N / A))."""
        clean = lambda a: [None if not np.isfinite(v) else float(v) for v in np.asarray(a)]  # noqa: E731
        if self.plane is not None:
            return {
                "radial_frequency": clean(self.plane.radial.frequency),
                "radial_power": clean(self.plane.radial.power),
                "periodogram_frequency": clean(self.plane.periodogram_frequency),
                "periodogram_mean": clean(self.plane.periodogram_mean),
                "anisotropy_db": clean(self.plane.anisotropy_db),
            }
        if self.dda is not None:
            return {
                "radial_frequency": clean(self.dda.frequency),
                "radial_power": clean(self.dda.radial_power),
                "ring_frequency": clean(self.dda.ring_frequency),
                "image_mean": clean(self.dda.image_mean),
                "anisotropy_db": clean(self.dda.anisotropy_db),
            }
        return {}


def dda_summary(dda: DifferentialSpectrum) -> dict:
    """Low-frequency mean (nu < 0.5), peak frequency and height of a DDA radial curve."""
    low = (dda.frequency > 0.05) & (dda.frequency < 0.5)
    peak = int(np.argmax(dda.radial_power))
    return {
        "dda_low_frequency_power": float(dda.radial_power[low].mean()),
        "dda_peak_frequency": float(dda.frequency[peak]),
        "dda_peak_power": float(dda.radial_power[peak]),
        "dda_anchors": dda.anchors,
    }


def analyze_points(
    points: np.ndarray,
    domain: Domain,
    *,
    name: str = "all",
    density: np.ndarray | None = None,
    window: float = 6.0,
) -> SetAnalysis:
    """Measure one point set on a prepared domain.

    Parameters
    ----------
    points : (n, 3) float array
        Samples; n >= 3, finite.
    domain : Domain
    name : str
        Label of the set.
    density : (n,) float array, optional
        Target density at the samples, for the DDA of adaptive sampling.
    window : float
        DDA neighbourhood radius in units of d_hex.

    Returns
    -------
    SetAnalysis
    """
    points = points_array(points, "points")
    n = len(points)
    if n < 3:
        raise ValueError(f"need at least 3 points to analyse, got {n}")
    surface = domain.surface
    d_hex = hex_spacing(surface.area, n)
    on_surface = project(domain.projector, points)
    normals = surface.face_normals[on_surface.face_index]
    mask = interior_mask_square(points) if domain.square else None
    if mask is not None and mask.sum() < 2:
        mask = None
    spacing = spacing_stats(points, surface.area, mask=mask)
    same_sheet = same_sheet_stats(points, normals, surface.area, mask=mask)
    # one nearest-sample query serves capacity (as capacity_stats) and coverage radius
    gap, owner = cKDTree(points).query(domain.pieces.centroids, k=1)
    captured = np.bincount(owner, weights=domain.pieces.areas, minlength=n)
    capacity = CapacityStats(
        cv=float(captured.std() / captured.mean()),
        max_over_mean=float(captured.max() / captured.mean()),
        min_over_mean=float(captured.min() / captured.mean()),
    )
    coverage = float(gap.max() / d_hex)
    piece_normals = surface.face_normals[domain.pieces.parent_face]
    sheet_capacity = capacity_stats(
        points, domain.pieces.centroids, domain.pieces.areas, normals=normals, quad_normals=piece_normals
    )
    plane = dda = None
    if domain.square:
        order = orientational_order(points[:, :2], periodic=True)
        plane = stage("spectrum")(plane_spectrum)(points[:, :2])
    else:
        order = orientational_order(points, normals)
        reach = window * d_hex
        if density is not None:
            reach *= float(np.sqrt(1.0 / (np.min(density) * np.mean(1.0 / density))))
        anchors = boundary_distance(domain, points) > reach
        if anchors.any():
            dda = stage("spectrum")(differential_spectrum)(
                points,
                normals,
                surface.area,
                density=density,
                anchors=anchors,
                window=window,
                reference=domain.reference,
            )
    return SetAnalysis(
        name=name,
        n=n,
        spacing=spacing,
        relative_radius=relative_radius(points, surface.area),
        orientational_order=order,
        capacity=capacity,
        coverage_radius=coverage,
        distance_max=float(on_surface.distance.max() / d_hex),
        distance_mean=float(on_surface.distance.mean() / d_hex),
        plane=plane,
        dda=dda,
        same_sheet=same_sheet,
        same_sheet_capacity=sheet_capacity,
    )


#: The columns of :func:`summary_rows`, as ``surfwbn analyze`` prints them.
SUMMARY_COLUMNS = (
    "file",
    "set",
    "n",
    "δ_min",
    "δ_avg",
    "δ_sheet",
    "Q6",
    "cap cv",
    "cover",
    "ν_eff",
    "Ω",
    "DDA low",
    "DDA peak",
)
# the statistics of SetAnalysis.summary in the columns of SUMMARY_COLUMNS after n, to 3 decimals
_SUMMARY_KEYS = (
    "delta_min",
    "delta_avg",
    "same_sheet_delta_avg",
    "q6",
    "capacity_cv",
    "coverage_radius",
    "nu_eff",
    "omega",
    "dda_low_frequency_power",
)


def summary_rows(file: str, sets: Sequence[SetAnalysis]) -> list[list[str]]:
    """The statistics of analysed sets as text, one row per set in :data:`SUMMARY_COLUMNS`.

    Parameters
    ----------
    file : str
        The name the rows give the file the sets come from.
    sets : sequence of SetAnalysis

    Returns
    -------
    list of list of str
        A statistic a set does not have (spectra of the other domain) is ``-``.
    """
    rows = []
    for result in sets:
        s = result.summary()
        cells = ["-" if s.get(key) is None else f"{s[key]:.3f}" for key in _SUMMARY_KEYS]
        peak = f"{s['dda_peak_power']:.2f}@{s['dda_peak_frequency']:.2f}" if "dda_peak_power" in s else "-"
        rows.append([file, result.name, str(result.n), *cells, peak])
    return rows
