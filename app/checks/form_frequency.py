"""The stability guard of a script's own space-time forms: the largest frequency of their
spatial operator.

When a script gives no ``w_max``, :func:`element_frequency` takes the element bound
``max_e sqrt(lambda_max(K_e, M_e))`` (as for mesh files, app/problems/spatial_mesh.py) from
the assembled element matrices of its form ``a`` on one time element;
:func:`check_w_max` checks a given one.
"""


import numpy as np

from app.common.errors import InputError
from app.problems.user_forms import refuse_forms

__all__ = ["check_w_max", "element_frequency"]


def check_w_max(w_max) -> None:
    """Refuse a ``w_max`` that is not a function of the values."""
    if w_max is not None and not callable(w_max):
        raise InputError("", f"w_max must be a function of the run's values returning the "
                             f"largest frequency of the spatial operator, not a "
                             f"{type(w_max).__name__} (e.g. w_max=lambda values: {w_max!r})")


def element_frequency(problem, form) -> float:
    """max_e sqrt(lambda_max(K_e, M_e)) of the bilinear UFL ``form`` (a script's ``a``) of
    a problem on one time element [t0, t0 + h], in the broken space (collective).

    The form is taken as ``int -v_t m u_t + v c u_t + k(u, v)``: its element matrix A_e
    gives, with u = phi_j, v = phi_i (constant in t), ``h K_e``; with u = phi_j (t - t0),
    v = phi_i (t - t0 - h/2), ``h^3 K_e / 12 - h M_e`` (the damping's ``int (t - t0 - h/2)
    dt`` is 0). A mass part that is not positive definite has no frequencies: refused.
    """
    # deferred: loads DOLFINx, UFL, MPI
    import dolfinx.fem.petsc
    from mpi4py import MPI

    from app.common.compat import quiet_logging
    from app.common.jit import compile_forms

    quiet_logging()
    A = dolfinx.fem.petsc.assemble_matrix(compile_forms({"a": form})["a"])
    A.assemble()
    blocks, times = _element_blocks(A, problem.V)
    A.destroy()
    largest = _largest_eigenvalue(blocks, times, problem.V.dofmap.index_map_bs,
                                  problem.dimension, problem.values["degree"])
    return float(np.sqrt(max(problem.mesh.comm.allreduce(largest, op=MPI.MAX), 0.0)))


def _element_blocks(A, V) -> tuple:
    """The element matrices of a broken space's assembled matrix, (cells, n, n), and the
    DOF coordinates of each cell, (cells, nodes, gdim), of this rank's owned cells."""
    # deferred: loads SciPy
    import scipy.sparse

    # deferred: loads DOLFINx, UFL, MPI
    from app.common.compat import cell_dofs

    bs = V.dofmap.index_map_bs
    cells = V.mesh.topology.index_map(V.mesh.topology.dim).size_local
    nodes = cell_dofs(V)[:cells]
    dofs = (nodes[:, :, None] * bs + np.arange(bs)).reshape(cells, -1)
    indptr, indices, data = A.getValuesCSR()
    start = A.getOwnershipRange()[0]
    owned = len(indptr) - 1
    S = scipy.sparse.csr_matrix((data, indices - start, indptr), shape=(owned, owned))
    n = dofs.shape[1]
    block = S[dofs.ravel()][:, dofs.ravel()].tocoo()
    blocks = np.zeros((cells, n, n))
    blocks[block.row // n, block.row % n, block.col % n] = block.data
    return blocks, V.tabulate_dof_coordinates()[nodes]


def _largest_eigenvalue(blocks, coordinates, bs: int, time: int, degree: int) -> float:
    """max_e lambda_max(K_e, M_e) of this rank's cells (0 without cells).

    The DOFs of a cell go to its spatial nodes by the nearest node of its first time
    level; ``bs`` components a node, ``time`` the index of the time coordinate.
    """
    if not len(blocks):
        return 0.0
    t = coordinates[:, :, time]
    t0, h = t.min(axis=1, keepdims=True), np.ptp(t, axis=1, keepdims=True)
    space = coordinates[:, :, :time]
    count = (degree + 1) ** time  # the spatial nodes of a cell
    first = np.argsort(t, axis=1, kind="stable")[:, :count]
    start = np.take_along_axis(space, first[:, :, None], axis=1)
    node = np.linalg.norm(space[:, :, None, :] - start[:, None, :, :], axis=-1).argmin(axis=2)
    one = (node[:, :, None] == np.arange(count)).astype(float)       # (cells, nodes, count)
    one = np.einsum("cpi,ab->cpaib", one, np.eye(bs)).reshape(len(t), t.shape[1] * bs, -1)
    shift = np.repeat(t - t0, bs, axis=1)[:, :, None]
    h = h[:, :, None]
    K = np.einsum("cpi,cpq,cqj->cij", one, blocks, one) / h
    mixed = np.einsum("cpi,cpq,cqj->cij", one * (shift - h / 2), blocks, one * shift)
    M = (K * h**3 / 12 - mixed) / h
    K, M = (K + np.swapaxes(K, 1, 2)) / 2, (M + np.swapaxes(M, 1, 2)) / 2
    try:
        L = np.linalg.inv(np.linalg.cholesky(M))
    except np.linalg.LinAlgError:
        refuse_forms("the mass part of 'a' (the term -v_t m u_t) is not positive definite, so "
                "the guard finds no frequency bound: pass w_max=, a function of the values")
    pencil = L @ K @ np.swapaxes(L, 1, 2)
    return float(np.linalg.eigvalsh((pencil + np.swapaxes(pencil, 1, 2)) / 2).max())
