"""Elastodynamics through the wave program: a vector displacement on the (x, y, t) mesh.

``rho (u_tt + c u_t) = div sigma(u)``, plane strain, ``sigma = 2 mu eps(u) + lambda tr(eps(u))
I``, on [0, L] x [0, H] with roller sides (u_x = 0 on x = 0, L; u_y = 0 on y = 0, H; no
tangential traction). The weak form is forms/elasticity.py; the problem below
(:class:`ElasticProblem`, a :class:`app.problems.wave_problem.WaveProblem`) gives the vector Q_k
space, the rollers (Dirichlet data on one component each) and the initial data. The mesh,
the penalty, the guard, the solve, slabs, mpirun, ``--final-csv`` (x,y,ux,uy,vx,vy) and
``--json`` are those of ``python -m app.wave``::

    /usr/bin/python3 examples/elastodynamics.py --lame-lambda 2 --lame-mu 1 --length 2 --height 1 \\
        --nx 8 --ny 4 --degree 2 --t-end 1 --elements 30 --final-csv out/el.csv

The data is a standing mode, exact (``--mode``). With a = pi/L, b = pi/H, k^2 = a^2 + b^2
and phi = cos(a x) cos(b y)::

    pressure: S = -grad(phi) / k = (a sin(a x) cos(b y), b cos(a x) sin(b y)) / k
    shear:    S = curl(phi) / k  = (-b sin(a x) cos(b y), a cos(a x) sin(b y)) / k

Both meet the rollers: S_x has sin(a x), zero at x = 0, L; S_y has sin(b y), zero at y = 0,
H; and sigma_xy = mu (d_y S_x + d_x S_y) is a multiple of sin(a x) sin(b y), zero on every
side, so the natural condition holds too. div sigma(S) = (lambda + mu) grad(div S) +
mu lap(S), with lap S = -k^2 S: for the pressure mode div S = k phi and grad(div S) = -k^2 S,
so div sigma = -(lambda + 2 mu) k^2 S; for the shear mode div S = 0, so div sigma = -mu k^2
S. Hence u = S T(t) with T'' + c T' + w^2 T = 0, w = c_p k (pressure, c_p = sqrt((lambda +
2 mu) / rho)) or c_s k (shear, c_s = sqrt(mu / rho)). ``--start displacement``: u0 = S,
v0 = 0; ``--start velocity``: u0 = 0, v0 = w S. Undamped, T = cos(w t) or sin(w t); with
damping c < 2 w, w_d = sqrt(w^2 - c^2/4), T = exp(-c t/2) (cos(w_d t) + c/(2 w_d)
sin(w_d t)) or exp(-c t/2) w sin(w_d t)/w_d.

The guard's w_max is c_p times the wave's bound of Q_k on the rectangle (measured above the
largest frequency of free elastic Q_k rectangles, tests/test_elastodynamics.py). Refused
here: the wave's scalar data options (the mode is the data), field outputs (--xdmf, --vtx,
--plot write scalar fields), the baselines (--method), one space dimension.
"""

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app import wave  # noqa: E402
from app.common.errors import SMALLEST, InputError  # noqa: E402
from app.inputs.options import Option, run_program  # noqa: E402
from app.problems.wave_problem import WaveProblem  # noqa: E402

PROG = "/usr/bin/python3 examples/elastodynamics.py"
# the wave's options whose job the example does itself: data, sides, the wave speed
SET_HERE = ("u0", "v0", "force", "exact", "left", "right", "bottom", "top", "alpha")
ROLLERS = (("left", 0), ("right", 0), ("bottom", 1), ("top", 1))  # side, fixed component
# the example's own options, read like the program's (command line or scene keys)
OPTIONS = [
    Option("rho", "float", "density rho", 1.0, minimum=0.0, smallest=SMALLEST),
    Option("lame_lambda", "float", "Lame's first parameter lambda (> -2 mu / 3)", 1.0),
    Option("lame_mu", "float", "shear modulus mu", 1.0, minimum=0.0, smallest=SMALLEST),
    Option("mode", "choice", "the standing mode of the data", "pressure",
           choices=("pressure", "shear")),
    Option("start", "choice", "its start: from a displacement or from a velocity",
           "displacement", choices=("displacement", "velocity")),
]


@dataclass(frozen=True)
class Material:
    """Density and Lame parameters of an isotropic material."""

    rho: float
    lame_lambda: float
    lame_mu: float

    @classmethod
    def of(cls, values):
        """The material of a run's options."""
        return cls(values["rho"], values["lame_lambda"], values["lame_mu"])

    def check(self):
        """A density > 0 and a stable material: mu > 0 and a bulk modulus lambda + 2 mu / 3
        > 0 (Poisson's ratio in (-1, 1/2)); plane strain then has a positive energy."""
        if not self.rho > 0:
            raise InputError("rho", f"the density must be > 0, got {self.rho!r}")
        if not self.lame_mu > 0:
            raise InputError("lame_mu", f"the shear modulus must be > 0, got {self.lame_mu!r}")
        if not 3 * self.lame_lambda + 2 * self.lame_mu > 0:
            raise InputError("lame_lambda", f"{self.lame_lambda!r} with mu = {self.lame_mu!r}"
                                            " is not a material: the bulk modulus lambda + "
                                            "2 mu/3 must be > 0")

    @property
    def pressure_speed(self):
        return math.sqrt((self.lame_lambda + 2 * self.lame_mu) / self.rho)

    @property
    def shear_speed(self):
        return math.sqrt(self.lame_mu / self.rho)


@dataclass(frozen=True)
class StandingMode:
    """The (1, 1) standing mode of the roller rectangle (the module's docstring)."""

    material: Material
    kind: str  # "pressure" or "shear"
    start: str  # "displacement" or "velocity"

    @classmethod
    def of(cls, values):
        """The mode (and its material) of a run's options."""
        return cls(Material.of(values), values["mode"], values["start"])

    def numbers(self, values):
        """(a, b, k, w) of the run's rectangle."""
        a, b = math.pi / values["length"], math.pi / values["height"]
        k = math.hypot(a, b)
        speed = self.material.pressure_speed if self.kind == "pressure" else \
            self.material.shear_speed
        return a, b, k, speed * k

    def shape(self, lib, values, x, y):
        """S(x, y) as two components, with ``lib`` numpy or ufl."""
        a, b, k, _ = self.numbers(values)
        sx, sy = lib.sin(a * x) * lib.cos(b * y), lib.cos(a * x) * lib.sin(b * y)
        if self.kind == "pressure":
            return a / k * sx, b / k * sy
        return -b / k * sx, a / k * sy

    def time_factor(self, lib, values, t, rate=False):
        """T(t), or T'(0) = v0 / S with ``rate``."""
        w, c = self.numbers(values)[3], values["damping"]
        if rate:
            return 0.0 if self.start == "displacement" else w
        wd = math.sqrt(w**2 - c**2 / 4)
        decay = lib.exp(-c / 2 * t)
        if self.start == "displacement":
            return decay * (lib.cos(wd * t) + c / (2 * wd) * lib.sin(wd * t))
        return decay * w * lib.sin(wd * t) / wd

    def u(self, lib, values, x, y, t):
        factor = self.time_factor(lib, values, t)
        return [s * factor for s in self.shape(lib, values, x, y)]


class ElasticProblem(WaveProblem):
    """The wave problem's machinery for a vector displacement with roller sides; the mode
    and its material come from the run's options (:class:`StandingMode`)."""

    @property
    def mode(self):
        return StandingMode.of(self.values)

    @classmethod
    def value_shape(cls, dimension):
        return (dimension,)

    @classmethod
    def check(cls, values):
        """A material, two space dimensions, the mode as the data, no scalar field outputs."""
        Material.of(values).check()
        if values["mesh"] is not None or values["boundary"]:
            key = "mesh" if values["mesh"] is not None else "boundary"
            raise InputError(key, "elastodynamics runs on the rectangle with roller sides: "
                                  "give --height and --ny")
        if values["height"] is None:
            raise InputError("height", "elastodynamics runs on the rectangle: give --height "
                                       "and --ny")
        defaults = {option.key: option.default for option in wave.OPTIONS}
        for key in SET_HERE:
            given = getattr(values[key], "text", values[key])
            if given != defaults[key]:
                raise InputError(key, "is set by the elastodynamics example (a standing mode "
                                      "on roller sides): choose it with --mode and --start")
        if values["method"] != "pwr":
            raise InputError("method", "the baselines solve the scalar wave: the "
                                       "elastodynamics example runs PWR only")
        for key in ("xdmf", "vtx", "plot"):
            if values[key] is not None:
                raise InputError(key, "writes a scalar field; the vector example writes "
                                      "--final-csv (x,y,ux,uy,vx,vy) and --json")
        w = StandingMode.of(values).numbers(values)[3]
        if values["damping"] >= 2 * w:
            raise InputError("damping", f"the mode's exact solution is underdamped: c < 2 w "
                                        f"= {2 * w:.6g}")

    @classmethod
    def exact_solution(cls, values):
        return lambda x, t, y=None: np.column_stack(
            [np.broadcast_to(c, np.shape(x)) for c in StandingMode.of(values).u(np, values,
                                                                                 x, y, t)])

    def __init__(self, values, mesh, facet_tags, V, side_tags=None):
        import ufl
        from dolfinx import fem

        super().__init__(values, mesh, facet_tags, V, side_tags)
        material, mode = self.mode.material, self.mode
        self.rho, self.lame_lambda, self.lame_mu = (
            fem.Constant(mesh, float(value)) for value in
            (material.rho, material.lame_lambda, material.lame_mu))
        rate = mode.time_factor(np, values, 0.0, rate=True)
        self.v0 = None if rate == 0.0 else ufl.as_vector(
            [rate * s for s in mode.shape(ufl, values, *self.space)])

    def default_forms(self):
        from forms.elasticity import elasticity_forms

        projection = self.values["degree"] \
            if self.values["stabilization"] == "projection" else None
        return elasticity_forms(self.V, self.facet_tags, self.rho, self.lame_lambda,
                                self.lame_mu, self.eps, v0=self.v0, damping=self.damping,
                                projection=projection)

    def boundary_conditions(self):
        """u0 on t = 0 (both components) and a roller on each side (one component)."""
        from dolfinx import fem

        from app.common.compat import component_dirichletbc
        from meshes.tags import INITIAL, SIDES

        fdim = self.mesh.topology.dim - 1
        g = self.bc_data["initial"] = fem.Function(self.V)
        bcs = [fem.dirichletbc(g, fem.locate_dofs_topological(
            self.V, fdim, self.facet_tags.find(INITIAL)))]
        self.rollers = {}
        for side, component in ROLLERS:
            bc, self.rollers[side] = component_dirichletbc(
                self.V, component, fdim, self.facet_tags.find(SIDES[side]))
            bcs.append(bc)  # zero: its value Function stays as created
        self.set_initial_data()
        return bcs

    def set_initial_data(self):
        rate = self.mode.time_factor(np, self.values, 0.0)
        self.bc_data["initial"].interpolate(lambda X: np.stack(
            [rate * s for s in self.mode.shape(np, self.values, X[0], X[1])]))

    def exact_ufl(self):
        import ufl

        return ufl.as_vector(self.mode.u(ufl, self.values, *self.space, self.t))

    def initial_velocity_at(self, points):
        rate = self.mode.time_factor(np, self.values, 0.0, rate=True)
        return rate * np.column_stack(self.mode.shape(np, self.values, points["x"],
                                                      points["y"]))


def w_max(material: Material):
    """The guard's frequency bound: the wave's bound of Q_k with the P-wave speed (none
    under --stabilization projection, which projects every stiffness term)."""
    from app.checks.stability import wave_frequency_bound

    def bound(values):
        if values["stabilization"] == "projection":
            return 0.0
        return wave_frequency_bound(values["degree"], material.pressure_speed,
                                    *wave.element_sizes(values))

    return bound


def main(argv):
    return wave.main(argv, w_max=lambda values: w_max(Material.of(values))(values),
                     problem=ElasticProblem, options=OPTIONS)


if __name__ == "__main__":
    sys.exit(run_program(PROG, main, sys.argv[1:]))
