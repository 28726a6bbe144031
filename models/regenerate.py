#!/usr/bin/env python3
"""Regenerate every test model of cadapt: CAD (cadquery), coarse initial meshes (Gmsh) and
the manifest of expected entity counts.

    python3 -m venv /tmp/venv-models
    /tmp/venv-models/bin/pip install cadquery gmsh      # about 1.8 GB; never in CI
    /tmp/venv-models/bin/python models/regenerate.py

    /tmp/venv-models/bin/python models/regenerate.py realcad   # only the meshes of
                                                              # models/realcad/ (gmsh alone:
                                                              # models/realcad/mesh_realcad.py)

Writes, for each model NAME, into models/NAME/: NAME.step (and NAME.brep where the STEP
alone would lose topology), NAME.msh (Gmsh MSH 4.1 ASCII with parametric coordinates), and
models/manifest.json. Gmsh's entity tags equal OCCT's TopExp::MapShapes indices for an
imported STEP or BREP, which is what cadapt's OCCT backend uses.
"""
import json
import math
import os
import sys

import cadquery as cq
import gmsh
from OCP.BOPAlgo import BOPAlgo_Builder
from OCP.BRepGProp import BRepGProp
from OCP.GProp import GProp_GProps
from OCP.BRepTools import BRepTools
from OCP.IFSelect import IFSelect_RetDone
from OCP.Interface import Interface_Static
from OCP.STEPControl import STEPControl_AsIs, STEPControl_Reader, STEPControl_Writer
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID, TopAbs_VERTEX
from OCP.TopExp import TopExp
from OCP.TopTools import TopTools_IndexedMapOfShape, TopTools_ListOfShape

HERE = os.path.dirname(os.path.abspath(__file__))


def general_fuse(shapes):
    """OCCT's general fuse: shapes split against each other, shared faces kept once, faces
    inside a solid kept as internal faces of it (a non-manifold model)."""
    args = TopTools_ListOfShape()
    for s in shapes:
        args.Append(s.wrapped)
    b = BOPAlgo_Builder()
    b.SetArguments(args)
    b.Perform()
    if b.HasErrors():
        raise RuntimeError("general fuse failed")
    return cq.Shape.cast(b.Shape())


def cube():
    return cq.Workplane("XY").box(1, 1, 1, centered=False).val()


def cube_hole():
    return (
        cq.Workplane("XY")
        .box(1, 1, 1, centered=False)
        .faces(">Z")
        .workplane()
        .center(0.5, 0.5)
        .hole(0.5)
        .val()
    )


def sphere():
    return cq.Workplane("XY").sphere(0.5).val()


def torus():
    return cq.Solid.makeTorus(1.0, 0.3)


def bracket():
    """An L bracket: a filleted inner corner, rounded outer edges and three holes."""
    base = cq.Workplane("XY").box(4, 2, 0.4, centered=(False, True, False))
    wall = cq.Workplane("XY").box(0.4, 2, 2.4, centered=(False, True, False))
    body = base.union(wall)
    body = body.edges(cq.selectors.BoxSelector((0.3, -1.1, 0.3), (0.5, 1.1, 0.5))).fillet(0.25)
    body = body.edges(cq.selectors.BoxSelector((3.9, -1.1, 0.3), (4.1, 1.1, 0.5))).fillet(0.15)
    body = body.edges(cq.selectors.BoxSelector((0.3, -1.1, 2.3), (0.5, 1.1, 2.5))).fillet(0.15)
    holes = (
        cq.Workplane("XY")
        .pushPoints([(1.6, 0.0), (3.0, 0.0)])
        .circle(0.25)
        .extrude(1.0)
        .translate((0, 0, -0.3))
    )
    through = cq.Workplane("YZ").center(0.0, 1.5).circle(0.3).extrude(1.0).translate((-0.3, 0, 0))
    return body.cut(holes).cut(through).val()


def two_boxes():
    a = cq.Workplane("XY").box(1, 1, 1, centered=False).val()
    b = cq.Workplane("XY").box(1, 1, 1, centered=False).translate((1, 0, 0)).val()
    return general_fuse([a, b])


def baffle():
    """The unit cube with an internal rectangular face at x = 0.5 (a baffle, like the
    seed's parachute canopy): one region, a face embedded in it."""
    box = cq.Workplane("XY").box(1, 1, 1, centered=False).val()
    plate = cq.Face.makeFromWires(
        cq.Wire.makePolygon(
            [(0.5, 0.25, 0.25), (0.5, 0.75, 0.25), (0.5, 0.75, 0.75), (0.5, 0.25, 0.75)],
            close=True,
        )
    )
    return general_fuse([box, plate])


# Coarser initial meshes of the curved models, for convergence studies that start coarser
# than every target size.
COARSE = {"cube_hole": 0.4, "sphere": 0.4, "torus": 0.5}

MODELS = {
    # name: (builder, mesh size, needs BREP to keep its topology)
    "cube": (cube, 0.1, False),
    "cube_hole": (cube_hole, 0.12, False),
    "sphere": (sphere, 0.12, False),
    "torus": (torus, 0.2, False),
    "bracket": (bracket, 0.35, False),
    "two_boxes": (two_boxes, 0.25, True),
    "baffle": (baffle, 0.15, True),
}


def counts(shape):
    out = {}
    for name, kind in [("vertices", TopAbs_VERTEX), ("edges", TopAbs_EDGE),
                       ("faces", TopAbs_FACE), ("solids", TopAbs_SOLID)]:
        m = TopTools_IndexedMapOfShape()
        TopExp.MapShapes_s(shape.wrapped, kind, m)
        out[name] = m.Extent()
    return out


def solid_volumes(shape):
    m = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape.wrapped, TopAbs_SOLID, m)
    vols = []
    for i in range(1, m.Extent() + 1):
        p = GProp_GProps()
        BRepGProp.VolumeProperties_s(m.FindKey(i), p)
        vols.append(p.Mass())
    return vols


def read_step_counts(path):
    """Entity counts of a STEP file read as cadapt reads it (non-manifold mode)."""
    Interface_Static.SetIVal_s("read.step.nonmanifold", 1)
    r = STEPControl_Reader()
    if r.ReadFile(path) != IFSelect_RetDone:
        raise RuntimeError(f"cannot read {path}")
    r.TransferRoots()
    return counts(cq.Shape.cast(r.OneShape()))


def write_step(shape, path, nonmanifold):
    Interface_Static.SetIVal_s("write.step.nonmanifold", 1 if nonmanifold else 0)
    w = STEPControl_Writer()
    w.Transfer(shape.wrapped, STEPControl_AsIs)
    if w.Write(path) != IFSelect_RetDone:
        raise RuntimeError(f"cannot write {path}")


def mesh_model(cad_path, msh_path, size, rewrite_brep, curvature=12):
    """Mesh with Gmsh. With rewrite_brep, Gmsh writes the BREP back over cad_path first:
    where Gmsh numbers entities otherwise than TopExp::MapShapes (sub-shapes of an embedded
    face), the BREP Gmsh writes is in Gmsh's order, so model and mesh tags agree."""
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Geometry.OCCImportLabels", 0)
        gmsh.open(cad_path)
        if rewrite_brep:
            gmsh.write(cad_path)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", curvature)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.option.setNumber("Mesh.RandomFactor", 1e-9)
        gmsh.model.mesh.generate(3)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.option.setNumber("Mesh.SaveParametric", 1)
        gmsh.option.setNumber("Mesh.SaveAll", 1)
        gmsh.option.setNumber("Mesh.Binary", 0)
        gmsh.write(msh_path)
        ents = {d: len(gmsh.model.getEntities(d)) for d in range(4)}
        ntags, _, _ = gmsh.model.mesh.getNodes()
        tets = gmsh.model.mesh.getElementsByType(4)[0]
        return ents, len(ntags), len(tets)
    finally:
        gmsh.finalize()


def write_iges(shape, path):
    """IGES of a model, to test the IGES reader (IGES keeps faces, not solids)."""
    from OCP.IGESControl import IGESControl_Writer
    w = IGESControl_Writer()
    w.AddShape(shape.wrapped)
    w.ComputeModel()
    if not w.Write(path):
        raise RuntimeError(f"cannot write {path}")


def realcad():
    """The meshes of the real-world STEP files in models/realcad/ (written by other CAD
    systems, not built here): its own script, which needs Gmsh only."""
    sys.path.insert(0, os.path.join(HERE, "realcad"))
    import mesh_realcad

    mesh_realcad.main(set())


def main():
    manifest = {}
    only = set(sys.argv[1:])
    if not only or "realcad" in only:
        realcad()
        only.discard("realcad")
        if not only and len(sys.argv) > 1:
            return
    old = os.path.join(HERE, "manifest.json")
    if only and os.path.exists(old):
        with open(old) as f:
            manifest = json.load(f)
    for name, (build, size, brep) in MODELS.items():
        if only and name not in only:
            continue
        d = os.path.join(HERE, name)
        os.makedirs(d, exist_ok=True)
        shape = build()
        step = os.path.join(d, f"{name}.step")
        write_step(shape, step, nonmanifold=brep)
        cad = step
        if brep:
            cad = os.path.join(d, f"{name}.brep")
            BRepTools.Write_s(shape.wrapped, cad)
        msh = os.path.join(d, f"{name}.msh")
        ents, nodes, tets = mesh_model(cad, msh, size, rewrite_brep=brep)
        if name == "cube":
            write_iges(shape, os.path.join(d, "cube.igs"))
        if name in COARSE:
            mesh_model(cad, os.path.join(d, f"{name}_coarse.msh"), COARSE[name], False, 0)
        c = counts(shape)
        gm = [ents[0], ents[1], ents[2], ents[3]]
        occ = [c["vertices"], c["edges"], c["faces"], c["solids"]]
        if gm != occ:
            raise RuntimeError(f"{name}: Gmsh sees {gm} entities, OCCT {occ}")
        manifest[name] = {
            "step_keeps_topology": read_step_counts(step) == counts(shape),
            "cad": os.path.relpath(cad, HERE),
            "step": os.path.relpath(step, HERE),
            "mesh": os.path.relpath(msh, HERE),
            "mesh_size": size,
            "counts": c,
            "solid_volumes": solid_volumes(shape),
            "mesh_nodes": nodes,
            "mesh_tets": tets,
        }
        print(f"{name}: {c} nodes={nodes} tets={tets}")
    with open(old, "w") as f:
        json.dump(manifest, f, indent=2, sort_keys=True)
        f.write("\n")


if __name__ == "__main__":
    main()
