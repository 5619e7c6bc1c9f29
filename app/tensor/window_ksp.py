"""A window's all-at-once system as a PETSc KSP (``--window-solver ksp``), so that PETSc's
Krylov methods, monitors and options apply to it: ``A`` a shell matrix (the all-at-once
operator, app/tensor/window.py), the alpha-circulant preconditioner a shell PC.

The KSP solves for the correction of the first guess X_0 (the Dirichlet data, zero
elsewhere): ``A d = C - A X_0``, its vectors a window's elements of this rank (its group's
elements, its DOFs: levels 1..k, then the reaction, element after element) on every rank
of the run. Its options prefix is ``window_``: PETSc's own ``PETSC_OPTIONS`` environment
variable reaches it, e.g. ``PETSC_OPTIONS="-window_ksp_type fgmres -window_ksp_monitor"``.
Its default is Richardson's iteration with the preconditioner, which is
:meth:`app.tensor.window.Window.solve`'s own; it stops where the unpreconditioned residual
is ``--time-rtol`` of C, as that one does.
"""

import numpy as np
from petsc4py import PETSc

from app.common.errors import SolveError

__all__ = ["WindowKSP"]

PREFIX = "window_"


class WindowKSP:
    """The KSP of a :class:`app.tensor.window.Window` (``window``): :meth:`solve`."""

    def __init__(self, window):
        self.window = window
        stepper = window.stepper
        self.n, self.k, self.count = stepper.n, stepper.k, len(window.elements)
        local = self.count * self.n * (self.k + 1)
        comm = window.world
        self.A = PETSc.Mat().createPython(((local, None), (local, None)), context=self,
                                          comm=comm)
        self.A.setUp()
        self.ksp = PETSc.KSP().create(comm)
        self.ksp.setOptionsPrefix(PREFIX)
        self.ksp.setOperators(self.A)
        self.ksp.setType("richardson")
        pc = self.ksp.getPC()
        pc.setType("python")
        pc.setPythonContext(self)
        self.ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        try:
            self.ksp.setFromOptions()
            if self.ksp.getType() != "richardson":  # Krylov methods: preconditioned on the right
                self.ksp.setPCSide(PETSc.PC.Side.RIGHT)
            self.ksp.setUp()
        except PETSc.Error as err:
            raise SolveError(f"PETSc cannot set up the window's KSP with the window_ options "
                             f"given (PETSc error {err.ierr})") from None
        self._b, self._x = self.A.createVecLeft(), self.A.createVecRight()
        self.none = [(None, None)] * self.count  # no data: the operator's own part

    def _split(self, vec):
        """(levels (w, n, k), reactions (w, n)) of a vector of this rank's elements."""
        flat = vec.array_r.reshape(self.count, self.n * (self.k + 1))
        return (flat[:, :self.n * self.k].reshape(self.count, self.n, self.k).copy(),
                flat[:, self.n * self.k:].copy())

    def _fill(self, vec, U, R):
        vec.array[:] = np.hstack([U.reshape(self.count, -1), R]).ravel()

    def mult(self, mat, x, y):
        """y = A x: minus the residual of x without data (its x_0 zero)."""
        window, U, R = self.window, *self._split(x)
        zero = (np.zeros(self.n), np.zeros(self.n))
        res_U, res_R = window._residual(window._before(U, R, zero), U, R, self.none)
        self._fill(y, -res_U, -res_R)

    def apply(self, pc, x, y):
        """y = P^-1 x."""
        self._fill(y, *self.window._precondition(*self._split(x)))

    def solve(self, U, R, residual, atol: float, most: int) -> int:
        """Add to (U, R) the correction that takes the residual (a pair: levels, reactions)
        below ``atol`` in at most ``most`` iterations; returns the iterations."""
        self.ksp.setTolerances(rtol=1e-300, atol=atol, max_it=most)
        self._fill(self._b, *residual)
        self._x.zeroEntries()
        self.ksp.solve(self._b, self._x)
        if self.ksp.getConvergedReason() < 0:
            raise SolveError(f"the window's KSP did not converge (PETSc reason "
                             f"{self.ksp.getConvergedReason()}, residual "
                             f"{self.ksp.getResidualNorm():.2e} after "
                             f"{self.ksp.getIterationNumber()} iterations)")
        dU, dR = self._split(self._x)
        U += dU
        R += dR
        return self.ksp.getIterationNumber()

    def release(self) -> None:
        """Free the KSP, the shell matrix and the vectors (not ``destroy``: PETSc calls a
        shell's context by that name as it frees the shell)."""
        for item in (self.ksp, self.A, self._b, self._x):
            item.destroy()
