"""Gmsh meshes of the unit square and the unit cube made with the gmsh API for the tests:
structured triangles and quadrilaterals, tetrahedra of a given size, structured hexahedra;
the boundary is one physical group named "wall"."""

import gmsh


def gmsh_unit(path, cell: str, n: int):
    """The unit square ("triangle": n x n squares cut in two; "quadrilateral": n x n
    squares) or the unit cube ("tetrahedron": size 1/n; "hexahedron": n x n x n cubes)
    written to ``path``."""
    gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        gmsh.model.add(cell)
        dimension = 2 if cell in ("triangle", "quadrilateral") else 3
        if dimension == 2:
            entity = gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)
        else:
            entity = gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
        gmsh.model.occ.synchronize()
        facets = [t for _, t in gmsh.model.getBoundary([(dimension, entity)], oriented=False)]
        gmsh.model.setPhysicalName(dimension - 1, gmsh.model.addPhysicalGroup(
            dimension - 1, facets), "wall")
        gmsh.model.addPhysicalGroup(dimension, [entity])
        if cell == "tetrahedron":
            for option in ("Mesh.MeshSizeMin", "Mesh.MeshSizeMax"):
                gmsh.option.setNumber(option, 1.0 / n)
        else:
            for _, curve in gmsh.model.getEntities(1):
                gmsh.model.mesh.setTransfiniteCurve(curve, n + 1)
            for _, surface in gmsh.model.getEntities(2):
                gmsh.model.mesh.setTransfiniteSurface(surface)
                if cell in ("quadrilateral", "hexahedron"):
                    gmsh.model.mesh.setRecombine(2, surface)
            if cell == "hexahedron":
                gmsh.model.mesh.setTransfiniteVolume(entity)
        gmsh.model.mesh.generate(dimension)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


def gmsh_rectangle_triangles(path, length: float, height: float, nx: int, ny: int):
    """[0, L] x [0, H] in nx x ny squares, each cut in two triangles along diagonals that
    alternate as DOLFINx's DiagonalType.left_right does (Gmsh's AlternateLeft), written
    to ``path``; the boundary is one physical group named "wall"."""
    gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        gmsh.model.add("rectangle")
        entity = gmsh.model.occ.addRectangle(0, 0, 0, length, height)
        gmsh.model.occ.synchronize()
        facets = [t for _, t in gmsh.model.getBoundary([(2, entity)], oriented=False)]
        gmsh.model.setPhysicalName(1, gmsh.model.addPhysicalGroup(1, facets), "wall")
        gmsh.model.addPhysicalGroup(2, [entity])
        for curve in facets:
            x0, _, _, x1, _, _ = gmsh.model.getBoundingBox(1, curve)
            along_x = abs(x1 - x0) > 1e-3 * length
            gmsh.model.mesh.setTransfiniteCurve(curve, (nx if along_x else ny) + 1)
        gmsh.model.mesh.setTransfiniteSurface(entity, arrangement="AlternateLeft")
        gmsh.model.mesh.generate(2)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path
