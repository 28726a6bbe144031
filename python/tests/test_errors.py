"""Every error class, each with the CLI's message naming the file or option and the fault."""

import numpy as np
import pytest

import cadapt
from conftest import repo


@pytest.fixture(scope="module")
def cube():
    return cadapt.Model.load(repo("models/cube/cube.step")), cadapt.Mesh.load(
        repo("models/cube/cube.msh"))


def test_every_error_is_a_cadapt_error():
    for e in [cadapt.UsageError, cadapt.FileError, cadapt.ModelError, cadapt.MetricError,
              cadapt.MeshError, cadapt.AdaptError]:
        assert issubclass(e, cadapt.Error) and issubclass(e, Exception)


def test_usage_errors(cube):
    model, mesh = cube
    with pytest.raises(cadapt.UsageError, match="unknown option `h_max`"):
        cadapt.adapt(model, mesh, "iso:0.3", h_max=1.0)
    with pytest.raises(cadapt.UsageError, match=r"alpha = 0.5 is outside \[√2/2, 1\]"):
        cadapt.adapt(model, mesh, "iso:0.3", alpha=0.5)
    with pytest.raises(cadapt.UsageError, match="threads must be at least 1"):
        cadapt.adapt(model, mesh, "iso:0.3", threads=0)
    with pytest.raises(cadapt.UsageError, match="tol 0.5 is not small against the model"):
        cadapt.check(model, mesh, tol=0.5)
    with pytest.raises(cadapt.UsageError, match="give target_tets=N or error=E"):
        cadapt.metric_from_fields(mesh, {"f": np.zeros(mesh.n_vertices)})
    with pytest.raises(cadapt.UsageError, match="expected a cadapt.Mesh"):
        cadapt.adapt(model, "cube.msh", "iso:0.3")


def test_file_errors(cube, tmp_path):
    _, mesh = cube
    with pytest.raises(cadapt.FileError, match="no/such.msh: cannot read"):
        cadapt.Mesh.load("no/such.msh")
    bad = tmp_path / "bad.msh"
    bad.write_text("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 2 1 2\n")
    with pytest.raises(cadapt.FileError, match=r"bad.msh:\d+: unexpected end of file"):
        cadapt.Mesh.load(bad)
    with pytest.raises(cadapt.FileError, match="unknown output format `.stl`"):
        mesh.save(tmp_path / "x.stl")
    with pytest.raises(cadapt.FileError, match="missing.sol: cannot read"):
        cadapt.stats(mesh, tmp_path / "missing.sol")


def test_model_errors(tmp_path):
    with pytest.raises(cadapt.ModelError, match="nothing.step"):
        cadapt.Model.load(tmp_path / "nothing.step")
    with pytest.raises(cadapt.ModelError, match="BREP bytes"):
        cadapt.Model.from_brep(b"not a brep")


def test_metric_errors(cube):
    model, mesh = cube
    with pytest.raises(cadapt.MetricError, match="metric `iso:abc`"):
        cadapt.adapt(model, mesh, "iso:abc")
    with pytest.raises(cadapt.MetricError, match="neither a preset"):
        cadapt.stats(mesh, "nonsense")
    with pytest.raises(cadapt.MetricError, match=f"3 sizes for a mesh of {mesh.n_vertices}"):
        cadapt.adapt(model, mesh, np.ones(3))
    with pytest.raises(cadapt.MetricError, match="vertex 1"):
        cadapt.stats(mesh, np.full(mesh.n_vertices, -1.0))
    with pytest.raises(cadapt.MetricError, match="not symmetric"):
        cadapt.stats(mesh, np.tile(np.array([[1, 2, 0], [0, 1, 0], [0, 0, 1.0]]),
                                   (mesh.n_vertices, 1, 1)))

    def broken(points):
        raise ValueError("no metric here")

    with pytest.raises(cadapt.MetricError, match="python:broken") as e:
        cadapt.adapt(model, mesh, broken)
    assert isinstance(e.value.__cause__, ValueError)

    def wrong_shape(points):
        return np.ones((len(points), 2))

    with pytest.raises(cadapt.MetricError, match=r"returned shape \[\d+, 2\]"):
        cadapt.stats(mesh, wrong_shape)


def test_mesh_errors(cube):
    model, _ = cube
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    with pytest.raises(cadapt.MeshError, match="uses vertex 7, but there are 4"):
        cadapt.Mesh(pts, np.array([[0, 1, 2, 7]]))
    inverted = cadapt.Mesh(pts, np.array([[0, 2, 1, 3]]))
    with pytest.raises(cadapt.MeshError, match="invalid mesh"):
        cadapt.adapt(model, inverted, "iso:0.3")


def test_adapt_errors(cube):
    model, mesh = cube
    with pytest.raises(cadapt.AdaptError, match="more than max_tets 10"):
        cadapt.adapt(model, mesh, "iso:0.05", max_tets=10)
