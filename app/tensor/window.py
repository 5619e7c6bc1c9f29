"""ParaDiag over a window of equal later elements: W PWR elements solved all at once.

A later element of length h (app/tensor/tensor.py) is a fixed linear map of the state
x = (u, r), the end displacement and the weak hand-off's reaction: ``B x_{j+1} = G x_j +
c_j``, the data (loads, Dirichlet values) only in c_j. A window of W such elements is the
all-at-once system ``(I (x) B - S (x) G) X = C`` (S the shift down by one element, the
window's first c carrying G x_0). It is solved in residual form, ``X += P^-1 (C - A X)``,
with the alpha-circulant preconditioner ``P = I (x) B - C_alpha (x) G`` (ParaDiag-II,
DESIGN.md section 8): with ``D = diag(alpha^(j/W))``, ``D C_alpha D^-1 = alpha^(1/W)`` times
the cyclic shift, which the FFT over the window diagonalizes, so P^-1 is a scaled FFT, W
independent shifted element solves ``(B - lambda_m G) y_m = z_m`` with ``lambda_m =
alpha^(1/W) exp(-2 pi i m / W)``, an inverse FFT and the unscaling. A real residual makes
mode W - m the conjugate of mode m: W // 2 + 1 shifted solves.

A shifted solve eliminates the reaction, ``rho = (z_r + react_new U + lambda react0 U_k) /
(1 - lambda)``, and leaves a k x k pencil in time (app/tensor/time_pencil.py:
:func:`shifted_pencil`) whose real form app/algebra/decoupled.py solves: k real 2N block
systems, factored once a run. ``solver="ksp"`` hands the iteration to PETSc
(app/tensor/window_ksp.py).

On ranks in time (app/tensor/time_groups.py) each group holds a share of the window's
elements and of its modes; the FFT over the window crosses the groups by one all-to-all
each way: the elements' data to a share of the columns (every element), the modes of
those columns to their groups (every column).

:class:`WindowRun` hands a run's windows to the stepping loop: group 0 steps the elements
outside windows, names each window to the other groups (:func:`serve_windows`), solves it
with them and hands its elements to the loop in time order, as if they had been stepped.
"""

import time

import numpy as np
from mpi4py import MPI

from app.algebra.decoupled import DecoupledSolve, kron_matrix
from app.common.errors import SolveError
from app.problems.wave_problem import peak_rss_mb
from app.tensor.time_groups import alltoall_blocks, mode_owners, share
from app.tensor.time_pencil import shifted_pencil
from app.tensor.window_ksp import WindowKSP
from meshes.grading import windows_of

__all__ = ["ALPHA", "MAX_ITERATIONS", "TIME_RTOL", "Window", "WindowRun", "serve_windows"]

ALPHA = 1e-8  # the default alpha of the circulant (docs/time-parallel.md: 2 iterations to 1e-12)
TIME_RTOL = 1e-12  # the all-at-once residual relative to C that ends a window's iteration
MAX_ITERATIONS = 30  # a converging window needs 2-11 (alpha 1e-8 to 1e-1); more: diverging


class Window:
    """The all-at-once solve of W later elements of length h of a
    :class:`app.tensor.tensor.TensorPWR` (``stepper``) whose first element is behind it.

    ``time`` (MPI.COMM_SELF: one group) shares the elements and the modes out over the time
    groups, ``world`` sums the residual's norm over every rank. :meth:`solve` returns the
    window's levels and reactions (on group 0); ``iterations``, ``residuals`` and
    ``starts`` keep each window's count, final relative residual and start. The shifted
    factors depend on (alpha, W, h, mesh) only: made here, once a run.
    """

    def __init__(self, stepper, h: float, size: int, alpha: float = ALPHA,
                 rtol: float = TIME_RTOL, time_comm=MPI.COMM_SELF, world=None,
                 max_condition: float = 1e6, solver: str = "own"):
        self.stepper, self.h, self.size, self.alpha, self.rtol = stepper, h, size, alpha, rtol
        self.time, self.world = time_comm, world or stepper.comm
        self.element = element = stepper._element(h, first=False)
        if element.pencil is None:
            raise SolveError("a window needs a later element decoupled in time (a damping "
                             "matrix that is a combination of M and K)")
        k, M, K, n = stepper.k, stepper.system.M, stepper.system.K, stepper.n
        self.iterations, self.residuals, self.starts, self.solve_s = [], [], [], 0.0
        self.phases = {}  # seconds: residual, transform (FFT and exchanges), shifted_solves
        clock = time.perf_counter()
        parts, which = self.time.size, self.time.rank
        owners = mode_owners(size, parts)
        self._shares = [(share(size, parts, q), np.flatnonzero(owners == q),
                         share(n * (k + 1), parts, q)) for q in range(parts)]
        self.elements, self.modes = self._shares[which][:2]
        self._order = np.argsort(np.concatenate([m for _, m, _ in self._shares]))
        terms = stepper._terms(element.blocks, False)
        (_, of_m), (_, of_k) = terms
        # the element's rows on all its levels, and its reaction's: a residual in two mat-vecs
        self._rows = kron_matrix([(X, block[element.rows]) for X, block in terms], M)
        self._react = kron_matrix([(A, -w[None, :]) for A, w in element.weights], M)
        self.lambdas = alpha ** (1.0 / size) * np.exp(-2j * np.pi * np.arange(size // 2 + 1)
                                                      / size)
        # every group makes every mode's pencil (a k x k eigenproblem), so that all refuse alike
        pencils = [shifted_pencil(of_m, of_k, lam) for lam in self.lambdas]
        for lam, (_, pencil) in zip(self.lambdas, pencils):
            if pencil.condition > max_condition:
                raise SolveError(f"the shifted element's pencil (lambda = {lam:.3g}) has an "
                                 f"eigenbasis of condition {pencil.condition:.2e} > "
                                 f"{max_condition:.0e}")
        self.condition = max(pencil.condition for _, pencil in pencils)
        self._solves = [self._mode_solve(self.lambdas[m], *pencils[m], M, K) for m in self.modes]
        self._levels = element.react_new.createVecRight()
        self._u, self._out = M.createVecRight(), M.createVecLeft()
        self._all, self._rhs = self._rows.createVecRight(), self._rows.createVecLeft()
        self.ksp = WindowKSP(self) if solver == "ksp" else None
        self.world.Barrier()  # a group's factors done first waits here, not in the iteration
        self.setup_s = time.perf_counter() - clock

    def _mode_solve(self, lam, real, pencil, M, K):
        """The factored decoupled solve of a mode, with its right-hand side and answer."""
        k, stepper = self.stepper.k, self.stepper
        solver = DecoupledSolve(pencil, M, K, stepper.fixed, stepper.solver, stepper.rtol,
                                product=stepper.system.product)
        rhs = kron_matrix([(None, np.eye(k if real else 2 * k, 1))], M).createVecLeft()
        return lam, real, solver, rhs, rhs.duplicate()

    def _data(self, times):
        """Per element of this group (``times``: the window's W + 1 vertex times): (loads
        (n, k + 1) or None, the Dirichlet values at its levels 1..k (fixed DOFs x k) or
        None), as :meth:`app.tensor.tensor.TensorPWR.step` makes them."""
        stepper, k = self.stepper, self.stepper.k
        found = []
        for j in self.elements:
            start, end = times[j], times[j + 1]
            loads = stepper._loads(self.element, start)
            values = None
            if len(stepper.fixed_local):
                nodes = start * (1.0 - stepper._fractions) + end * stepper._fractions
                values = np.column_stack([stepper.system.fixed_values(nodes[i])
                                          for i in range(1, k + 1)])
            found.append((loads, values))
        return found

    def _before(self, U, R, first):
        """The state (u, r) before this group's first element: ``first`` (the window's
        x_0) on the group of element 0, else the previous group's last element."""
        comm = self.time
        if comm.size == 1:
            return first
        last = (U[-1, :, -1].copy(), R[-1].copy()) if comm.rank < comm.size - 1 else None
        if comm.rank < comm.size - 1:
            comm.send(last, dest=comm.rank + 1)
        return first if comm.rank == 0 else comm.recv(source=comm.rank - 1)

    def _residual(self, before, U, R, data, operator=True):
        """C - A X over this group's elements (U: (w, n, k) levels 1..k, the Dirichlet
        data at the fixed DOFs; R: (w, n) reactions) as (levels part, reaction part), zero
        at the fixed DOFs' level rows: per element, its rows and its reaction's on levels
        0..k, level 0 the element before's end. ``operator`` False gives C: the data, and
        x_0 through element 0."""
        k, n, fixed = self.stepper.k, self.stepper.n, self.stepper.fixed_local
        res_U, res_R = np.empty_like(U), np.empty_like(R)
        levels = self._all.array.reshape(n, k + 1)
        for j, (loads, values) in enumerate(data):
            u_before, r_before = before if j == 0 else (U[j - 1, :, -1], R[j - 1])
            if not operator and (j > 0 or self.elements.start > 0):
                u_before, r_before = np.zeros(n), np.zeros(n)
            levels[:, 0] = u_before
            if operator:
                levels[:, 1:] = U[j]
            else:
                levels[:, 1:] = 0.0
                if values is not None:
                    levels[fixed, 1:] = values
            self._rows.mult(self._all, self._rhs)
            self._react.mult(self._all, self._out)
            res_U[j] = -self._rhs.array_r.reshape(n, k)
            res_U[j][:, 0] += r_before
            # the reaction's equation: r_j = r_{j-1} + the reaction's rows + the loads
            res_R[j] = r_before + self._out.array_r - (R[j] if operator else 0.0)
            if loads is not None:
                res_U[j] += loads[:, self.element.rows]
                res_R[j] += loads.sum(axis=1)
            if len(fixed):
                res_U[j][fixed] = 0.0
        return res_U, res_R

    def _norm(self, res_U, res_R) -> float:
        local = float(np.sum(res_U**2) + np.sum(res_R**2))
        return float(np.sqrt(self.world.allreduce(local, op=MPI.SUM)))

    def _precondition(self, res_U, res_R):
        """P^-1 of this group's residual: scaled, the FFT over the window (its data moved
        to a share of the columns and back), the shifted solves of this group's modes;
        the seconds of each part added to ``phases``."""
        clock = time.perf_counter()
        W, k, n, comm = self.size, self.stepper.k, self.stepper.n, self.time
        mine, shares = self.elements, self._shares
        scale = self.alpha ** (np.arange(W) / W)
        flat = np.hstack([res_U.reshape(len(mine), n * k), res_R]) * scale[mine][:, None]
        columns = alltoall_blocks(comm, [flat[:, c.start:c.stop] for _, _, c in shares])
        whole = np.vstack([part.reshape(len(e), -1) for part, (e, _, _) in
                           zip(columns, shares)])
        hat = np.fft.rfft(whole, axis=0)
        modes = alltoall_blocks(comm, [hat[m] for _, m, _ in shares])
        hat = np.hstack([part.view(complex).reshape(len(self.modes), len(c))
                         for part, (_, _, c) in zip(modes, shares)])
        clock = self._lap("transform", clock)
        out = self._shifted_solves(hat)
        clock = self._lap("shifted_solves", clock)
        columns = alltoall_blocks(comm, [out[:, c.start:c.stop] for _, _, c in shares])
        hat = np.vstack([part.view(complex).reshape(len(m), -1) for part, (_, m, _) in
                         zip(columns, shares)])[self._order]  # the modes in their order
        whole = np.fft.irfft(hat, n=W, axis=0)
        back = alltoall_blocks(comm, [whole[e.start:e.stop] for e, _, _ in shares])
        flat = np.hstack([part.reshape(len(mine), len(c)) for part, (_, _, c) in
                          zip(back, shares)]) / scale[mine][:, None]
        self._lap("transform", clock)
        return flat[:, :n * k].reshape(len(mine), n, k), flat[:, n * k:]

    def _shifted_solves(self, hat):
        """(B - lambda_m G) y_m = z_m for this group's modes (rows of ``hat``: levels, then
        reaction): the reaction eliminated, the pencil's solves, the reaction back."""
        k, n = self.stepper.k, self.stepper.n
        out = np.empty_like(hat)
        for row, (lam, real, solver, b, x) in enumerate(self._solves):
            z_U, z_R = hat[row, :n * k].reshape(n, k).copy(), hat[row, n * k:]
            z_U[:, 0] += lam / (1.0 - lam) * z_R
            if len(self.stepper.fixed_local):
                z_U[self.stepper.fixed_local] = 0.0
            b.array[:] = (z_U.real if real else np.hstack([z_U.real, z_U.imag])).ravel()
            solver.solve(b, x)
            y = x.array_r.reshape(n, -1)
            U = y.astype(complex) if real else y[:, :k] + 1j * y[:, k:]
            reaction = z_R + lam * self._apply(self.element.react0, U[:, -1], self._u) + \
                self._apply(self.element.react_new, U, self._levels)
            out[row, :n * k], out[row, n * k:] = U.ravel(), reaction / (1.0 - lam)
        return out

    def _lap(self, phase: str, clock: float) -> float:
        """Add the seconds since ``clock`` to ``phases[phase]``; returns the time now."""
        now = time.perf_counter()
        self.phases[phase] = self.phases.get(phase, 0.0) + now - clock
        return now

    def _apply(self, matrix, values, into):
        """``matrix`` applied to complex owned values (``into``: a Vec of their layout)."""
        parts = []
        for part in (values.real, values.imag):
            into.array[:] = np.ascontiguousarray(part).ravel()
            matrix.mult(into, self._out)
            parts.append(self._out.array_r.copy())
        return parts[0] + 1j * parts[1]

    def solve(self, times, u0=None, r0=None):
        """The window's levels 1..k (W, n, k) and reactions (W, n) from the state (u0, r0) at
        its first vertex (``times``: its W + 1 vertex times), on group 0 (None on the
        others, which give no state); its iteration count, final residual and start
        appended to ``iterations``, ``residuals``, ``starts``."""
        clock = time.perf_counter()
        stepper, k, n = self.stepper, self.stepper.k, self.stepper.n
        data = self._data(times)
        U, R = np.zeros((len(self.elements), n, k)), np.zeros((len(self.elements), n))
        fixed = stepper.fixed_local
        for j, (_, values) in enumerate(data):
            if values is not None:
                U[j][fixed] = values
        first = (u0, r0)
        scale = self._norm(*self._residual(first, np.zeros_like(U), R, data, False))
        history = []
        if self.ksp is not None:  # PETSc's KSP on the same operator and preconditioner
            res = self._residual(self._before(U, R, first), U, R, data)
            history.append(self._norm(*res) / (scale or 1.0))
            count = self.ksp.solve(U, R, res, self.rtol * scale, MAX_ITERATIONS)
            res = self._residual(self._before(U, R, first), U, R, data)
            history.append(self._norm(*res) / (scale or 1.0))
        for _ in range(0 if self.ksp is not None else MAX_ITERATIONS + 1):
            lap = time.perf_counter()
            res_U, res_R = self._residual(self._before(U, R, first), U, R, data)
            self._lap("residual", lap)
            history.append(self._norm(res_U, res_R) / (scale or 1.0))
            if not np.isfinite(history[-1]) or history[-1] <= self.rtol:
                break
            if len(history) > 2 and history[-1] > history[-2] > history[-3]:
                break  # growing twice over: the iteration diverges
            step_U, step_R = self._precondition(res_U, res_R)
            U += step_U
            R += step_R
        if self.ksp is None:
            count = len(history) - 1
        if not history[-1] <= self.rtol:
            raise SolveError(f"the window's iteration does not converge (relative residual "
                             f"{history[-1]:.2e} after {count} iterations, asked "
                             f"{self.rtol:.0e}): plain PWR beyond its stability limit, or "
                             "alpha too large")
        self.iterations.append(count)
        self.residuals.append(history[-1])
        self.starts.append(float(times[0]))
        if self.time.size > 1:
            parts = self.time.gather((U, R))
        self.solve_s += time.perf_counter() - clock
        if self.time.size == 1:
            return U, R
        if self.time.rank:
            return None
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def destroy(self) -> None:
        for _, _, solver, b, x in self._solves:
            solver.destroy(), b.destroy(), x.destroy()
        self._rows.destroy(), self._react.destroy()
        if self.ksp is not None:
            self.ksp.release()


class WindowRun:
    """The windows of a run's time axis (:func:`meshes.grading.windows_of`) for its
    ``stepper``: :meth:`advance` takes element n from its window's solution (solving the
    window at its first element) or says that the caller steps it. ``groups`` (an
    app.tensor.time_groups.TimeGroups, None: one group) shares each window out."""

    def __init__(self, stepper, nodes, first_later: int, size, alpha=ALPHA, rtol=TIME_RTOL,
                 groups=None, solver="own"):
        self.stepper, self.nodes, self.groups, self.solver = stepper, nodes, groups, solver
        self.size, self.alpha, self.rtol = size, alpha, rtol
        self.plan = {start: (width, h) for start, width, h in
                     windows_of(nodes, first_later, size)}
        self.solvers, self._current = {}, None  # (W, h's name): Window; (start, U, R, seconds)

    def window(self, n: int) -> Window:
        """The solver of the window starting at element n (made the first time)."""
        width, h = self.plan[n]
        key = (width, f"{h:.12e}")  # lengths a few ulps apart are one (as the stepper's)
        found = self.solvers.get(key)
        if found is None:
            time_comm, world = (None, None) if self.groups is None else \
                (self.groups.time, self.groups.world)
            extra = {} if time_comm is None else {"time_comm": time_comm, "world": world}
            found = self.solvers[key] = Window(self.stepper, h, width, self.alpha, self.rtol,
                                               solver=self.solver, **extra)
        return found

    def advance(self, n: int) -> bool:
        """Element n from its window (True), or False where it is not in one."""
        if n in self.plan:
            clock = time.perf_counter()
            if self.groups is not None:
                self.groups.time.bcast(n, root=0)
            width = self.plan[n][0]
            U, R = self.window(n).solve(self.nodes[n:n + width + 1],
                                        self.stepper.u.array_r.copy(), self.stepper.reaction)
            self._current = (n, U, R, (time.perf_counter() - clock) / width)
        if self._current is None or not 0 <= n - self._current[0] < len(self._current[1]):
            return False
        start, U, R, seconds = self._current
        self.stepper.take(self.nodes[n], self.nodes[n + 1] - self.nodes[n], U[n - start],
                          R[n - start])
        self.stepper.seconds.append(seconds)
        return True

    def finish(self) -> None:
        """Tell the other groups that no window comes (every rank of group 0 calls it)."""
        if self.groups is not None:
            self.groups.time.bcast(None, root=0)

    def report(self) -> dict:
        """The run's window keys: ``window`` (as asked), ``window_elements`` (each window's
        W), the slowest rank's seconds in the shifted factorizations (``window_setup_s``),
        in the windows' iterations (``window_solve_s``) and in their parts
        (``window_phases_s``: residual, transform, shifted_solves), each rank's peak memory
        (``peak_rss_mb``, MB: the factors of its modes), ``alpha_circulant``,
        ``time_rtol``, ``time_ranks``, and ``time_iterations``, one entry a window in time
        order: its iterations and final relative all-at-once residual."""
        entries = sorted((start, i, r, window.size) for window in self.solvers.values()
                         for start, i, r in zip(window.starts, window.iterations,
                                                window.residuals))
        world = self.stepper.comm if self.groups is None else self.groups.world
        setup = sum(window.setup_s for window in self.solvers.values())
        solving = sum(window.solve_s for window in self.solvers.values())
        phases = {name: world.allreduce(sum(w.phases.get(name, 0.0) for w in
                                            self.solvers.values()), op=MPI.MAX)
                  for name in ("residual", "transform", "shifted_solves")}
        return {"window": self.size, "window_elements": [e[3] for e in entries],
                "window_setup_s": world.allreduce(setup, op=MPI.MAX),
                "window_solve_s": world.allreduce(solving, op=MPI.MAX),
                "window_phases_s": phases,
                "peak_rss_mb": peak_rss_mb(world),
                "alpha_circulant": self.alpha, "time_rtol": self.rtol,
                "window_solver": self.solver,
                "time_ranks": 1 if self.groups is None else self.groups.count,
                "time_iterations": [{"iterations": i, "residual": r}
                                    for _, i, r, _ in entries]}

    def destroy(self) -> None:
        for window in self.solvers.values():
            window.destroy()


def serve_windows(windows: WindowRun) -> None:
    """A worker group's loop: solve its share of each window that group 0 names, until
    group 0 says stop (None); then its part of :meth:`WindowRun.report`, as group 0's."""
    while True:
        n = windows.groups.time.bcast(None, root=0)
        if n is None:
            windows.report()  # its timings are reduced over every rank
            return
        width = windows.plan[n][0]
        windows.window(n).solve(windows.nodes[n:n + width + 1])
