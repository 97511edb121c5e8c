"""Multi-size, multi-class object placement on a surface (the paper's Figs. 1 and 15).

k classes of objects are placed at once: each class and their union are blue noise, and
in the union a sample of class c carries 1 / (k n_c), so the classes with fewer objects
get larger objects (the paper's "different sizes", Section 4). Each object gets its class,
position, normal, a tangent frame (seeded random rotation about the normal) and its class
radius r_c, the largest radius of a packing of the union's share of that class,
0.5 sqrt(2 A / (sqrt(3) k n_c)): the class's own radius
(:attr:`~surfwbn.sampler.SampleResult.class_radii`) over sqrt(k), since each class gets
1/k of the union. The paper approximates an object's radius by lambda r_c and reports
that objects do not overlap for a relative radius lambda up to 0.5 (Section 4); objects
are scaled to lambda r_c with lambda = 0.5 by default.

The sampler alone meets that bound on the plane; on a curved mesh a few objects of
different classes can come closer. A short separation then pushes every pair of objects
that overlap apart along the surface (:func:`separate_objects`), moving only those
objects, until none overlaps.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .._geometry import tangent_frames
from .._validate import random_generator
from ..mesh.projection import build_projector, project
from ..mesh.surface import Surface, refine
from ..sampler import SamplerConfig, SampleResult, SamplerState, SeedLike, sample_surface
from ..transport.classes import class_spec
from ..transport.quadrature import quadrature_spacing
from ..transport.separation import Separation, separate

__all__ = [
    "Placement",
    "place_objects",
    "random_tangent_frames",
    "overlap_ratios",
    "separate_objects",
    "Separation",
    "instance_geometry",
]

#: The relative radius below which the paper reports no overlaps (Section 4).
PAPER_RELATIVE_RADIUS = 0.5


@dataclass(frozen=True)
class Placement:
    """Objects placed on a surface.

    Attributes
    ----------
    points : (N, 3) float array
        Object positions, on the surface, class by class.
    normals : (N, 3) float array
        Unit surface normal at each.
    tangents, bitangents : (N, 3) float arrays
        Unit tangent frame: (tangent, bitangent, normal) is right-handed and orthonormal.
    classes : (N,) int array
    class_radii : (k,) float array
        r_c of each class (length units): its packing radius in the union.
    relative_radius : float
        lambda: objects have radius lambda r_c.
    face_index : (N,) int array
        Face of the input mesh under each object.
    result : SampleResult
        The sampler's run (its points before the separation).
    separation : Separation or None
        What the separation did; None when it was not asked for.
    """

    points: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    bitangents: np.ndarray
    classes: np.ndarray
    class_radii: np.ndarray
    relative_radius: float
    face_index: np.ndarray
    result: SampleResult
    separation: Separation | None = None

    @property
    def radii(self) -> np.ndarray:
        """Radius of each object, lambda r_c, shape (N,)."""
        return self.relative_radius * self.class_radii[self.classes]


def separate_objects(
    surface: Surface,
    points: np.ndarray,
    normals: np.ndarray,
    radii: np.ndarray,
    *,
    face_index: np.ndarray | None = None,
    max_steps: int = 100,
    margin: float = 0.01,
) -> Separation:
    """Push overlapping objects apart along the surface until no two overlap.

    Each step finds every pair whose centres are closer than the sum of their radii,
    moves both halfway out of the overlap (to the sum times ``1 + margin``) along their
    chord, taken in each one's tangent plane, and returns them to the surface by
    closest-point projection. Objects that do not overlap stay where they are.

    Parameters
    ----------
    surface : Surface
    points : (N, 3) float array
        Object positions on the surface.
    normals : (N, 3) float array
        Unit normals there.
    radii : (N,) float array
        Object radii (length units).
    face_index : (N,) int array, optional
        Faces (of ``surface.faces``) under the positions, kept for objects that do not
        move; found by projection when omitted.
    max_steps : int
        Cap on push steps.
    margin : float
        Relative clearance a push leaves beyond the sum of the radii.

    Returns
    -------
    Separation

    Examples
    --------
    >>> from surfwbn.mesh.surface import unit_square
    >>> p = np.array([[0.5, 0.5, 0], [0.55, 0.5, 0]]); n = np.tile([0.0, 0, 1], (2, 1))
    >>> s = separate_objects(unit_square(), p, n, np.array([0.05, 0.05]))
    >>> s.overlapping_before, s.overlapping_after, bool(np.linalg.norm(s.points[0] - s.points[1]) >= 0.1)
    (2, 0, True)
    """
    radii = np.asarray(radii, dtype=np.float64)
    spacing = 2 * radii.min()
    projector = build_projector(surface, refine(surface, min(spacing, quadrature_spacing(surface.area, 64))))
    points = np.asarray(points, dtype=np.float64)
    face_index = project(projector, points).face_index if face_index is None else np.asarray(face_index)
    return separate(projector, points, normals, face_index, radii, max_steps=max_steps, margin=margin)


def random_tangent_frames(normals: np.ndarray, seed: SeedLike = 0) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent frames about unit normals, each turned by a random angle.

    The objects' orientations: the fixed frame of :func:`surfwbn._geometry.tangent_frames`
    turned about each normal by an angle drawn uniformly from [0, 2 pi).

    Parameters
    ----------
    normals : (N, 3) float array
        Unit normals.
    seed : None, int >= 0 or numpy.random.Generator
        0 by default, so that the same call gives the same output; None draws a fresh seed.

    Returns
    -------
    tangents, bitangents : (N, 3) float arrays
        ``bitangent = normal x tangent``.

    Examples
    --------
    >>> t, b = random_tangent_frames(np.array([[0.0, 0.0, 1.0]]), seed=0)
    >>> bool(abs(t @ [0, 0, 1.0]).max() < 1e-12 and np.allclose(np.cross([0, 0, 1.0], t), b))
    True
    """
    rng = random_generator(seed)
    normals = np.asarray(normals, dtype=np.float64)
    start, side = tangent_frames(normals)
    angle = rng.uniform(0.0, 2 * np.pi, len(normals))[:, None]
    tangents = np.cos(angle) * start + np.sin(angle) * side
    return tangents, np.cross(normals, tangents)


def place_objects(
    surface: Surface,
    counts: Sequence[int],
    *,
    relative_radius: float = PAPER_RELATIVE_RADIUS,
    separate: bool = True,
    config: SamplerConfig | None = None,
    seed: SeedLike = 0,
    callback: Callable[[SamplerState], None] | None = None,
) -> Placement:
    """Place ``counts[c]`` objects of each class on a surface, each class and the union blue noise.

    Parameters
    ----------
    surface : Surface
    counts : sequence of int
        Objects per class, e.g. (200, 1000, 1000) as in Fig. 15.
    relative_radius : float
        lambda in (0, 1]: objects have radius lambda r_c.
    separate : bool
        Push apart the objects that overlap after sampling (:func:`separate_objects`).
    config : SamplerConfig, optional
    seed : None, int >= 0 or numpy.random.Generator
        0 by default, so that the same call gives the same output; None draws a fresh seed.
        Seeds the sampler and the frames' rotations.
    callback : callable, optional
        Called with the sampler state after every iteration.

    Returns
    -------
    Placement

    Examples
    --------
    >>> from surfwbn.mesh.surface import unit_square
    >>> placed = place_objects(unit_square(), [5, 20], seed=0, config=SamplerConfig(max_iter=5))
    >>> placed.points.shape, bool(placed.radii[0] > placed.radii[-1])
    ((25, 3), True)
    """
    if not 0 < float(relative_radius) <= 1:
        raise ValueError(f"relative radius must lie in (0, 1], got {relative_radius!r}")
    rng = random_generator(seed)
    spec = class_spec(list(counts))
    result = sample_surface(surface, spec, config, seed=rng, callback=callback)
    class_radii = result.class_radii / np.sqrt(spec.n_classes)
    points, normals, face_index, separation = result.points, result.normals, result.face_index, None
    if separate:
        radii = float(relative_radius) * class_radii[result.classes]
        sampled_faces = np.searchsorted(surface.source_face, result.face_index)
        separation = separate_objects(surface, points, normals, radii, face_index=sampled_faces)
        points, normals = separation.points, separation.normals
        face_index = surface.source_face[separation.face_index]
    tangents, bitangents = random_tangent_frames(normals, rng)
    return Placement(
        points=points,
        normals=normals,
        tangents=tangents,
        bitangents=bitangents,
        classes=result.classes,
        class_radii=class_radii,
        relative_radius=float(relative_radius),
        face_index=face_index,
        result=result,
        separation=separation,
    )


def overlap_ratios(points: np.ndarray, classes: np.ndarray, class_radii: np.ndarray) -> np.ndarray:
    """For each pair of classes, the smallest distance over the sum of class radii.

    Objects of radius lambda r_c do not overlap when lambda is at most this ratio.

    Parameters
    ----------
    points : (N, 3) float array
    classes : (N,) int array
    class_radii : (k,) float array

    Returns
    -------
    (k, k) float array
        Symmetric; entry (a, b) is min |x_i - x_j| / (r_a + r_b) over i of class a and
        j of class b (i != j); inf where a class has no partner.
    """
    k = len(class_radii)
    ratios = np.full((k, k), np.inf)
    trees = [cKDTree(points[classes == c]) for c in range(k)]
    for a in range(k):
        for b in range(k):
            query = points[classes == a]
            if len(query) == 0 or trees[b].n < (2 if a == b else 1):
                continue
            distance, _ = trees[b].query(query, k=2 if a == b else 1)
            nearest = distance[:, -1] if a == b else distance
            ratios[a, b] = nearest.min() / (class_radii[a] + class_radii[b])
    return np.minimum(ratios, ratios.T)


def instance_geometry(
    placement: Placement, instances: Sequence[tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One mesh of all objects: each class's mesh scaled to its radius and set on the surface.

    Each instance mesh is taken with +z as its up axis: it is centred on its vertical
    axis, its lowest point set at the origin, and scaled so that its footprint (largest
    distance from the axis) is the object radius lambda r_c. It is then turned into the
    object's frame (x to the tangent, y to the bitangent, z to the normal) and moved to
    its position.

    Parameters
    ----------
    placement : Placement
    instances : sequence of (vertices (n_v, 3), faces (n_f, 3)) pairs
        One mesh per class.

    Returns
    -------
    vertices : (V, 3) float array
    faces : (F, 3) int array
    object_index : (V,) int array
        The object each vertex belongs to.

    Raises
    ------
    ValueError
        If the number of meshes is not the number of classes, or a mesh is flat on its
        vertical axis (no footprint).
    """
    k = len(placement.class_radii)
    if len(instances) != k:
        raise ValueError(f"give one instance mesh per class ({k}), got {len(instances)}")
    unit = []
    for c, (vertices, faces) in enumerate(instances):
        vertices = np.asarray(vertices, dtype=np.float64)
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        centred = vertices - np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]])
        footprint = np.linalg.norm(centred[:, :2], axis=1).max()
        if footprint <= 0:
            raise ValueError(f"instance mesh {c} has no extent across its up (z) axis")
        unit.append((centred / footprint, np.asarray(faces, dtype=np.int64)))
    all_vertices, all_faces, owners = [], [], []
    offset = 0
    frames = np.stack([placement.tangents, placement.bitangents, placement.normals], axis=1)  # (N, 3, 3)
    for c, (vertices, faces) in enumerate(unit):
        objects = np.flatnonzero(placement.classes == c)
        placed = np.einsum("vj,njk->nvk", vertices, frames[objects]) * placement.radii[objects, None, None]
        placed += placement.points[objects, None, :]
        all_vertices.append(placed.reshape(-1, 3))
        shift = offset + len(vertices) * np.arange(len(objects))
        all_faces.append((faces[None, :, :] + shift[:, None, None]).reshape(-1, 3))
        owners.append(np.repeat(objects, len(vertices)))
        offset += len(vertices) * len(objects)
    return np.concatenate(all_vertices), np.concatenate(all_faces), np.concatenate(owners)
