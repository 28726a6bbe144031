"""Physical groups through `cadapt adapt`, every output format read back by meshio, MSH by
Gmsh, and meshio meshes in and out of the Python API."""

import meshio
import numpy as np
import pytest

import cadapt
from conftest import GROUPS, repo, run

MODEL = repo("models/cube_hole/cube_hole.step")


@pytest.fixture(scope="module")
def adapted(cadapt_bin, grouped_mesh, tmp_path_factory):
    """`cadapt adapt` of the grouped mesh into every format."""
    d = tmp_path_factory.mktemp("adapted")
    outs = {}
    for name, extra in [
        ("ascii.msh", ["--vtu", d / "raw.vtu"]),
        ("binary.msh", ["--binary", "--vtu", d / "zlib.vtu", "--vtu-format", "zlib"]),
        ("refs.mesh", ["--vtu", d / "ascii.vtu", "--vtu-format", "ascii"]),
        ("refs.meshb", []),
        ("native.msh", ["--msh-parametric", "--msh-all-elements"]),
    ]:
        r = run([cadapt_bin, "adapt", "--model", MODEL, "--mesh", grouped_mesh,
                 "--metric", "iso:0.15", "-o", d / name, *extra])
        assert r.returncode == 0, r.stdout + r.stderr
        outs[name] = d / name
    for v in ["raw.vtu", "zlib.vtu", "ascii.vtu"]:
        outs[v] = d / v
    return outs


def test_named_groups_survive_adapt_for_gmsh(adapted):
    import gmsh

    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        for name in ["ascii.msh", "binary.msh", "native.msh"]:
            gmsh.open(str(adapted[name]))
            groups = {(d, t): gmsh.model.getPhysicalName(d, t)
                      for d, t in gmsh.model.getPhysicalGroups()}
            assert groups == GROUPS, name
            walls = gmsh.model.getEntitiesForPhysicalGroup(2, 3)
            assert len(walls) == 5, name  # the cube's other 4 faces and the hole's wall
            _, tags, _ = gmsh.model.mesh.getElements(3)
            assert sum(len(t) for t in tags) > 0
            gmsh.clear()
    finally:
        gmsh.finalize()


@pytest.mark.parametrize("name", ["ascii.msh", "binary.msh"])
def test_meshio_reads_our_msh_with_groups(adapted, name):
    m = meshio.read(adapted[name])
    assert {k: (int(v[0]), int(v[1])) for k, v in m.field_data.items()} == {
        n: (t, d) for (d, t), n in GROUPS.items()}
    types = {c.type for c in m.cells}
    assert types == {"tetra", "triangle"}
    phys = np.concatenate([p for c, p in zip(m.cells, m.cell_data["gmsh:physical"])
                           if c.type == "triangle"])
    assert set(phys.tolist()) == {1, 2, 3}
    # The parameters are node data meshio reads as point data, aligned with the points.
    params = m.point_data["cadapt:parameters"]
    assert params.shape == (len(m.points), 2)
    dims = m.point_data["gmsh:dim_tags"][:, 0]
    assert np.isfinite(params[dims == 2]).all() and np.isnan(params[dims == 3]).all()


def test_meshio_refuses_gmsh_native_parametric_nodes_as_documented(adapted):
    # meshio 5.3.5 prints "parametric nodes not implemented" and exits.
    with pytest.raises((Exception, SystemExit)):
        meshio.read(adapted["native.msh"])


@pytest.mark.parametrize("name", ["refs.mesh", "refs.meshb"])
def test_meshio_reads_our_medit_with_physical_references(adapted, name):
    m = meshio.read(adapted[name])
    refs = {c.type: set(r.tolist()) for c, r in zip(m.cells, m.cell_data["medit:ref"])}
    assert refs["tetra"] == {10} and refs["triangle"] == {1, 2, 3}


@pytest.mark.parametrize("name", ["raw.vtu", "zlib.vtu", "ascii.vtu"])
def test_meshio_reads_every_vtu_encoding(adapted, name):
    m = meshio.read(adapted[name])
    assert [c.type for c in m.cells] == ["tetra", "triangle"]
    names = {k: (int(v[0]), int(v[1])) for k, v in m.field_data.items()}
    assert names == {n: (t, d) for (d, t), n in GROUPS.items()}
    phys = dict(zip([c.type for c in m.cells], m.cell_data["physical"]))
    assert set(phys["tetra"].tolist()) == {10} and set(phys["triangle"].tolist()) == {1, 2, 3}
    ent = dict(zip([c.type for c in m.cells], m.cell_data["entity"]))
    assert len(set(ent["triangle"].tolist())) == 7
    assert np.isfinite(m.cell_data["eta"][0]).all() and np.isnan(m.cell_data["eta"][1]).all()
    assert m.point_data["h_min"].shape == (len(m.points),)
    # The three encodings hold the same mesh.
    ref = meshio.read(adapted["ascii.vtu"])
    np.testing.assert_array_equal(m.points, ref.points)
    np.testing.assert_array_equal(m.cells[0].data, ref.cells[0].data)


def test_cadapt_reads_every_format_it_writes(adapted):
    sizes = {}
    for name in ["ascii.msh", "binary.msh", "refs.mesh", "refs.meshb", "raw.vtu", "zlib.vtu",
                 "ascii.vtu", "native.msh"]:
        m = cadapt.Mesh.load(adapted[name])
        sizes[name] = m.n_tets
    assert len(set(sizes.values())) == 1, sizes


def test_meshio_round_trip_keeps_groups_and_cells(grouped_mesh, tmp_path):
    model = cadapt.Model.load(MODEL)
    out, report = cadapt.adapt(model, cadapt.Mesh.load(grouped_mesh), "iso:0.2")
    assert report.converged
    m = out.to_meshio()
    back = cadapt.Mesh.from_meshio(m)
    np.testing.assert_array_equal(back.points, out.points)
    # Cells come back grouped by entity: the same sets.
    key = lambda a: sorted(map(tuple, np.sort(a, axis=1).tolist()))
    assert key(back.tets) == key(out.tets) and key(back.triangles) == key(out.triangles)
    assert back.physical_groups == out.physical_groups
    assert [(d, t, n) for d, t, n, _ in out.physical_groups] == [
        (d, t, n) for (d, t), n in sorted(GROUPS.items())]
    # Through a file meshio writes itself, and back into cadapt's adaptation.
    p = tmp_path / "via_meshio.msh"
    meshio.write(p, m, file_format="gmsh")
    again = cadapt.Mesh.from_meshio(meshio.read(p))
    assert {(d, t) for d, t, _, _ in again.physical_groups} == set(GROUPS)
    out2, r2 = cadapt.adapt(model, again, "iso:0.2")
    assert r2.converged and cadapt.check(model, out2) == []
    assert [(d, t, n) for d, t, n, _ in out2.physical_groups] == [
        (d, t, n) for (d, t), n in sorted(GROUPS.items())]
