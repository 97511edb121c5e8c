"""Analysis of point sets: spacing statistics, spectra and reference sets (pure, no plotting).

- :mod:`.spacing`: nearest-neighbour spacing relative to d_hex, capacity, coverage,
  orientational order, conflicts ratios;
- :mod:`.plane_spectrum`: PSA-style spectra of planar sets on the unit torus;
- :mod:`.dda`: differential domain analysis (DDA) of samples on a surface;
- :mod:`.reference`: reference point sets with known spacing and spectra;
- :mod:`.report`: every statistic of one point set on a prepared domain.
"""

from .dda import DifferentialSpectrum, differential_spectrum
from .plane_spectrum import (
    Periodogram,
    PlaneSpectrum,
    RadialDistribution,
    RadialPower,
    blackman,
    effective_nyquist,
    oscillation,
    periodogram,
    plane_spectrum,
    radial_distribution_torus,
    radial_power,
    ring_statistics,
)
from .reference import dart_throwing, hex_lattice, jittered_grid, random_on_surface, random_square
from .report import (
    Domain,
    SetAnalysis,
    analyze_points,
    boundary_distance,
    dda_summary,
    local_density,
    make_domain,
)
from .spacing import (
    CapacityStats,
    SpacingStats,
    bond_orientational_order,
    capacity_stats,
    captured_areas,
    centroid_conflicts_ratio,
    conflicts_ratio,
    coverage_radius,
    hex_spacing,
    interior_mask_square,
    low_frequency_power,
    orientational_order,
    plan_conflicts_ratio,
    relative_radius,
    same_sheet_stats,
    spacing_stats,
)

__all__ = [
    # spacing
    "SpacingStats",
    "hex_spacing",
    "spacing_stats",
    "same_sheet_stats",
    "capacity_stats",
    "captured_areas",
    "CapacityStats",
    "bond_orientational_order",
    "interior_mask_square",
    "low_frequency_power",
    "conflicts_ratio",
    "centroid_conflicts_ratio",
    "plan_conflicts_ratio",
    "relative_radius",
    "coverage_radius",
    "orientational_order",
    # plane_spectrum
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
    # dda
    "DifferentialSpectrum",
    "differential_spectrum",
    # reference
    "hex_lattice",
    "random_square",
    "jittered_grid",
    "dart_throwing",
    "random_on_surface",
    # report
    "Domain",
    "make_domain",
    "SetAnalysis",
    "analyze_points",
    "dda_summary",
    "local_density",
    "boundary_distance",
]
