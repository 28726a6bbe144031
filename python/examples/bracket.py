"""An L-bracket from cadquery to an adapted, checked mesh with its Fig. 32 plots.

    pip install ./python cadquery gmsh      # after `bash .ci/setup`
    python python/examples/bracket.py [OUT_DIR]    # default bench-out/bracket

1. builds the part in cadquery (a plate and a wall, the inner corner filleted, a bolt hole);
2. meshes it coarsely with Gmsh's Python API, from the BREP cadquery writes, with physical
   groups (the hole's wall, the fillet, the other faces, the solid);
3. adapts the mesh to a wall metric (size 0.5 mm across the curved faces, growing to 1.5 mm
   within about 4 mm of them, 1.5 mm along them) on the same part, read by cadapt;
4. checks the result against the CAD and prints the Fig. 32 figures;
5. writes OUT_DIR/bracket.msh (groups kept), bracket.vtu (for ParaView) and the plots
   OUT_DIR/edge-lengths.svg and quality.svg.
"""

import os
import sys
import tempfile
import time

import cadquery as cq
import gmsh

import cadapt


def bracket() -> cq.Workplane:
    """40 × 20 × 4 mm plate, 4 mm wall 24 mm high, inner corner filleted r 3, 8 mm hole."""
    body = (
        cq.Workplane("XZ")
        .polyline([(0, 0), (40, 0), (40, 4), (4, 4), (4, 24), (0, 24)])
        .close()
        .extrude(-20)
    )
    y = body.val().Center().y
    body = body.edges("|Y").edges(cq.selectors.NearestToPointSelector((4, y, 4))).fillet(3)
    return body.cut(cq.Workplane("XY").center(24, y).circle(4).extrude(4))


def gmsh_mesh(brep: str, out: str, size: float) -> None:
    """A coarse Gmsh mesh of the BREP with named groups; curved faces are told apart from
    planes by Gmsh's surface type."""
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.importShapes(brep)
        gmsh.model.occ.synchronize()
        curved = {"Cylinder": [], "Plane": []}
        for _, tag in gmsh.model.getEntities(2):
            kind = gmsh.model.getType(2, tag)
            curved.setdefault(kind, []).append(tag)
        cylinders = curved["Cylinder"]
        # The hole (axis z) spans the plate's 4 mm in z; the fillet (r 3, axis y) 3 mm.
        z_extent = lambda t: gmsh.model.getBoundingBox(2, t)[5] - gmsh.model.getBoundingBox(2, t)[2]
        cylinders.sort(key=z_extent)
        hole, fillet = cylinders[-1:], cylinders[:-1]
        others = [t for _, t in gmsh.model.getEntities(2) if t not in cylinders]
        gmsh.model.addPhysicalGroup(2, hole, 1, "hole")
        gmsh.model.addPhysicalGroup(2, fillet, 2, "fillet")
        gmsh.model.addPhysicalGroup(2, others, 3, "walls")
        gmsh.model.addPhysicalGroup(3, [t for _, t in gmsh.model.getEntities(3)], 10, "solid")
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.model.mesh.generate(3)
        gmsh.write(out)
    finally:
        gmsh.finalize()


def main() -> int:
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join("bench-out", "bracket")
    os.makedirs(out_dir, exist_ok=True)
    part = bracket()
    model = cadapt.Model.from_cadquery(part)
    print(model)
    with tempfile.TemporaryDirectory() as d:
        brep, msh = os.path.join(d, "bracket.brep"), os.path.join(d, "bracket.msh")
        part.val().exportBrep(brep)
        gmsh_mesh(brep, msh, 6.0)
        mesh = cadapt.Mesh.load(msh)
    print("Gmsh:", mesh)
    metric = "wall:0.5,1.5,4"
    t = time.time()
    adapted, report = cadapt.adapt(model, mesh, metric, plots=out_dir)
    print(f"adapted in {time.time() - t:.1f} s:", adapted, report)
    violations = cadapt.check(model, adapted)
    print("check:", "passed" if not violations else f"{len(violations)} violations")
    for v in violations[:10]:
        print("  ", v)
    s = cadapt.stats(adapted, metric, model=model)
    length, quality = s["length"], s["quality"]
    print(
        f"edges in [0.7, 1.5]: {100 * length['in_07_15']:.1f} %, "
        f"in [L_low, L_up]: {100 * length['in_band']:.1f} %; "
        f"tets with η' > 0.1: {100 * quality['above_01']:.2f} %, worst η' {quality['min']:.3f}"
    )
    print("physical groups:", [(d, t, n) for d, t, n, _ in adapted.physical_groups])
    adapted.save(os.path.join(out_dir, "bracket.msh"))
    adapted.save(os.path.join(out_dir, "bracket.vtu"))
    for f in ["bracket.msh", "bracket.vtu", "edge-lengths.svg", "quality.svg"]:
        print("wrote", os.path.join(out_dir, f))
    return 0 if not violations and report.snap_failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
