"""Your own UFL form, everything else for free: the Klein-Gordon equation u_tt = a^2 u_xx - b u.

The built-in penalized wave form (forms/wave.py) gets one more term, ``b u v dx dt``. The
mesh, the penalty's non-local operator, the boundary conditions, the stability guard, the
monolithic solve and every output of ``python -m app.wave`` come unchanged; this script
only adds ``--b`` to its options::

    /usr/bin/python3 examples/klein_gordon.py --b 2 --u0 "cos(pi*x/20)" \\
        --exact "cos(pi*x/20)*cos(sqrt((pi/20)**2 + 2)*t)" --json out/kg.json

With free ends, u = cos(pi x / L) cos(w t) and w^2 = a^2 (pi/L)^2 + b solve it exactly.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app import wave  # noqa: E402
from app.inputs.options import Option, run_program  # noqa: E402

PROG = "/usr/bin/python3 examples/klein_gordon.py"
# the example's own option, read like the program's (command line or scene key b)
OPTIONS = [Option("b", "float", "reaction coefficient b of the term b u v", 1.0)]


def main(argv):
    def klein_gordon(problem):
        """The default forms plus the reaction term b u v."""
        import ufl
        from dolfinx import fem

        forms = problem.default_forms()
        u, v = ufl.TrialFunction(problem.V), ufl.TestFunction(problem.V)
        forms["a"] += fem.Constant(problem.mesh, problem.values["b"]) * u * v * ufl.dx
        return forms

    def w_max(values):
        """The reaction term lifts every frequency: w^2 = w_max,wave^2 + b (the wave's
        c_k a / h_x, on a rectangle c_k a sqrt(h_x^-2 + h_y^-2))."""
        from app.checks.stability import wave_frequency_bound

        wave_bound = wave_frequency_bound(values["degree"], values["alpha"],
                                          *wave.element_sizes(values))
        return (wave_bound**2 + max(values["b"], 0.0)) ** 0.5

    return wave.main(argv, forms=klein_gordon, w_max=w_max, options=OPTIONS)


if __name__ == "__main__":
    sys.exit(run_program(PROG, main, sys.argv[1:]))
