"""The sampler's settings: :class:`SamplerConfig`, and the eps a domain samples with by default."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .._validate import positive_float, positive_int

if TYPE_CHECKING:
    from ..mesh.surface import Surface
    from ..pointcloud import PointSurface

#: The distances a cost can measure: the straight line (with the crease correction), or
#: along a mesh (surfwbn.transport.geodesic).
METRICS = ("euclidean", "geodesic")

__all__ = [
    "SamplerConfig",
    "FAST_CONFIG",
    "QUALITIES",
    "PLANAR_EPS",
    "SURFACE_EPS",
    "default_eps",
    "config_for",
]


@dataclass(frozen=True)
class SamplerConfig:
    """Settings of the sampler. All lengths are relative, so results do not depend on scale.

    Attributes
    ----------
    eps : float or None
        Entropic regularisation relative to the area per sample (absolute: ``eps * area / n``,
        or a density's effective area); smaller is more regular. None: :func:`default_eps`.
    theta : float
        Step of the barycentric update (Eq. 15), in (0, 2); above 1 it over-relaxes, as the
        blur of the plan leaves the entropic barycentre short of where a sample must go.
    momentum : float
        Share of each sample's last move added to its next, in [0, 1), to speed up the slow
        end of the iteration; only when all classes have one target (else plans pull to and fro).
    max_iter, tol
        Cap on outer iterations (None: 16 for one class, 80 for several); stop earlier when
        the relative change of the energy stays below ``tol`` for three iterations.
    quad_ratio : float
        Samples per quadrature point n / m, at most 1/2.
    cutoff : float
        Neighbourhood radius in units of sqrt(eps_abs); pairs with kernel < exp(-cutoff**2) drop.
    sinkhorn_tol, sinkhorn_start_tol, sinkhorn_max_iter
        Final and first L1 tolerance on a plan's sample marginal (early plans need not be
        exact), and the cap on sweeps per outer iteration.
    neighbour_slack : float
        Extra search distance, relative to the cut-off radius, for reusing a neighbour search.
    lloyd_steps : int
        Lloyd steps (hard assignment, cheap) that spread the start layout.
    crease_correction : bool
        Stretch distances by the angle between normals so that samples do not crowd at creases.
    metric : {"euclidean", "geodesic"}
        The straight line, or distance along a mesh, so the sides of a thin gap do not repel.
    projection : {"auto", "closest", "mls"}
        Back onto the surface: a mesh's closest point, or MLS; "auto": closest on a mesh.
    feature_angle : float or None
        Dihedral angle (degrees) above which mesh edges are feature lines that hold samples.
    min_distance : float or None
        Pairs closer than this many hexagonal spacings are pushed apart at the end. None: never.
    separate_last : int
        With ``min_distance``, push also after each of the last this many iterations of the cap.
    """

    eps: float | None = None
    theta: float = 1.8
    momentum: float = 0.25
    max_iter: int | None = None
    tol: float = 1e-4
    quad_ratio: float = 1 / 8
    cutoff: float = 2.5
    sinkhorn_tol: float = 1e-2
    sinkhorn_start_tol: float = 5e-2
    sinkhorn_max_iter: int = 100
    neighbour_slack: float = 0.2
    lloyd_steps: int = 4
    crease_correction: bool = True
    metric: str = "euclidean"
    projection: str = "auto"
    feature_angle: float | None = 60.0
    min_distance: float | None = 0.7
    separate_last: int = 8

    # one flat check per field, each with its own message: splitting it would only scatter them
    def __post_init__(self) -> None:  # noqa: C901
        if self.metric not in METRICS:
            raise ValueError(f"metric must be one of {', '.join(METRICS)}, got {self.metric!r}")
        if self.eps is not None:
            positive_float(self.eps, "eps")
        theta = float(self.theta)
        if not (math.isfinite(theta) and 0 < theta < 2):
            raise ValueError(f"theta must lie in (0, 2), got {self.theta!r}")
        if not 0 <= float(self.momentum) < 1:
            raise ValueError(f"momentum must lie in [0, 1), got {self.momentum!r}")
        if self.max_iter is not None:
            positive_int(self.max_iter, "max_iter")
        positive_float(self.tol, "tol")
        if not 0 < float(self.quad_ratio) <= 0.5:
            raise ValueError(f"quad_ratio (n/m) must lie in (0, 1/2], got {self.quad_ratio!r}")
        positive_float(self.cutoff, "cutoff")
        positive_float(self.sinkhorn_tol, "sinkhorn_tol")
        positive_float(self.sinkhorn_start_tol, "sinkhorn_start_tol")
        positive_int(self.sinkhorn_max_iter, "sinkhorn_max_iter")
        if (
            isinstance(self.lloyd_steps, bool)
            or not isinstance(self.lloyd_steps, int)
            or self.lloyd_steps < 0
        ):
            raise ValueError(f"lloyd_steps must be a non-negative integer, got {self.lloyd_steps!r}")
        if not 0 <= float(self.neighbour_slack) <= 2:
            raise ValueError(f"neighbour_slack must lie in [0, 2], got {self.neighbour_slack!r}")
        if self.projection not in ("auto", "closest", "mls"):
            raise ValueError(f"projection must be 'auto', 'closest' or 'mls', got {self.projection!r}")
        if self.min_distance is not None and not 0 < float(self.min_distance) < 1:
            raise ValueError(
                f"min_distance must lie in (0, 1) spacings or be None, got {self.min_distance!r}"
            )
        if (
            isinstance(self.separate_last, bool)
            or not isinstance(self.separate_last, int)
            or self.separate_last < 0
        ):
            raise ValueError(f"separate_last must be a non-negative integer, got {self.separate_last!r}")
        if self.feature_angle is not None and not 0 < float(self.feature_angle) < 180:
            raise ValueError(
                f"feature_angle must lie in (0, 180) degrees or be None, got {self.feature_angle!r}"
            )

    def iteration_cap(self, n_classes: int) -> int:
        """The cap on outer iterations for ``n_classes`` classes."""
        if self.max_iter is not None:
            return int(self.max_iter)
        return 16 if n_classes == 1 else 80


#: Settings that trade a little regularity for about half the time (one class): a coarser
#: quadrature (6 rather than 8 points per sample), 8 outer iterations rather than 16, and the
#: separation of close pairs after the last 4 only. Fixed, not tuned per mesh; the
#: measurements that chose them are in docs/design.md.
FAST_CONFIG = SamplerConfig(quad_ratio=1 / 6, max_iter=8, separate_last=4)

#: The named settings of ``--quality``: the defaults, and :data:`FAST_CONFIG`.
QUALITIES: dict[str, SamplerConfig] = {"default": SamplerConfig(), "fast": FAST_CONFIG}


# The default eps of a planar rectangle (the paper's Table I row eps = 1/150 on the unit
# square) and of a curved surface or point cloud, whose quadrature is less regular than a
# grid and blurs a little more; a smaller eps still lets the two sides of thin parts close in.
PLANAR_EPS = 0.25
SURFACE_EPS = 0.22


def default_eps(surface: Surface | PointSurface) -> float:
    """The relative eps a domain samples with when none is given.

    Parameters
    ----------
    surface : Surface or PointSurface

    Returns
    -------
    float
        ``PLANAR_EPS`` (0.25) for a planar rectangle, ``SURFACE_EPS`` (0.22) otherwise.
    """
    from ..mesh.surface import Surface

    planar = isinstance(surface, Surface) and surface.planar_extent is not None
    return PLANAR_EPS if planar else SURFACE_EPS


def config_for(surface: Surface | PointSurface, config: SamplerConfig | None = None) -> SamplerConfig:
    """``config`` (default settings when None) with its domain defaults filled in: eps."""
    config = config or SamplerConfig()
    if config.eps is None:
        config = dataclasses.replace(config, eps=default_eps(surface))
    return config
