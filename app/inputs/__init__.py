"""User text checked and converted, without DOLFINx: expressions and their trees, option
values, option tables and scenes, the program wrapper (options.run_program).

May import app.common; not app.algebra, which stands beside it.
"""
