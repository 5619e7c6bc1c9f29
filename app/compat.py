"""The one place that knows the DOLFINx release: 0.5.2 (Debian 12) and 0.9.0 (Debian 13).

Everything else in the project calls these helpers instead of the release-specific API.
"""

import logging

import basix
import dolfinx
import dolfinx.fem.petsc  # noqa: F401  (0.9 no longer imports it with dolfinx.fem)
import dolfinx.io
from dolfinx import fem

DOLFINX_VERSION = dolfinx.__version__
_LEGACY = tuple(int(p) for p in DOLFINX_VERSION.split(".")[:2]) < (0, 7)

if _LEGACY:
    import basix.ufl_wrapper as _basix_ufl
else:
    import basix.ufl as _basix_ufl

_EQUISPACED = basix.LagrangeVariant.equispaced


def quiet_logging():
    """Keep DOLFINx, FFCx and the C compiler's INFO lines off the user's terminal."""
    dolfinx.log.set_log_level(dolfinx.log.LogLevel.WARNING)
    for name in ("ffcx", "UFL", "ufl", "dolfinx"):
        logging.getLogger(name).setLevel(logging.WARNING)
    # cffi lowers the root logger's level while it compiles; filter at the handlers instead.
    for handler in logging.getLogger().handlers:
        handler.setLevel(logging.WARNING)


def lagrange_element(cell, degree, shape=()):
    """Continuous Lagrange element with equispaced nodes (the paper's nodes, Fig. 1).

    ``cell`` is "interval" or "quadrilateral"; ``shape`` is () for a scalar, (n,) for an
    n-vector. Equispaced nodes make nodal values the values at the paper's time points; the
    default variant of basix is GLL-warped for degree 3.
    """
    if _LEGACY:
        element = _basix_ufl.create_element("Lagrange", cell, degree, _EQUISPACED)
        return _basix_ufl.VectorElement(element, size=shape[0]) if shape else element
    return _basix_ufl.element("Lagrange", cell, degree, lagrange_variant=_EQUISPACED,
                              shape=tuple(shape) or None)


def reference_element(cell, degree):
    """The scalar basix element behind :func:`lagrange_element`, for tabulating samples."""
    celltype = getattr(basix.CellType, cell)
    return basix.create_element(basix.ElementFamily.P, celltype, degree, _EQUISPACED)


def function_space(mesh, element):
    """A DOLFINx function space on ``mesh`` for a UFL element."""
    if _LEGACY:
        return fem.FunctionSpace(mesh, element)
    return fem.functionspace(mesh, element)


def compile_forms(forms, jit_options=None):
    """Compile a dict of UFL forms (None entries pass through) with one JIT setting.

    FFCx 0.5 alters the mesh's coordinate element during the first compile of a process,
    which changes the signatures of forms compiled after it and so misses the JIT cache in
    the next run. Computing every signature before the first compile keeps them stable.
    """
    for form in forms.values():
        if form is not None:
            form.signature()
    options = {"jit_params" if _LEGACY else "jit_options": jit_options or {}}
    return {name: None if form is None else fem.form(form, **options)
            for name, form in forms.items()}


def petsc_vec(function):
    """The PETSc vector that shares memory with a DOLFINx Function."""
    return function.vector if _LEGACY else function.x.petsc_vec


def cell_dofs(V):
    """Dofmap as an array of shape (cells on this rank, dofs per cell), block indices."""
    if _LEGACY:
        return _as_table(V.dofmap.list)
    return V.dofmap.list


def geometry_nodes(mesh):
    """Geometry dofmap as an array of shape (cells on this rank, nodes per cell)."""
    return _as_table(mesh.geometry.dofmap) if _LEGACY else mesh.geometry.dofmap


def _as_table(adjacency):
    """A DOLFINx 0.5 AdjacencyList with equal row lengths as a 2D array (also when empty)."""
    offsets = adjacency.offsets
    width = int(offsets[1] - offsets[0]) if len(offsets) > 1 else 1
    return adjacency.array.reshape(len(offsets) - 1, width)


HAS_VTX = hasattr(dolfinx.io, "VTXWriter")  # ADIOS2 output: DOLFINx 0.7+ (Debian 13)


def write_vtx(path, function):
    """The function at its own degree (Q_k nodes and all) as an ADIOS2 .bp folder."""
    with dolfinx.io.VTXWriter(function.function_space.mesh.comm, str(path), [function],
                              engine="BP4") as writer:
        writer.write(0.0)
