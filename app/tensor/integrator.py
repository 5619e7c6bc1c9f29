"""PWR in time for anyone's spatial forms: ``m(u_tt, w) + c(u_t, w) + k(u, w) = f(t; w)``.

A user gives a DOLFINx function space V (scalar or vector, on any mesh), the UFL forms of
the mass, the damping and the stiffness, a load, Dirichlet conditions and the initial
state; :class:`PWRIntegrator` assembles M, C, K into an :class:`app.problems.semidiscrete.
SemiDiscrete` and steps it with :class:`app.tensor.tensor.TensorPWR`, the engine of the command
line's ``--assembly tensor``: the penalized first element and every later one decoupled
through their time pencils. A C that is ``alpha M + beta K`` (found from the
assembled matrices, Rayleigh damping or c M) is folded into the pencil exactly; any other C
takes the coupled solve. ``advance()`` takes one element, ``run(T)`` goes to T; ``u`` and
``v`` are DOLFINx Functions, updated after each call (docs/api.md).
"""

import math
from numbers import Integral, Real

import numpy as np
from petsc4py import PETSc

from app.algebra.frequency import largest_frequency
from app.checks.growth import GrowthWatch
from app.checks.guards import SECONDS_PER_STEP, TIME_LIMIT
from app.checks.stability import critical_omega, largest_stable_step
from app.common.errors import SMALLEST, InputError
from app.tensor.integrator_door import (
    check_settings,
    dirichlet_conditions,
    initial_function,
    positive,
    user_form,
)

__all__ = ["PWRIntegrator", "rayleigh_coefficients"]

RAYLEIGH_TOLERANCE = 1e-10  # |C - alpha M - beta K|_F over |C|_F: C is folded below it


def _frobenius(A, B):
    """The Frobenius inner product of two assembled matrices (collective). Entry by entry
    where their local patterns agree (those of bilinear forms on one space do), else by
    polarization, (|A + B|^2 - |A - B|^2)/4, which loses the digits of a K far larger than
    M: on 4^3 Q2 hexahedra it hid C = 0.1 rho M (the audit of issue 30)."""
    pattern_a, pattern_b = A.getValuesCSR(), B.getValuesCSR()
    same = len(pattern_a[0]) == len(pattern_b[0]) and \
        np.array_equal(pattern_a[0], pattern_b[0]) and \
        np.array_equal(pattern_a[1], pattern_b[1])
    comm = A.getComm().tompi4py()
    if all(comm.allgather(same)):
        return comm.allreduce(float(np.dot(pattern_a[2], pattern_b[2])))
    norms = []
    for sign in (1.0, -1.0):
        S = A.copy()
        S.axpy(sign, B, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        norms.append(S.norm(PETSc.NormType.FROBENIUS) ** 2)
        S.destroy()
    return (norms[0] - norms[1]) / 4


def rayleigh_coefficients(M, K, C):
    """(alpha, beta) with ``C = alpha M + beta K`` (least squares in the Frobenius norm,
    accepted to RAYLEIGH_TOLERANCE of |C|; a coefficient whose term is below 1e-12 of |C|
    is 0), or None when C is no such combination."""
    units = [A.norm(PETSc.NormType.FROBENIUS) for A in (M, K, C)]
    if units[2] == 0.0:
        return 0.0, 0.0
    gram = np.array([[1.0, _frobenius(M, K) / (units[0] * units[1])], [0.0, 1.0]])
    gram[1, 0] = gram[0, 1]
    rhs = np.array([_frobenius(C, M) / units[0], _frobenius(C, K) / units[1]])
    alpha, beta = np.linalg.solve(gram, rhs) / np.array(units[:2])
    rest = C.copy()
    for coefficient, A in ((alpha, M), (beta, K)):
        rest.axpy(-coefficient, A, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    off = rest.norm(PETSc.NormType.FROBENIUS)
    rest.destroy()
    if off > RAYLEIGH_TOLERANCE * units[2]:
        return None
    alpha = 0.0 if abs(alpha) * units[0] <= 1e-12 * units[2] else float(alpha)
    beta = 0.0 if abs(beta) * units[1] <= 1e-12 * units[2] else float(beta)
    return alpha, beta


class PWRIntegrator:
    """PWR of degree ``degree`` (1-3) in time on the semi-discretization of V by the forms.

    ``m``, ``k`` (and ``c``, None: undamped) are bilinear UFL forms on V, or callables
    ``(u, w)`` returning one; ``f`` a callable ``(t, w)`` returning the load's linear form,
    ``t`` a DOLFINx Constant that holds the time it is assembled at (None: no load).
    ``bcs`` lists DirichletBC objects (values held) and (DirichletBC, update) pairs,
    ``update(t)`` setting the condition's value Function or Constant to its value at t.
    ``u0``, ``v0`` are Functions on V, callables for ``interpolate``, or None (zero).
    ``h`` is the element length, ``h_first`` the first element's (SFD; None: h);
    ``stabilization`` "none" or "projection"; ``eps`` the penalty; ``solver`` an
    app.algebra.solver name (None: PETSc's LU on one rank, MUMPS on several); the load enters
    at ``load_points`` Gauss points in t (None: k + 1, exact for a load of degree k + 1 in t).
    Bad arguments raise :class:`app.common.errors.InputError` (a ValueError) naming the argument.
    """

    def __init__(self, V, m, k, c=None, f=None, bcs=(), u0=None, v0=None, degree=1, h=None,
                 h_first=None, t0=0.0, stabilization="none", eps=1e-12, solver=None,
                 load_points=None, max_condition=None, allow_unstable=False):
        # deferred: loads DOLFINx, UFL, MPI
        import ufl
        from dolfinx import fem

        from app.common.jit import compile_forms
        from app.problems.semidiscrete import SemiDiscrete, assemble_forms
        from app.algebra.solver import choose_solver
        from app.tensor.tensor import TensorPWR

        check_settings(V, degree, eps, stabilization, solver, load_points, t0, max_condition)
        self.h = positive("h", h, smallest=SMALLEST)
        self.h_first = positive("h_first", h_first, optional=True, smallest=SMALLEST)
        trial, test = ufl.TrialFunction(V), ufl.TestFunction(V)
        self.time = fem.Constant(V.mesh, float(t0))
        forms = {key: None if given is None else user_form(key, given, V, 2, trial, test)
                 for key, given in (("m", m), ("k", k), ("c", c))}
        if forms["m"] is None or forms["k"] is None:
            raise InputError("m" if forms["m"] is None else "k", "m and k are required")
        forms["f"] = None if f is None else user_form("f", f, V, 1, self.time, test)
        self.V, self.degree = V, int(degree)
        self.u, self.v = initial_function("u0", u0, V), initial_function("v0", v0, V)
        matrices, force_at = assemble_forms(compile_forms(forms), V, self.time)
        M, K, C = matrices["m"], matrices["k"], matrices.get("c")
        self._n, self._dofs = M.getLocalSize()[0], M.getSize()[0]
        fixed, fixed_values = dirichlet_conditions(V, bcs, M.getOwnershipRange()[0])
        self.w_max = self.stability_ratio = None
        if stabilization == "none" and not allow_unstable:
            self._check_stability(M, K)
        self.rayleigh = None if C is None else rayleigh_coefficients(M, K, C)
        u0, v0 = self.u.x.array[:self._n].copy(), self.v.x.array[:self._n].copy()
        diagonal = M.getDiagonal()
        self._growth = GrowthWatch(u0, v0, t0, diagonal.array_r, V.mesh.comm)
        diagonal.destroy()
        system = SemiDiscrete(M, K, C, u0, v0, self._growth.force_at(force_at), fixed,
                              self._growth.fixed_values(fixed_values), forms["f"] is not None,
                              V)
        alpha, beta = self.rayleigh if self.rayleigh is not None else (None, None)
        self._stepper = TensorPWR(
            system, self.degree, float(eps), stabilization == "projection", damping=alpha,
            solver=choose_solver(solver, V.mesh.comm.size, stepping=True),
            load_points=load_points or self.degree + 1, max_condition=max_condition,
            stiffness_damping=beta or None)
        self._stepper.start(float(t0))
        self.steps, self._windows = 0, None
        self._update()

    def _check_stability(self, M, K):
        """The command line's guard: plain PWR of degree k is stable while w_max h stays
        within its critical value (docs/method.md), w_max from M and K (Lanczos)."""
        self.w_max = largest_frequency(M, K)
        longest = max(self.h, self.h_first or 0.0)
        self.stability_ratio = self.w_max * longest / critical_omega(self.degree)
        if self.stability_ratio > 1.0 + 1e-9:
            key = "h_first" if self.h_first is not None and self.h_first > self.h else "h"
            limit, stable = critical_omega(self.degree), \
                largest_stable_step(self.w_max, self.degree)
            raise InputError(key, f"unstable: w_max * {key} = {self.w_max * longest:.4g} "
                                  f"exceeds {limit:.4g}, the limit of degree {self.degree} "
                                  f"(w_max = {self.w_max:.4g} of M and K); {key} must be at "
                                  f"most {stable:.4g}, or stabilization='projection' (stable "
                                  "for any h), or allow_unstable=True")

    @property
    def t(self) -> float:
        """The time of ``u`` and ``v``."""
        self._alive()
        return self._stepper.t

    def _update(self):
        """Copy the stepper's state into ``u`` and ``v`` (owned values, then the ghosts)."""
        for function, state in ((self.u, self._stepper.u), (self.v, self._stepper.v)):
            function.x.array[:self._n] = state.array_r
            function.x.scatter_forward()

    def _alive(self):
        if self._stepper is None:
            raise InputError("integrator", "was destroyed (destroy()): make a new "
                                           "PWRIntegrator to go on")

    def _step(self, length):
        self._alive()
        self._stepper.step(self.t, length, first=self.steps == 0)
        self.steps += 1

    def _settle(self):
        """After a call's elements: u and v from the stepper (a copy and a ghost update,
        once a call, not once an element), refused if no longer finite or blown up (the
        state stays readable after the SolveError)."""
        self._update()
        self._growth.check(self.u.x.array[:self._n], self.v.x.array[:self._n], self.t)

    def _planned(self) -> float:
        """The next element's length: h_first for the first one (when given), else h."""
        return self.h_first if self.steps == 0 and self.h_first is not None else self.h

    def advance(self) -> None:
        """One element: from t to t + h (t + h_first for the first one)."""
        self._step(self._planned())
        self._settle()

    def run(self, T, allow_large=False, window=None, alpha=None, rtol=None) -> None:
        """Advance until t = T; the last element is cut to end at T (a remainder below 1e-9
        of h counts as T reached). A run the command line's time estimate puts beyond an
        hour is refused unless ``allow_large``. ``window`` W (or "all") solves the later
        elements of length h in windows of W at once (app/tensor/window.py: ``alpha`` of
        the circulant, ``rtol`` the all-at-once residual; None: its defaults)."""
        if isinstance(T, bool) or not isinstance(T, Real) or not math.isfinite(T) or \
                T < self.t - 1e-9 * self.h:
            raise InputError("T", f"T must be a finite time >= t = {self.t!r}, got {T!r}")
        elements = (T - self.t) / self.h
        seconds = elements * (SECONDS_PER_STEP + 1e-7 * self.degree * self._dofs)
        if seconds > TIME_LIMIT and not allow_large:
            raise InputError("T", f"run({T!r}) takes {elements:.3g} elements of h = "
                                  f"{self.h:g}, about {seconds / 3600:.3g} h: a nearer T, or "
                                  "run(T, allow_large=True)")
        if window is not None:
            self._run_windows(T, window, alpha, rtol)
        while T - self.t > 1e-9 * self.h:
            self._step(min(self._planned(), T - self.t))
        self._settle()

    def _run_windows(self, T, window, alpha, rtol) -> None:
        """The elements of length h up to T in windows; the shifted factors kept a run."""
        # deferred: loads DOLFINx, PETSc, MPI (the integrator's door loads none of them)
        from app.tensor.window import ALPHA, TIME_RTOL, WindowRun

        alpha, rtol = ALPHA if alpha is None else alpha, TIME_RTOL if rtol is None else rtol
        if window != "all" and (isinstance(window, bool) or not isinstance(window, Integral)
                                or window < 2):
            raise InputError("window", f"must be a whole number >= 2 or 'all', got {window!r}")
        for key, value, low in (("alpha", alpha, 0.0), ("rtol", rtol, 1e-15)):
            if not (isinstance(value, Real) and low <= value < 1.0 and value > 0.0):
                raise InputError(key, f"must be in ({low:g}, 1), got {value!r}")
        if self.steps == 0 and T - self.t > 1e-9 * self.h:
            self._step(self._planned())
        nodes = self.t + self.h * np.arange(int((T - self.t) / self.h + 1e-9) + 1)
        windows = WindowRun(self._stepper, nodes, 0, window, alpha, rtol)
        windows.solvers, self._windows = getattr(self._windows, "solvers", {}), windows
        for n in range(len(nodes) - 1):
            if not windows.advance(n):
                self._stepper.step(nodes[n], nodes[n + 1] - nodes[n])
            self.steps += 1

    def report(self) -> dict:
        """The run's figures: the time, the elements taken, how later elements are solved
        (``later_elements``: diagonalized or coupled), the pencil's condition number and
        shifts (of the element length ``time_pencil_h``), and the damping found."""
        self._alive()
        stepper = self._stepper
        damping = "none" if stepper.system.C is None else \
            "coupled (no combination of M and K)" if self.rayleigh is None else "rayleigh"
        return {"t": self.t, "steps": self.steps, "degree": self.degree,
                "first_element": stepper.first_path,
                "first_element_solvers": stepper.first_solvers,
                "later_elements": stepper.later_path,
                "time_pencil_condition": stepper.condition,
                "time_pencil_shifts": None if stepper.shifts is None else
                [complex(mu) for mu in stepper.shifts],
                "time_pencil_h": stepper.pencil_h, "damping": damping,
                "rayleigh": self.rayleigh, "w_max": self.w_max,
                "stability_ratio": self.stability_ratio,
                **({} if self._windows is None else self._windows.report())}

    def destroy(self) -> None:
        """Free the factors and the block operators (once; a call after it raises)."""
        if self._stepper is not None:
            if self._windows is not None:
                self._windows.destroy()
            self._stepper.destroy()
            self._stepper = None
