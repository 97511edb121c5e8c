"""Entropic optimal transport on a sparse kernel: stabilised Sinkhorn (iterative Bregman
projections).

Solves the paper's Eq. 13 for one measure pair,

.. math::

    \\min_{P \\geq 0} \\; \\langle C, P \\rangle + \\varepsilon \\sum_{jk} P_{jk} (\\log P_{jk} - 1)
    \\quad \\text{s.t.} \\quad P \\mathbf{1} = b, \\; P^\\top \\mathbf{1} = a,

on the pairs kept in a :class:`~surfwbn.transport.cost.SparseCost` (rows: quadrature points with masses
``b``; columns: samples with masses ``a``). The plan has the form
P_jk = v_j K_jk u_k with K_jk = exp((g_j + f_k - C_jk) / eps) built from potentials f, g
(log-domain stabilisation): each solve starts with an exact c-transform for g, iterates on
the scalings u, v and absorbs them into the potentials whenever they grow large, so kernel
entries stay of the order of the plan entries and never overflow; the potentials
warm-start the next solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import _kernels
from .cost import SparseCost

__all__ = ["TransportPlan", "sinkhorn"]

# Scalings are absorbed into the potentials (and the kernel rebuilt) beyond this factor.
_ABSORB_LIMIT = 1e15


@dataclass(frozen=True)
class TransportPlan:
    """Result of :func:`sinkhorn`: the plan P = diag(v) K diag(u) and its potentials.

    Attributes
    ----------
    kernel : (m, n) scipy.sparse.csr_matrix
        Stabilised kernel K (float32), one row per quadrature point, with the pairs of the
        cost in their order.
    row_scale : (m,) float array
        Scaling v of the quadrature points.
    column_scale : (n,) float array
        Scaling u of the samples.
    sample_potential : (n,) float array
        Dual potential f of the samples (units of cost), scalings absorbed.
    quad_potential : (m,) float array
        Dual potential g of the quadrature points, scalings absorbed.
    marginal_error : float
        L1 distance between the plan's sample marginal and ``a``; the quadrature marginal is
        exact up to rounding (the last projection is onto it).
    iterations : int
        Sinkhorn sweeps done.
    converged : bool
        Whether ``marginal_error <= tol`` was reached within ``max_iter`` sweeps.
    cost : float
        Transport cost <C, P>.
    """

    kernel: sp.csr_matrix
    row_scale: np.ndarray
    column_scale: np.ndarray
    sample_potential: np.ndarray
    quad_potential: np.ndarray
    marginal_error: float
    iterations: int
    converged: bool
    cost: float

    @property
    def values(self) -> np.ndarray:
        """Plan entries P_jk of the cost's pairs, in its CSR order, shape (n_pairs,) float64."""
        rows = np.repeat(np.arange(self.kernel.shape[0]), np.diff(self.kernel.indptr))
        return (
            self.kernel.data.astype(np.float64)
            * self.row_scale[rows]
            * self.column_scale[self.kernel.indices]
        )

    def sample_marginal(self) -> np.ndarray:
        """Mass received by each sample, P^T 1, shape (n,)."""
        return self.column_scale * (self.kernel.T @ self.row_scale)

    def quad_marginal(self) -> np.ndarray:
        """Mass sent by each quadrature point, P 1, shape (m,)."""
        return self.row_scale * (self.kernel @ self.column_scale)

    def transpose_apply(self, values: np.ndarray) -> np.ndarray:
        """P^T @ values for a (m,) or (m, d) array: e.g. mass-weighted sums of positions."""
        scaled = values * (self.row_scale[:, None] if values.ndim == 2 else self.row_scale)
        result = self.kernel.T @ scaled
        return result * (self.column_scale[:, None] if values.ndim == 2 else self.column_scale)

    def to_dense(self) -> np.ndarray:
        """The plan as a dense (m, n) array (small problems and tests only)."""
        return (sp.diags(self.row_scale) @ self.kernel @ sp.diags(self.column_scale)).toarray()


def _quad_ctransform(
    cost_over_eps: np.ndarray, f_over_eps: np.ndarray, log_b: np.ndarray, indptr: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Exact projection onto the quadrature marginal (a c-transform in the log domain).

    On pairs in CSR order (no empty row), returns g / eps with
    g_j = eps log b_j - eps log sum_k exp((f_k - C_jk) / eps), and the kernel
    exp((f_k + g_j - C_jk) / eps) of every pair, whose rows then sum to b_j exactly. One
    exp per pair, shifted by the row maximum so nothing overflows.
    """
    logits = f_over_eps - cost_over_eps
    starts = indptr[:-1]
    row_max = np.maximum.reduceat(logits, starts)
    kernel = np.exp(logits - row_max[rows])
    row_sum = np.add.reduceat(kernel, starts, dtype=np.float64)
    kernel *= (np.exp(log_b) / row_sum).astype(kernel.dtype)[rows]
    return log_b - row_max - np.log(row_sum), kernel


def sinkhorn(
    cost: SparseCost,
    sample_masses: np.ndarray,
    quad_masses: np.ndarray,
    eps: float,
    *,
    sample_potential: np.ndarray | None = None,
    tol: float = 1e-3,
    max_iter: int = 1000,
) -> TransportPlan:
    """Entropic transport plan between samples and quadrature points on a sparse cost.

    Parameters
    ----------
    cost : SparseCost
        Costs C_jk of the kept pairs (float32), in CSR order.
    sample_masses : (n,) float array
        Target sample marginal a (sums to 1).
    quad_masses : (m,) float array
        Target quadrature marginal b (sums to 1), all positive.
    eps : float
        Entropic regularisation, in the units of the cost (squared length).
    sample_potential : (n,) float array, optional
        Warm start for f (e.g. the previous outer iteration's). The quadrature potential
        is always recomputed from it exactly (a c-transform), since the samples moved.
    tol : float
        Stop when the L1 sample-marginal error is at most this.
    max_iter : int
        Cap on Sinkhorn sweeps.

    Returns
    -------
    TransportPlan

    References
    ----------
    Qin et al. 2017, Eqs. 13-14 and Fig. 3 lines 24-32; Schmitzer 2019, "Stabilized sparse
    scaling algorithms for entropy regularized transport problems" (absorption).

    Examples
    --------
    >>> import numpy as np
    >>> from surfwbn.transport.cost import euclidean_cost, neighbour_table
    >>> rng = np.random.default_rng(0)
    >>> x, y = rng.random((5, 3)), rng.random((40, 3))
    >>> c = euclidean_cost(neighbour_table(x, y, np.inf), x, y, np.inf)
    >>> c.table.n_pairs
    200
    >>> plan = sinkhorn(c, np.full(5, 0.2), np.full(40, 1 / 40), eps=0.05, tol=1e-6)
    >>> bool(np.allclose(plan.sample_marginal(), 0.2, atol=1e-6))
    True
    """
    table = cost.table
    m, n = len(table.indptr) - 1, len(sample_masses)
    f = np.zeros(n) if sample_potential is None else np.array(sample_potential, dtype=np.float64)
    log_b = np.log(quad_masses)
    cost_over_eps = (cost.cost / np.float32(eps)).astype(np.float32)

    def absorb_kernel(f: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        # float32 halves the memory traffic of the exp and the matvecs; potentials stay float64
        if _kernels.AVAILABLE:
            g_over_eps, values = _kernels.quad_ctransform(
                cost_over_eps, (f / eps).astype(np.float32), log_b, table.indptr, table.indices
            )
        else:
            f_over_eps = (f / eps).astype(np.float32)[table.indices]
            g_over_eps, values = _quad_ctransform(cost_over_eps, f_over_eps, log_b, table.indptr, table.rows)
        kernel = sp.csr_matrix((values, table.indices, table.indptr), shape=(m, n))
        return eps * g_over_eps, kernel

    g, kernel = absorb_kernel(f)
    kernel_t = kernel.T
    target_a = sample_masses.astype(np.float32)
    target_b = quad_masses.astype(np.float32)
    u = np.ones(n, dtype=np.float32)
    v = np.ones(m, dtype=np.float32)
    iterations = 0
    converged = False
    while True:
        column = kernel_t @ v
        error = float(np.abs(u * column - target_a).sum(dtype=np.float64))
        if error <= tol:
            converged = True
            break
        if iterations >= max_iter:
            break
        # the scalings are formed in float64: a sample whose kernel column is tiny (far
        # from every quadrature point it is paired with) would overflow float32; it is
        # absorbed into f before the kernel sees it
        with np.errstate(divide="ignore"):
            u_wide = np.where(column > 0, target_a / column.astype(np.float64), 1.0)
        iterations += 1
        if u_wide.max() <= _ABSORB_LIMIT:
            u = u_wide.astype(np.float32)
            with np.errstate(divide="ignore"):
                v_wide = target_b / (kernel @ u).astype(np.float64)
            if np.isfinite(v_wide).all() and v_wide.max() <= _ABSORB_LIMIT:
                v = v_wide.astype(np.float32)
                continue
        else:
            u = u_wide
        f = f + eps * np.log(u)
        g, kernel = absorb_kernel(f)
        kernel_t = kernel.T
        u = np.ones(n, dtype=np.float32)
        v = np.ones(m, dtype=np.float32)

    weighted = sp.csr_matrix((kernel.data * cost.cost, table.indices, table.indptr), shape=(m, n))
    transport_cost = float(np.dot(v.astype(np.float64), weighted @ u))
    return TransportPlan(
        kernel=kernel,
        row_scale=v.astype(np.float64),
        column_scale=u.astype(np.float64),
        sample_potential=f + eps * np.log(u),
        quad_potential=g + eps * np.log(v),
        marginal_error=error,
        iterations=iterations,
        converged=converged,
        cost=transport_cost,
    )
