"""A script's own space-time forms (``app.wave.main(forms=...)``): checked, in global time,
and guarded by their own operator.

- :func:`check_forms`: the dict a script's forms function returns has the five keys of
  forms/wave.py (an unknown key is named with the close one), each form of its arity;
- :func:`global_time`: the mesh's time coordinate ``SpatialCoordinate(mesh)[time]`` is the
  run's time t in every form, also on a slab mesh that stands for later slabs (t = mesh
  time + tau; ``problem.t`` is that already);
- :func:`element_frequency`: w_max of the form's own spatial operator for the stability guard
  when the script gives no ``w_max``: the element bound ``max_e sqrt(lambda_max(K_e,
  M_e))`` (as for mesh files, app/problems/spatial_mesh.py), with K_e and M_e taken from the
  assembled element matrices of ``a`` on one time element.

Each refusal is one line (:class:`app.common.errors.InputError`, exit code 2).
"""

import difflib
import functools

import numpy as np

from app.common.errors import InputError

__all__ = ["FORM_KEYS", "check_forms", "check_w_max", "element_frequency", "global_time"]

FORM_KEYS = {"a": 2, "a_final": 2, "a_penalty": 2, "L": 1, "L_penalty": 1}  # key: arity
MAY_BE_NONE = ("L", "L_penalty")  # no source; v0 = 0
KEYS_TEXT = "a, a_final, a_penalty, L, L_penalty"


def _refuse(message: str):
    """A refusal of the script's forms (no option to name: the message says what)."""
    raise InputError("", f"the script's forms: {message}")


def check_forms(forms) -> dict:
    """Refuse a forms dict with unknown or missing keys or a form of the wrong arity;
    returns it."""
    if not isinstance(forms, dict):
        _refuse(f"the forms function returned a {type(forms).__name__}, not a dict with "
                f"the keys {KEYS_TEXT}")
    for key in forms:
        if key not in FORM_KEYS:
            lower = {k.lower(): k for k in FORM_KEYS}
            close = [lower[str(key).lower()]] if str(key).lower() in lower else \
                difflib.get_close_matches(str(key), FORM_KEYS, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _refuse(f"unknown key {key!r}{hint}; the keys are {KEYS_TEXT}")
    for key, arity in FORM_KEYS.items():
        if key not in forms:
            _refuse(f"no {key!r}: the dict needs all of {KEYS_TEXT} (L and L_penalty may be "
                    "None: no source, v0 = 0)")
        if forms[key] is None and key in MAY_BE_NONE:
            continue
        _check_arity(key, forms[key], arity)
    return forms


def _check_arity(key: str, form, arity: int) -> None:
    """Refuse what is not a UFL form linear in each of its ``arity`` arguments (v; v and
    u), with the reason UFL gives."""
    import ufl
    from ufl.algorithms import compute_form_data
    from ufl.algorithms.check_arities import ArityMismatch  # a BaseException in UFL 2024

    kind = "bilinear form a(u, v)" if arity == 2 else "linear form L(v)"
    if not isinstance(form, ufl.Form):
        _refuse(f"{key!r} is a {type(form).__name__}, not a UFL form: it must be a {kind} "
                "(an integrand times ufl.dx or ds)")
    numbers = sorted(argument.number() for argument in form.arguments())
    if numbers != list(range(arity)):
        names = "the test function v and the trial function u" if arity == 2 else \
            "the test function v alone"
        _refuse(f"{key!r} has {len(numbers)} argument(s): a {kind} has {names}")
    try:
        compute_form_data(form)  # UFL's own checks, the first FFCx runs (linearity)
    except (Exception, ArityMismatch) as err:  # noqa: BLE001 (UFL's have no common type)
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        _refuse(f"{key!r} is not a {kind}: {reason}")


def global_time(problem, forms: dict) -> dict:
    """The forms with each use of the mesh's time coordinate read as the run's time
    (x[time] + tau; ``problem.t`` is kept as it is, it is that already)."""
    from ufl.algorithms.map_integrands import map_integrand_dags

    mapper = _global_time_class()(problem)
    return {key: None if form is None else map_integrand_dags(mapper, form)
            for key, form in forms.items()}


@functools.cache
def _global_time_class():
    """The UFL MultiFunction of :func:`global_time` (made when UFL is first needed)."""
    import ufl
    from ufl.classes import FixedIndex, SpatialCoordinate
    from ufl.corealg.multifunction import MultiFunction

    class GlobalTime(MultiFunction):
        def __init__(self, problem):
            super().__init__()
            self.time, self.tau, self.t = problem.dimension, problem.tau, problem.t
            x = ufl.SpatialCoordinate(problem.mesh)
            self.x = x + problem.tau * ufl.unit_vector(self.time, x.ufl_shape[0])

        expr = MultiFunction.reuse_if_untouched

        def spatial_coordinate(self, o):
            return self.x  # the whole vector (a component of it: indexed below)

        def indexed(self, o, operand, indices):
            if isinstance(o.ufl_operands[0], SpatialCoordinate) and \
                    all(isinstance(i, FixedIndex) for i in indices):
                return o + self.tau if int(indices[0]) == self.time else o
            return self.reuse_if_untouched(o, operand, indices)

        def sum(self, o, *operands):
            return o if o == self.t else self.reuse_if_untouched(o, *operands)

    return GlobalTime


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
    import dolfinx.fem.petsc
    from mpi4py import MPI

    from app.common.compat import compile_forms, quiet_logging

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
    import scipy.sparse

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
        _refuse("the mass part of 'a' (the term -v_t m u_t) is not positive definite, so "
                "the guard finds no frequency bound: pass w_max=, a function of the values")
    pencil = L @ K @ np.swapaxes(L, 1, 2)
    return float(np.linalg.eigvalsh((pencil + np.swapaxes(pencil, 1, 2)) / 2).max())
