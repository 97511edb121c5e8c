"""The sampler's data: the problem fixed for a run, the state between iterations, the result."""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._geometry import hex_spacing
from .._version import package_version
from ..mesh.attributes import interpolate_at
from ..mesh.features import FeatureLines
from ..mesh.projection import MLSProjector, SurfaceProjector
from ..mesh.surface import Surface
from ..pointcloud import PointSurface
from ..transport.classes import ClassSpec, Measure
from ..transport.cost import NeighbourTable, QuadTrees
from ..transport.geodesic import GeodesicTable
from ..transport.quadrature import Quadrature
from .config import SamplerConfig

__all__ = [
    "SeedLike",
    "SamplingProblem",
    "SamplerState",
    "SampleResult",
    "quadrature_masses_of",
]


SeedLike = int | np.random.Generator | None


@dataclass(frozen=True)
class SamplingProblem:
    """Everything about one sampling task that does not change between iterations.

    Attributes
    ----------
    surface : Surface or PointSurface
        A mesh or a point cloud.
    quadrature : Quadrature
        The shared discretisation (Y, area masses) of the surface.
    projector : SurfaceProjector or MLSProjector
        Closest-point search on a mesh, or MLS projection.
    spec : ClassSpec
        Classes, combined classes and weights.
    measures : tuple of Measure
        One per class and combined class: its samples, masses, target and eps.
    classes : (N,) int array
        Class of each sample.
    config : SamplerConfig
    class_masses : tuple of (m,) float arrays
        Each class's target measure on the shared quadrature.
    geodesic : GeodesicTable or None
        The quadrature pairs whose distance along the surface exceeds the chord (geodesic
        metric only).
    coarse_quadratures : tuple of Quadrature
        Coarser quadratures of the same surface for measures of fewer samples (a class
        of n_i samples needs only n_i / quad_ratio points); a measure's ``level`` k > 0
        refers to the (k-1)-th.
    quad_trees : tuple of QuadTrees
        Per measure, the KD-trees of its quadrature points
        (:func:`~surfwbn.transport.cost.quad_trees`), built once for the neighbour searches
        (empty: built at each search).
    lines : FeatureLines or None
        Sharp feature lines that hold some samples (see ``SamplerConfig.feature_angle``).
    on_lines : (N,) bool array or None
        The samples held on the lines between their corners; None without lines.
    at_corners : (N,) bool array or None
        The samples that stay at the lines' corners, the last ones, in the order of
        ``lines.corners``; None without lines.
    line_branch : int array or None
        The branch of the lines (``lines.branch_pieces``) each sample of ``on_lines``
        keeps to.
    beside_lines : (m,) bool array or None
        The quadrature points within a cost's cut-off radius of the lines, whose pairs
        take the sharp crease's correction (:func:`~surfwbn.transport.cost.crease_corrected_cost`).
    """

    surface: Surface | PointSurface
    quadrature: Quadrature
    projector: SurfaceProjector | MLSProjector
    spec: ClassSpec
    measures: tuple[Measure, ...]
    classes: np.ndarray
    config: SamplerConfig
    class_masses: tuple[np.ndarray, ...]
    geodesic: GeodesicTable | None = None
    coarse_quadratures: tuple[Quadrature, ...] = ()
    quad_trees: tuple[QuadTrees, ...] = field(default=(), repr=False)
    lines: FeatureLines | None = field(default=None, repr=False)
    on_lines: np.ndarray | None = field(default=None, repr=False)
    at_corners: np.ndarray | None = field(default=None, repr=False)
    line_branch: np.ndarray | None = field(default=None, repr=False)
    beside_lines: np.ndarray | None = field(default=None, repr=False)

    @functools.cached_property
    def uniform_target(self) -> bool:
        """Whether every class's target is the area measure itself (no density, no points)."""
        return self.shared_target and _is_uniform(self.class_masses[0], self.quadrature)

    @functools.cached_property
    def held(self) -> np.ndarray | None:
        """(N,) bool array: the samples on feature lines or at their corners (None without lines)."""
        return None if self.lines is None else self.on_lines | self.at_corners

    @property
    def n(self) -> int:
        """Number of samples of all classes."""
        return len(self.classes)

    def quadrature_of(self, measure: Measure) -> Quadrature:
        """The quadrature a measure lives on (its ``quad_index`` indexes it)."""
        return self.quadrature if measure.level == 0 else self.coarse_quadratures[measure.level - 1]

    @functools.cached_property
    def shared_target(self) -> bool:
        """Whether every class has the same target measure (always, with one class)."""
        first = self.class_masses[0]
        return all(np.allclose(masses, first, rtol=1e-9, atol=0) for masses in self.class_masses[1:])


@dataclass(frozen=True)
class SamplerState:
    """The sampler between two iterations.

    Attributes
    ----------
    points : (N, 3) float array
        Sample positions, on the surface.
    face_index : (N,) int array
        Face (of ``Surface.faces``) under each sample; -1 on a point cloud.
    normals : (N, 3) float array
        Unit surface normal at each sample.
    potentials : tuple of float arrays
        Per measure, the Sinkhorn potential f of its samples: the warm start of the next
        solve (None before the first).
    neighbours : tuple of NeighbourTable or None
        Per measure, the last neighbour search, reused while the samples stay within its
        slack.
    random_key : int
        Seeds the random weights r_i of each iteration (Eq. 16) when they are used.
    iteration : int
        Outer iterations done.
    energy_history : tuple of float
        Weighted transport energy sum_i lambda_i <D_i, P_i> / (area / n_i) after each
        iteration (dimensionless).
    marginal_error : float
        Largest L1 sample-marginal error of the last plans.
    sinkhorn_iterations : int
        Sinkhorn sweeps of the last iteration, all measures together.
    converged : bool
        Whether the energy has stopped changing (relative change below ``tol`` for three
        iterations in a row).
    previous_points : (N, 3) float array or None
        Sample positions before the last iteration (its step carries momentum into the
        next); None before the first.
    candidates : (N, k) int array or None
        Candidate faces of each sample's closest-point search, reused while the sample
        stays near ``candidate_anchors``, where they were found (meshes only).
    candidate_anchors : (N, 3) float array or None
    separated : int
        Samples that the separation after this iteration pushed (see
        ``SamplerConfig.separate_last``).
    """

    points: np.ndarray
    face_index: np.ndarray
    normals: np.ndarray
    potentials: tuple[np.ndarray | None, ...]
    neighbours: tuple[NeighbourTable | None, ...]
    random_key: int = 0
    iteration: int = 0
    energy_history: tuple[float, ...] = ()
    marginal_error: float = float("nan")
    sinkhorn_iterations: int = 0
    converged: bool = False
    previous_points: np.ndarray | None = None
    candidates: np.ndarray | None = field(default=None, repr=False)
    candidate_anchors: np.ndarray | None = field(default=None, repr=False)
    separated: int = 0


@dataclass(frozen=True)
class SampleResult:
    """Blue-noise samples on a surface.

    The samples go to other libraries with :meth:`to_trimesh`, :meth:`to_open3d` and
    :meth:`to_pyvista`, and to a file with :meth:`save`; values given at a mesh's vertices
    come to the samples with :meth:`interpolate`.

    Attributes
    ----------
    points : (N, 3) float array
        Sample positions, on the surface, class by class.
    normals : (N, 3) float array
        Unit normal of the face under each sample (of the MLS surface with MLS projection;
        on a feature line, the mean of the two faces' normals, see ``on_features``).
    face_index : (N,) int array
        Index of that face in the input mesh's face list; -1 for a point cloud.
    classes : (N,) int array
        Class of each sample.
    spec : ClassSpec
        The classes, combined classes and weights used.
    energy_history : (iterations,) float array
        Weighted transport energy per iteration (see ``SamplerState``).
    iterations : int
    converged : bool
    seed : int or None
        The integer seed used (None when a Generator was passed).
    config : SamplerConfig
    quadrature_size : int
        Number of quadrature points m.
    eps_absolute : tuple of float
        The entropic regularisation of each measure in squared length units.
    seconds : float
        Wall time of the run.
    area : float
        Area of the surface sampled.
    on_features : (N,) bool array
        Samples held on sharp feature lines or at their corners (see
        ``SamplerConfig.feature_angle``); their normals are the mean of the faces' that
        meet there.
    separated : int
        Samples pushed apart after the last iteration (see ``SamplerConfig.min_distance``).
    warnings : tuple of str
        The doubts about the result that the run warned of (``SamplingWarning``).
    dropped_faces : int
        Degenerate input faces left out of the surface (see ``Surface.dropped_faces``).
    dropped_area : float
        Their total area.
    source : str or None
        Absolute path of the file sampled; None for a surface given as an object.
    surface : Surface, PointSurface or None
        The surface sampled, as given or read from ``source`` (for a result made from a
        state, as the viewer does, the problem's surface).
    barycentric : (N, 3) float array or None
        Barycentric coordinates of each sample in its face ``face_index``, in the order of
        that face's vertices (non-negative, summing to 1); None on a point cloud, whose
        samples lie on no face.
    colors : (N, 3) float array or None
        RGB in [0, 1] of the mesh at each sample, where the mesh has colours
        (``Surface.colours``: vertex or face colours, or a base-colour texture); None
        otherwise, and on a point cloud.
    """

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    classes: np.ndarray
    spec: ClassSpec
    energy_history: np.ndarray
    iterations: int
    converged: bool
    seed: int | None
    config: SamplerConfig
    quadrature_size: int
    eps_absolute: tuple[float, ...]
    seconds: float
    area: float
    on_features: np.ndarray
    separated: int = 0
    warnings: tuple[str, ...] = ()
    dropped_faces: int = 0
    dropped_area: float = 0.0
    source: str | None = None
    surface: Surface | PointSurface | None = None
    barycentric: np.ndarray | None = None
    colors: np.ndarray | None = None

    def __repr__(self) -> str:
        counts = ", ".join(map(str, self.spec.counts))
        return (
            f"SampleResult(n={self.n}, classes=[{counts}], {self.stop_reason}, "
            f"area={self.area:.6g}, seed={self.seed})"
        )

    @property
    def stop_reason(self) -> str:
        """How the run ended, in words.

        ``"converged in 12 iterations"`` (the energy stopped changing), ``"stopped at the
        16-iteration budget"`` (the iteration cap: the usual end of a default run, whose
        budget is what the default settings spend), or ``"stopped after 5 iterations"``
        for a result taken from a run before its cap.
        """
        if self.converged:
            return f"converged in {_iterations(self.iterations)}"
        cap = self.config.iteration_cap(self.spec.n_classes)
        if self.iterations >= cap:
            return f"stopped at the {cap}-iteration budget"
        return f"stopped after {_iterations(self.iterations)}"

    def interpolate(self, values: object) -> np.ndarray:
        """Values given at the mesh's vertices, at the samples, by their barycentric weights.

        Parameters
        ----------
        values : (n_v, ...) array_like
            One value of any shape per vertex of ``surface.vertices`` (the vertices in the
            order the mesh was read or given in): a scalar field, texture coordinates,
            colours, a feature vector.

        Returns
        -------
        (N, ...) float array
            ``sum_k barycentric[:, k] * values[v_k]`` over the vertices v_k of each
            sample's face.

        Raises
        ------
        ValueError
            For the samples of a point cloud (they lie on no face), a result without its
            surface, or values with another number of rows than the mesh has vertices.
        TypeError
            For values that are not real numbers.

        Examples
        --------
        >>> import surfwbn
        >>> square = surfwbn.unit_square()
        >>> result = surfwbn.sample(square, 50, seed=0, max_iter=2)
        >>> x = result.interpolate(square.vertices[:, 0])  # x is linear on every face
        >>> bool(np.allclose(x, result.points[:, 0]))
        True
        """
        if self.barycentric is None or not isinstance(self.surface, Surface):
            raise ValueError(
                "interpolate needs samples of a mesh: these lie on a point cloud, on no face "
                "(barycentric is None)"
            )
        array = np.asarray(values)
        if not (np.issubdtype(array.dtype, np.number) or array.dtype == bool) or np.iscomplexobj(array):
            raise TypeError(f"values must be real numbers, one per vertex, got dtype {array.dtype}")
        n_vertices = len(self.surface.vertices)
        if array.ndim == 0 or len(array) != n_vertices:
            raise ValueError(
                f"values must have one row per vertex of the mesh ({n_vertices}), got shape {array.shape}"
            )
        kept = np.searchsorted(self.surface.source_face, self.face_index)
        return interpolate_at(array.astype(np.float64), self.surface.faces[kept], self.barycentric)

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.points)

    @property
    def class_radii(self) -> np.ndarray:
        """Approximate disk radius of each class, shape (k,), in length units.

        Half the hexagonal spacing of the class on the surface, sqrt(2 A / (sqrt(3) n_c)) / 2:
        an object of this radius at each sample of a class about touches its neighbours of
        the same class (for a uniform density).
        """
        return 0.5 * hex_spacing(self.area, self.spec.counts)

    def settings(self) -> dict[str, object]:
        """The run's parameters as a flat dict (for file metadata)."""
        values: dict[str, object] = dict(dataclasses.asdict(self.config))
        values.update(
            n=self.n,
            counts=list(self.spec.counts),
            combos=["+".join(map(str, c)) for c in self.spec.combos],
            weights=list(self.spec.weights),
            random_weights=self.spec.random_weights,
            equal_sizes=self.spec.equal_sizes,
            seed=self.seed,
            iterations=self.iterations,
            quadrature_size=self.quadrature_size,
            eps_absolute=list(self.eps_absolute),
            class_radii=self.class_radii.tolist(),
            feature_samples=int(self.on_features.sum()),
            separated=self.separated,
            warnings=list(self.warnings),
            dropped_faces=self.dropped_faces,
            dropped_area=self.dropped_area,
            converged=self.converged,
            stop_reason=self.stop_reason,
            version=package_version(),
        )
        if self.colors is not None and isinstance(self.surface, Surface) and self.surface.colours is not None:
            values["colors"] = f"mesh {self.surface.colours.kind} colours"
        if self.source is not None:
            values["source"] = self.source
        return values

    def save(self, path: str | os.PathLike) -> Path:
        """Write the samples and :meth:`settings` to a file, atomically; returns its path.

        Every format of :func:`surfwbn.exchange.samples.save_samples`, by the extension: ``.npz``,
        ``.ply``, ``.xyz``, ``.csv``, ``.pcd``, ``.vtp``. Classes are written with several
        classes, where the format keeps them (not ``.xyz``); colours are :attr:`colors`
        where the mesh has them, else the class colours with several classes.
        """
        from ..exchange.samples import save_samples

        classes = self.classes if self.spec.n_classes > 1 else None
        return save_samples(
            path,
            self.points,
            self.normals,
            self.face_index,
            classes=classes,
            settings=self.settings(),
            colors=self.colors,
        )

    def to_trimesh(self):
        """A ``trimesh.PointCloud`` of the samples (see :func:`surfwbn.convert.samples_to_trimesh`)."""
        from ..convert import samples_to_trimesh

        return samples_to_trimesh(self)

    def to_open3d(self, *, tensor: bool = False):
        """An Open3D point cloud of the samples (see :func:`surfwbn.convert.samples_to_open3d`)."""
        from ..convert import samples_to_open3d

        return samples_to_open3d(self, tensor=tensor)

    def to_pyvista(self):
        """A ``pyvista.PolyData`` of the samples (see :func:`surfwbn.convert.samples_to_pyvista`)."""
        from ..convert import samples_to_pyvista

        return samples_to_pyvista(self)


def _iterations(count: int) -> str:
    return f"{count} iteration" + ("" if count == 1 else "s")


def quadrature_masses_of(problem: SamplingProblem, class_index: int) -> np.ndarray:
    """The target measure of one class on the whole shared quadrature, shape (m,)."""
    return problem.class_masses[class_index]


def _is_uniform(masses: np.ndarray, quadrature: Quadrature) -> bool:
    # a target measure on the quadrature that is its area measure (a uniform density)
    return bool(np.allclose(masses, quadrature.masses, rtol=1e-9, atol=0))
