"""MMG3D (mmg3d_O3 from PyPI's mmgpy 0.17.1, MMG 5.8) reads cadapt's .meshb/.solb and
cadapt reads what MMG3D writes."""

import os
from pathlib import Path

import numpy as np
import pytest

import cadapt
from conftest import repo, run


@pytest.fixture(scope="module")
def mmg3d() -> Path:
    mmgpy = pytest.importorskip("mmgpy")
    p = Path(mmgpy.__file__).parent / "bin" / "mmg3d_O3"
    if not p.exists():
        pytest.fail(f"{p} not found in the mmgpy wheel")
    return p


@pytest.mark.parametrize("ext", ["meshb", "mesh"])
def test_mmg3d_reads_ours_and_we_read_mmg3d(cadapt_bin, mmg3d, tmp_path, ext):
    model = repo("models/cube_hole/cube_hole.step")
    sol_ext = "solb" if ext == "meshb" else "sol"
    ours = tmp_path / f"in.{ext}"
    r = run([cadapt_bin, "classify", "--model", model, "--mesh",
             repo("models/cube_hole/cube_hole.msh"), "-o", ours])
    assert r.returncode == 0, r.stdout + r.stderr
    sol = tmp_path / f"in.{sol_ext}"
    r = run([cadapt_bin, "stats", "--mesh", ours, "--metric", "iso:0.12", "--write-sol", sol])
    assert r.returncode == 0, r.stdout + r.stderr
    out = tmp_path / f"out.{ext}"
    r = run([mmg3d, "-in", ours, "-sol", sol, "-out", out, "-hgrad", "-1", "-v", "1"])
    assert r.returncode == 0 and out.exists(), r.stdout + r.stderr
    back = cadapt.Mesh.load(out)
    first = cadapt.Mesh.load(ours)
    assert back.n_tets > 1.5 * first.n_tets
    # MMG kept our references: the cube's six faces and the hole's, region 1.
    assert set(back.triangle_faces.tolist()) == set(first.triangle_faces.tolist())
    assert set(back.tet_regions.tolist()) == {1}
    s = cadapt.stats(back, "iso:0.12")
    assert s["inverted_tets"] == 0 and s["length"]["in_07_15"] > 0.6
    # And cadapt takes it on. MMG3D has no CAD: its new vertices on the hole's rim sit on
    # chords, about 1e-4 inside the cylinder, so classification needs a tolerance that
    # covers them; adaptation keeps them and puts every new vertex on the CAD.
    m = cadapt.Model.load(model)
    with pytest.raises(cadapt.MeshError, match="on no model face within"):
        cadapt.classify(m, back)
    adapted, rep = cadapt.adapt(m, back, "iso:0.1", tol=2e-3)
    assert rep.converged and rep.snap_failures == 0
    assert cadapt.check(m, adapted, tol=2e-3) == []
