"""The files of a run: staged outputs and their checks, CSV and JSON, plots, the XDMF series
(handed its mesh), state files (checkpoints, initial states).

May import app.common, app.inputs and app.algebra, meshes and forms.
"""
