"""Shared fixtures of cadapt's Python tests (run by .ci/python)."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def repo(rel: str) -> Path:
    return REPO / rel


@pytest.fixture(scope="session")
def cadapt_bin() -> Path:
    """The CLI, built by .ci/python (or named by CADAPT_BIN)."""
    p = Path(os.environ.get("CADAPT_BIN", REPO / "target" / "release" / "cadapt"))
    if not p.exists():
        pytest.fail(f"{p} not found: build it with `cargo build --release` (.ci/python does)")
    return p


def run(cmd, **kw) -> subprocess.CompletedProcess:
    """Run a command, text output, no check."""
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


@pytest.fixture(scope="session")
def grouped_mesh(tmp_path_factory) -> Path:
    """Gmsh's mesh of models/cube_hole with named groups (inlet, outlet, walls on the other
    faces, fluid), as a Gmsh user writes it: only grouped elements, parametric nodes."""
    import gmsh

    out = tmp_path_factory.mktemp("groups") / "groups.msh"
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.importShapes(str(repo("models/cube_hole/cube_hole.step")))
        gmsh.model.occ.synchronize()
        surfaces = [t for _, t in gmsh.model.getEntities(2)]
        gmsh.model.addPhysicalGroup(2, surfaces[:1], 1, "inlet")
        gmsh.model.addPhysicalGroup(2, surfaces[1:2], 2, "outlet")
        gmsh.model.addPhysicalGroup(2, surfaces[2:], 3, "walls")
        gmsh.model.addPhysicalGroup(3, [t for _, t in gmsh.model.getEntities(3)], 10, "fluid")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.2)
        gmsh.option.setNumber("Mesh.SaveParametric", 1)
        gmsh.model.mesh.generate(3)
        gmsh.write(str(out))
    finally:
        gmsh.finalize()
    return out


GROUPS = {(2, 1): "inlet", (2, 2): "outlet", (2, 3): "walls", (3, 10): "fluid"}
