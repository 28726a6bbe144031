#!/usr/bin/env python3
"""Small files written by Gmsh itself, so cadapt's readers are tested against the real
producer: a coarse unit-cube mesh in MSH 4.1 binary and MSH 2.2 ASCII, and a metric as
$NodeData (9 components, ASCII and binary). Run with the models' venv (see
models/regenerate.py); the outputs are committed."""
import os
import gmsh

HERE = os.path.dirname(os.path.abspath(__file__))
gmsh.initialize()
gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
gmsh.model.occ.synchronize()
gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
gmsh.model.mesh.generate(3)
gmsh.option.setNumber("Mesh.SaveAll", 1)
gmsh.option.setNumber("Mesh.SaveParametric", 1)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
gmsh.option.setNumber("Mesh.Binary", 1)
gmsh.write(os.path.join(HERE, "cube_coarse_bin41.msh"))
gmsh.option.setNumber("Mesh.Binary", 0)
gmsh.write(os.path.join(HERE, "cube_coarse_41.msh"))
gmsh.option.setNumber("Mesh.SaveParametric", 0)
gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
gmsh.write(os.path.join(HERE, "cube_coarse_22.msh"))

tags, coords, _ = gmsh.model.mesh.getNodes()
data = []
for i in range(len(tags)):
    x, y, z = coords[3 * i:3 * i + 3]
    h = 0.1 + 0.2 * x
    l = 1.0 / (h * h)
    data.append([l, 0.0, 0.0, 0.0, 4 * l, 0.0, 0.0, 0.0, 9 * l])
view = gmsh.view.add("metric")
gmsh.view.addModelData(view, 0, gmsh.model.list()[0], "NodeData", list(tags), data)
gmsh.option.setNumber("PostProcessing.SaveMesh", 0)
gmsh.option.setNumber("Mesh.Binary", 0)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
gmsh.view.write(view, os.path.join(HERE, "cube_coarse_metric_41.msh"))
gmsh.option.setNumber("Mesh.Binary", 1)
gmsh.view.write(view, os.path.join(HERE, "cube_coarse_metric_bin41.msh"))
gmsh.finalize()
