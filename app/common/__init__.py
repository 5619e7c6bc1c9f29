"""The ground every layer stands on: error types, the DOLFINx release shims (compat), the
compile of forms into the JIT cache (jit), wall-time phases, the mpirun prefix, Ctrl-C and
SIGTERM (interrupts).

May import nothing of app/.
"""
