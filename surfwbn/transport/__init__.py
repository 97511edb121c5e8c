"""The transport chain on a mesh or a point cloud: quadrature, measures, costs, plans, separation.

Modules: ``quadrature`` (the target measure), ``classes`` (classes, combined classes and
their measures), ``density`` (target densities), ``cost`` (the pair table and euclidean
costs), ``geodesic`` and ``geodesic_cost`` (costs along a mesh), ``sinkhorn`` (the plans),
``separation`` (close pairs pushed apart). The functions named as their modules
(``sinkhorn``, ``geodesic_cost``) are imported from them.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .classes import ClassSpec, PointMeasures, class_spec, point_measures
    from .cost import NeighbourTable, SparseCost, crease_corrected_cost, euclidean_cost, neighbour_table
    from .density import density_masses
    from .geodesic import GeodesicTable, geodesic_table
    from .quadrature import Quadrature, quadrature_spacing, surface_quadrature
    from .separation import Separation, separate
    from .sinkhorn import TransportPlan

# the names import their modules on first use (PEP 562)
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Quadrature": ".quadrature",
        "surface_quadrature": ".quadrature",
        "quadrature_spacing": ".quadrature",
        "ClassSpec": ".classes",
        "PointMeasures": ".classes",
        "class_spec": ".classes",
        "point_measures": ".classes",
        "density_masses": ".density",
        "SparseCost": ".cost",
        "NeighbourTable": ".cost",
        "neighbour_table": ".cost",
        "euclidean_cost": ".cost",
        "crease_corrected_cost": ".cost",
        "GeodesicTable": ".geodesic",
        "geodesic_table": ".geodesic",
        "TransportPlan": ".sinkhorn",
        "Separation": ".separation",
        "separate": ".separation",
    },
)

__all__ = [
    "Quadrature",
    "surface_quadrature",
    "quadrature_spacing",
    "ClassSpec",
    "PointMeasures",
    "class_spec",
    "point_measures",
    "density_masses",
    "SparseCost",
    "NeighbourTable",
    "neighbour_table",
    "euclidean_cost",
    "crease_corrected_cost",
    "GeodesicTable",
    "geodesic_table",
    "TransportPlan",
    "Separation",
    "separate",
]
