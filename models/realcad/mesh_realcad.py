#!/usr/bin/env python3
"""Initial meshes of the real-world STEP models in this directory (see README.md).

    python3 -m venv /tmp/venv-gmsh && /tmp/venv-gmsh/bin/pip install gmsh   # never in CI
    /tmp/venv-gmsh/bin/python models/realcad/mesh_realcad.py [NAME ...]

Only Gmsh is needed (not cadquery), so `models/regenerate.py` calls this and it also runs
alone. For each STEP file it writes NAME.msh next to it: Gmsh 4.15 OCC import, mesh size
0.05 x the bounding-box diagonal, other options at Gmsh's defaults (but see "pump"), MSH 4.1 ASCII with
parametric coordinates. Gmsh's entity tags equal OCCT's TopExp::MapShapes indices for an
imported STEP, so the mesh's tags are Gmsh's classification, which cadapt's tests compare
with their own. manifest.json gets each model's entity counts, diagonal, mesh size, node and
tet counts and solid volumes.
"""
import json
import math
import os
import sys

import gmsh

HERE = os.path.dirname(os.path.abspath(__file__))

MODELS = {
    # name: (STEP file, Mesh.MeshSizeFromCurvature: 0 = Gmsh's default, off)
    "pump": ("918_pump_carter_sup_21_03_2006.stp", 4),
    # The pump at Gmsh's defaults: its small split holes get a single chord across each
    # half, the diameter, shared by both halves' triangles. cadapt classifies it (a test
    # checks 100 % agreement) but Mesh::check and edge splitting do not accept an edge on two
    # model faces without a segment yet, so the pump is adapted from the mesh above, with
    # at least four elements around each hole.
    "pump_default": ("918_pump_carter_sup_21_03_2006.stp", 0),
    "zylkopf": ("Zylkopf.stp", 0),
    "as1": ("as1-tu-203.stp", 0),
    "angled": ("Angled.step", 0),
    "part": ("part.step", 0),
    "periodic_u_cst": ("periodic_u_cst.step", 0),
    "kurbelwelle": ("Kurbelwelle.stp", 0),
    "wrenchnut": ("wrenchnut.stp", 0),
    "wing_fuselage": ("wing_fuselage.step", 0),
    "mambo": ("mambo_s34.step", 0),
    "t20": ("t20_data.step", 0),
}


def mesh_one(name, step, curvature):
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        # One thread: Gmsh's result then does not depend on the machine.
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.option.setNumber("Geometry.OCCImportLabels", 0)
        gmsh.model.occ.importShapes(os.path.join(HERE, step))
        gmsh.model.occ.synchronize()
        x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(-1, -1)
        diag = math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2 + (z1 - z0) ** 2)
        size = 0.05 * diag
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", curvature)
        gmsh.model.mesh.generate(3)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.option.setNumber("Mesh.SaveParametric", 1)
        gmsh.option.setNumber("Mesh.Binary", 0)
        msh = os.path.join(HERE, f"{name}.msh")
        gmsh.write(msh)
        ntags, _, _ = gmsh.model.mesh.getNodes()
        tets = gmsh.model.mesh.getElementsByType(4)[0]
        vols = [gmsh.model.occ.getMass(3, t) for _, t in gmsh.model.getEntities(3)]
        return {
            "step": step,
            "mesh": f"{name}.msh",
            "counts": [len(gmsh.model.getEntities(d)) for d in range(4)],
            "diagonal": diag,
            "mesh_size": size,
            "mesh_size_from_curvature": curvature,
            "mesh_nodes": len(ntags),
            "mesh_tets": len(tets),
            "solid_volumes": vols,
        }
    finally:
        gmsh.finalize()


def main(only):
    path = os.path.join(HERE, "manifest.json")
    manifest = {}
    if only and os.path.exists(path):
        with open(path) as f:
            manifest = json.load(f)
    for name, (step, curvature) in MODELS.items():
        if only and name not in only:
            continue
        manifest[name] = mesh_one(name, step, curvature)
        print(name, manifest[name]["mesh_tets"], "tets")
    with open(path, "w") as f:
        json.dump(manifest, f, indent=2, sort_keys=True)
        f.write("\n")


if __name__ == "__main__":
    main(set(sys.argv[1:]))
