"""adapt on a part built in cadquery and meshed by Gmsh, all in one process: OCP's OCCT
and cadapt's (Debian's 7.6) exchange only BREP bytes."""

import numpy as np
import pytest

import cadapt

cq = pytest.importorskip("cadquery")
gmsh = pytest.importorskip("gmsh")


def bracket():
    """An L-bracket, millimetres: a 40 × 20 × 4 plate and a 4 mm wall 24 high, the inner
    corner filleted (r 3) and an 8 mm bolt hole through the plate."""
    body = (
        cq.Workplane("XZ")
        .polyline([(0, 0), (40, 0), (40, 4), (4, 4), (4, 24), (0, 24)])
        .close()
        .extrude(-20)
    )
    y = body.val().Center().y
    body = body.edges("|Y").edges(cq.selectors.NearestToPointSelector((4, y, 4))).fillet(3)
    hole = cq.Workplane("XY").center(24, y).circle(4).extrude(4)
    return body.cut(hole)


def gmsh_mesh(model_brep: str, size: float) -> cadapt.Mesh:
    import tempfile, os

    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.importShapes(model_brep)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.model.mesh.generate(3)
        d = tempfile.mkdtemp()
        p = os.path.join(d, "part.msh")
        gmsh.write(p)
    finally:
        gmsh.finalize()
    return cadapt.Mesh.load(p)


def test_adapt_a_cadquery_part(tmp_path):
    part = bracket()
    model = cadapt.Model.from_cadquery(part)
    assert len(model.entities(3)) == 1 and len(model.entities(2)) > 6
    brep = tmp_path / "part.brep"
    part.val().exportBrep(str(brep))
    mesh = gmsh_mesh(str(brep), 6.0)
    metric = "wall:0.5,1.5,4"  # 1:3 at the walls of the hole and the fillet
    # By default the chordal bound (hausd "auto") refines the hole and the fillet past the
    # wall metric; the band is measured against the wall metric alone, so without it.
    out, report = cadapt.adapt(model, mesh, metric, hausd="none")
    assert report.snap_failures == 0 and report.converged
    assert cadapt.check(model, out) == []
    bounded, default = cadapt.adapt(model, mesh, metric)
    assert default.snap_failures == 0 and default.converged
    assert "--hausd 0.5 % of the local radius" in default.to_dict()["metric"]
    assert bounded.n_tets > out.n_tets and cadapt.check(model, bounded) == []
    s = cadapt.stats(out, metric, model=model)
    assert s["length"]["in_07_15"] > 0.85, s["length"]  # measured 0.907
    assert s["quality"]["above_01"] > 0.99, s["quality"]  # measured 1.0
    # The model from the Workplane, the Shape and the OCP shape is one and the same.
    for obj in [part.val(), part.val().wrapped]:
        m = cadapt.Model.from_cadquery(obj)
        assert [m.entities(d) for d in range(4)] == [model.entities(d) for d in range(4)]
