"""Wasserstein blue-noise sampling: the constrained Wasserstein barycenter of Qin et al. 2017.

The samples X (n points, mass 1/n each) minimise the entropy-regularised transport cost
to the surface's area measure nu, discretised by a quadrature (Y, q):

.. math::

    X = \\arg\\min_X \\; \\min_{P \\in \\Gamma(q, a)} \\langle D(X, Y), P \\rangle - \\varepsilon H(P),
    \\qquad D_{jk} = \\lVert y_j - x_k \\rVert^2 .

Each outer iteration computes the plan P for the current X by Sinkhorn (Eq. 13-14), moves
every sample towards the barycentre of the mass it receives (Eq. 15),

.. math::

    x_k \\leftarrow (1 - \\theta) x_k + \\theta \\, \\frac{\\sum_j P_{jk} y_j}{\\sum_j P_{jk}},

and projects it back onto the surface; a step theta above 1 over-relaxes. Dividing by the
received mass rather than the nominal 1/n of Eq. 15 keeps samples on the domain when the
plan is not fully converged.
With several classes (Section 3.2) there is one plan per class and combined class, and
each sample moves to the weighted mean of the barycentres of its measures (Eq. 16).

The loop is exposed as :func:`prepare`, :func:`initial_state` and :func:`step` so that a
viewer can drive it one iteration at a time; :func:`sample_surface` runs it to the end.

Modules: ``config`` (settings), ``problem`` (the problem, state and result types),
``memory`` (the peak-memory estimate), ``preparation`` (set-up), ``start`` (start layouts),
``iteration`` (one step), ``run`` (the driver).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .config import (
        FAST_CONFIG,
        PLANAR_EPS,
        QUALITIES,
        SURFACE_EPS,
        SamplerConfig,
        config_for,
        default_eps,
    )
    from .iteration import desired_centroids, separate_close_pairs, step
    from .memory import check_memory, memory_estimate
    from .preparation import prepare
    from .problem import SampleResult, SamplerState, SamplingProblem, SeedLike, quadrature_masses_of
    from .run import SamplingWarning, finish_run, result_from_state, sample_surface
    from .start import initial_state

# Imported on first use (PEP 562): the settings (``config``) load without scipy and numba,
# so that the command line builds its help texts from SamplerConfig cheaply.
_MODULES = {
    ".config": (
        "FAST_CONFIG",
        "QUALITIES",
        "PLANAR_EPS",
        "SURFACE_EPS",
        "SamplerConfig",
        "config_for",
        "default_eps",
    ),
    ".iteration": ("desired_centroids", "separate_close_pairs", "step"),
    ".memory": ("memory_estimate", "check_memory"),
    ".preparation": ("prepare",),
    ".problem": ("SampleResult", "SamplerState", "SamplingProblem", "SeedLike", "quadrature_masses_of"),
    ".run": ("SamplingWarning", "finish_run", "result_from_state", "sample_surface"),
    ".start": ("initial_state",),
}
__getattr__, __dir__ = lazy_exports(
    __name__, {name: module for module, names in _MODULES.items() for name in names}
)

__all__ = [
    "SamplerConfig",
    "FAST_CONFIG",
    "QUALITIES",
    "SamplingProblem",
    "SamplerState",
    "SampleResult",
    "SeedLike",
    "prepare",
    "initial_state",
    "step",
    "finish_run",
    "separate_close_pairs",
    "sample_surface",
    "memory_estimate",
    "check_memory",
    "SamplingWarning",
    "result_from_state",
    "desired_centroids",
    "quadrature_masses_of",
    "default_eps",
    "config_for",
    "PLANAR_EPS",
    "SURFACE_EPS",
]
