"""3D elastodynamics through the time integrator (app/integrator.py): a standing mode in a box.

``rho u_tt + C u_t = div sigma(u)``, ``sigma = 2 mu eps(u) + lambda tr(eps(u)) I``
(forms/elasticity.py's Hooke law), on [0, L] x [0, W] x [0, D] with rollers on every face
(the normal displacement zero, through sub-space DirichletBCs; no tangential traction). The
damping is Rayleigh's, ``C = alpha rho M + beta K`` (the integrator folds it into the time
pencil). Hexahedra Q1/Q2 from dolfinx's create_box, or tetrahedra P1/P2 from create_box
with CellType.tetrahedron (no .msh file is read)::

    /usr/bin/python3 examples/elastodynamics3d.py --cell hexahedron --space-degree 2 --n 4 \\
        --degree 2 --t-end 0.5 --elements 20 --mode pressure

It prints one JSON line: the L2 errors of u and v at T against the exact mode, and the
integrator's report. With a = pi/L, b = pi/W, c = pi/D::

    pressure: S = (a sin(a x) cos(b y) cos(c z), b cos(a x) sin(b y) cos(c z),
                   c cos(a x) cos(b y) sin(c z)) / kappa,  kappa^2 = a^2 + b^2 + c^2
    shear:    S = (-b sin(a x) cos(b y), a cos(a x) sin(b y), 0) / kappa,  kappa^2 = a^2 + b^2

Each normal component has a sine that vanishes on its faces and every tangential stress has
one too, so the rollers and the natural condition hold. ``div sigma(S) = -(lambda + 2 mu)
kappa^2 S`` (pressure: S = -grad(phi)/kappa) or ``-mu kappa^2 S`` (shear: div S = 0), so
u = S T(t) with ``T'' + (alpha + beta w^2) T' + w^2 T = 0``, w = c_p kappa or c_s kappa, u0 = S,
v0 = 0: T = exp(-s t) (cos(w_d t) + s / w_d sin(w_d t)), s = (alpha + beta w^2)/2,
w_d^2 = w^2 - s^2 (refused unless s < w).
"""

import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.common.errors import SMALLEST, InputError  # noqa: E402
from app.inputs.options import Option, resolve, run_program  # noqa: E402

PROG = "/usr/bin/python3 examples/elastodynamics3d.py"
OPTIONS = [
    Option("length", "float", "box length L (x)", 1.0, minimum=0.0, smallest=SMALLEST),
    Option("width", "float", "box width W (y)", 1.0, minimum=0.0, smallest=SMALLEST),
    Option("depth", "float", "box depth D (z)", 1.0, minimum=0.0, smallest=SMALLEST),
    Option("n", "int", "cells per direction (a tetrahedral box has 6 a cube)", 2, minimum=1,
           exclusive_minimum=False),
    Option("nz", "int", "cells in z (default: --n; the shear mode is constant in z, so one "
                        "cell resolves it)", None, minimum=1, exclusive_minimum=False),
    Option("cell", "choice", "the cells", "hexahedron", choices=("hexahedron", "tetrahedron")),
    Option("space_degree", "choice", "degree of P_k (tetrahedra) or Q_k (hexahedra)", 1,
           choices=(1, 2)),
    Option("degree", "choice", "degree k of PWR in time", 2, choices=(1, 2, 3)),
    Option("t_end", "float", "final time T", 0.5, minimum=0.0, smallest=SMALLEST),
    Option("elements", "int", "number of time elements", 20, minimum=1, exclusive_minimum=False),
    Option("stabilization", "choice", "none or projection", "none",
           choices=("none", "projection")),
    Option("eps", "float", "penalty parameter epsilon", 1e-12, minimum=1e-100),
    Option("allow_unstable", "flag", "step even when the stability guard refuses the "
                                     "time elements (plain PWR beyond w_max h's limit)"),
    Option("solver", "choice", "the spatial solver (default: PETSc's LU on one rank, MUMPS on "
                               "several)", None, choices=("mumps", "superlu_dist", "petsc")),
    Option("rho", "float", "density rho", 1.0, minimum=0.0, smallest=SMALLEST),
    Option("lame_lambda", "float", "Lame's first parameter lambda (> -2 mu / 3)", 1.0),
    Option("lame_mu", "float", "shear modulus mu", 1.0, minimum=0.0, smallest=SMALLEST),
    Option("mode", "choice", "the standing mode", "pressure", choices=("pressure", "shear")),
    Option("rayleigh_alpha", "float", "Rayleigh damping: alpha of alpha rho M", 0.0,
           minimum=0.0, exclusive_minimum=False),
    Option("rayleigh_beta", "float", "Rayleigh damping: beta of beta K", 0.0, minimum=0.0,
           exclusive_minimum=False),
]


class BoxMode:
    """The standing mode of the roller box (the module's docstring) for a run's options."""

    def __init__(self, values):
        self.values = values
        self.a, self.b, self.c = (math.pi / values[key] for key in ("length", "width", "depth"))
        pressure = values["mode"] == "pressure"
        self.kappa = math.sqrt(self.a**2 + self.b**2 + (self.c**2 if pressure else 0.0))
        modulus = values["lame_lambda"] + 2 * values["lame_mu"] if pressure \
            else values["lame_mu"]
        self.w = math.sqrt(modulus / values["rho"]) * self.kappa
        self.s = (values["rayleigh_alpha"] + values["rayleigh_beta"] * self.w**2) / 2
        if not self.s < self.w:
            raise InputError("rayleigh_alpha", f"the mode's exact solution is underdamped: "
                                               f"alpha + beta w^2 < 2 w = {2 * self.w:.6g}")
        self.wd = math.sqrt(self.w**2 - self.s**2)

    def shape(self, lib, x, y, z):
        """S(x, y, z) as three components, with ``lib`` numpy or ufl."""
        a, b, c, k = self.a, self.b, self.c, self.kappa
        if self.values["mode"] == "pressure":
            return [a / k * lib.sin(a * x) * lib.cos(b * y) * lib.cos(c * z),
                    b / k * lib.cos(a * x) * lib.sin(b * y) * lib.cos(c * z),
                    c / k * lib.cos(a * x) * lib.cos(b * y) * lib.sin(c * z)]
        return [-b / k * lib.sin(a * x) * lib.cos(b * y),
                a / k * lib.cos(a * x) * lib.sin(b * y), 0.0 * x]

    def factors(self, t):
        """T(t) and T'(t)."""
        decay = math.exp(-self.s * t)
        return (decay * (math.cos(self.wd * t) + self.s / self.wd * math.sin(self.wd * t)),
                -decay * self.w**2 / self.wd * math.sin(self.wd * t))


def box_space(values, comm):
    """The box mesh of the run's cells and the vector P_k / Q_k space on it."""
    import dolfinx.mesh

    from app.common.compat import lagrange_element
    from app.common.jit import function_space

    cell = getattr(dolfinx.mesh.CellType, values["cell"])
    mesh = dolfinx.mesh.create_box(comm, [[0.0, 0.0, 0.0], [values["length"], values["width"],
                                                            values["depth"]]],
                                   [values["n"], values["n"], values["nz"] or values["n"]], cell)
    return function_space(mesh, lagrange_element(values["cell"], values["space_degree"],
                                                 (3,)))


def rollers(V, values):
    """Zero normal displacement on the six faces: component i fixed on the faces normal to
    axis i (one DirichletBC a face)."""
    import dolfinx.mesh

    from app.common.compat import component_dirichletbc

    mesh, fdim = V.mesh, V.mesh.topology.dim - 1
    bcs = []
    for axis, key in enumerate(("length", "width", "depth")):
        for at in (0.0, values[key]):
            facets = dolfinx.mesh.locate_entities_boundary(
                mesh, fdim, lambda X, axis=axis, at=at: np.isclose(X[axis], at))
            bcs.append(component_dirichletbc(V, axis, fdim, facets)[0])
    return bcs


def _integrator(V, values, mode, rho, k, c):
    """The integrator of the box's forms and rollers from the mode's shape at rest."""
    import ufl

    from app.integrator import PWRIntegrator

    return PWRIntegrator(
        V, m=lambda u, w: rho * ufl.inner(u, w) * ufl.dx, k=k, c=c, bcs=rollers(V, values),
        u0=lambda X: np.stack(mode.shape(np, *X)), degree=values["degree"],
        h=values["t_end"] / values["elements"], stabilization=values["stabilization"],
        eps=values["eps"], solver=values["solver"],
        allow_unstable=bool(values["allow_unstable"]))


def solve(values, comm):
    """Run the integrator to T: (the integrator, {"u_l2_error", "v_l2_error"} at T)."""
    import ufl
    from dolfinx import fem

    from app.common.jit import compile_forms
    from forms.elasticity import spatial_stiffness

    mode = BoxMode(values)
    V = box_space(values, comm)
    rho = values["rho"]
    lam, mu = (fem.Constant(V.mesh, float(values[key])) for key in ("lame_lambda", "lame_mu"))
    alpha, beta = values["rayleigh_alpha"], values["rayleigh_beta"]

    def k(u, w):
        return spatial_stiffness(u, w, lam, mu)

    def c(u, w):  # the terms that are there: UFL drops 0 * form to a form of no domain
        terms = ([alpha * rho * ufl.inner(u, w) * ufl.dx] if alpha else []) + \
            ([beta * k(u, w)] if beta else [])
        return sum(terms[1:], terms[0])

    try:
        integrator = _integrator(V, values, mode, rho, k, c if alpha or beta else None)
    except InputError as err:  # the guard's h is --t-end / --elements here
        if err.key != "h":
            raise
        raise InputError("elements", err.message.replace("h must", "h = T / elements must")
                         .replace("stabilization='projection'", "--stabilization projection")
                         .replace("allow_unstable=True", "--allow-unstable")) from None
    integrator.run(values["t_end"])
    x = ufl.SpatialCoordinate(V.mesh)
    shape = ufl.as_vector(mode.shape(ufl, *x))
    errors = {}
    for key, function, factor in zip(("u_l2_error", "v_l2_error"),
                                     (integrator.u, integrator.v), mode.factors(integrator.t)):
        difference = function - factor * shape
        form = compile_forms({"e": ufl.inner(difference, difference) * ufl.dx(
            metadata={"quadrature_degree": 2 * values["space_degree"] + 2})})["e"]
        errors[key] = math.sqrt(comm.allreduce(fem.assemble_scalar(form)))
    return integrator, errors


def main(argv):
    from mpi4py import MPI

    values = resolve(OPTIONS, argv, PROG, __doc__.split("\n")[0], "elastodynamics3d")
    if not 3 * values["lame_lambda"] + 2 * values["lame_mu"] > 0:
        raise InputError("lame_lambda", "the bulk modulus lambda + 2 mu/3 must be > 0")
    BoxMode(values)  # the damping check, before any DOLFINx work
    integrator, errors = solve(values, MPI.COMM_WORLD)
    report = {**errors, **integrator.report()}
    report["time_pencil_shifts"] = None if report["time_pencil_shifts"] is None else \
        [[mu.real, mu.imag] for mu in report["time_pencil_shifts"]]
    integrator.destroy()
    if MPI.COMM_WORLD.rank == 0:
        print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(run_program(PROG, main, sys.argv[1:]))
