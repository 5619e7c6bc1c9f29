"""The commands: the wave run's options, its checks, its path (assembly_choice), its
outputs and its run; the oscillator program; the paper's figures.

May import app.adapt and every floor below it; the doors above import it.
"""
