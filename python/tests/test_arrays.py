"""numpy in and out, classification, check, stats, metric_from_fields, adapt on arrays."""

import numpy as np
import pytest

import cadapt
from conftest import repo


def cube_grid(n: int):
    """A Kuhn subdivision of the unit cube into 6 n³ positively oriented tets."""
    g = np.linspace(0.0, 1.0, n + 1)
    pts = np.array([[x, y, z] for z in g for y in g for x in g])
    idx = lambda i, j, k: i + (n + 1) * (j + (n + 1) * k)
    tets = []
    for k in range(n):
        for j in range(n):
            for i in range(n):
                c = [idx(i + a, j + b, k + d) for d in (0, 1) for b in (0, 1) for a in (0, 1)]
                # Kuhn's six tets along the diagonal c0 -> c7.
                for p in ([1, 3], [3, 2], [2, 6], [6, 4], [4, 5], [5, 1]):
                    t = [c[0], c[p[0]], c[p[1]], c[7]]
                    a, b, cc, d = pts[t]
                    if np.dot(np.cross(b - a, cc - a), d - a) < 0:
                        t[1], t[2] = t[2], t[1]
                    tets.append(t)
    return pts, np.array(tets)


@pytest.fixture(scope="module")
def cube_model():
    return cadapt.Model.load(repo("models/cube/cube.step"))


def test_numpy_arrays_round_trip_and_classify(cube_model):
    pts, tets = cube_grid(3)
    m = cadapt.Mesh(pts, tets)
    assert (m.n_vertices, m.n_tets) == (64, 162)
    assert not m.is_classified
    np.testing.assert_array_equal(m.points, pts)
    np.testing.assert_array_equal(m.tets, tets)
    c, report = cadapt.classify(cube_model, m)
    assert c.is_classified and report["triangles"] == len(c.triangles) == 108
    assert sorted(set(c.triangle_faces.tolist())) == [1, 2, 3, 4, 5, 6]
    assert cadapt.check(cube_model, c) == []
    violations, figures = cadapt.check(cube_model, c, report=True)
    assert violations == [] and figures["boundary_vertices"] == 56
    # An unclassified mesh is classified first, as the CLI's check does.
    assert cadapt.check(cube_model, m) == []


def test_stats_and_metric_from_fields_match_the_cli_figures(cube_model):
    pts, tets = cube_grid(4)
    m = cadapt.Mesh(pts, tets)
    s = cadapt.stats(m, "iso:0.25")
    assert (s["vertices"], s["tets"]) == (125, 384)
    assert s["length"]["min"] == pytest.approx(1.0) and s["quality"]["above_01"] == 1.0
    f = pts[:, 0] ** 2 + 10 * pts[:, 1] ** 2
    metric = cadapt.metric_from_fields(m, {"f": f}, target_tets=2000)
    assert metric.shape == (125, 6)
    assert np.all(metric[:, 0] > 0) and np.all(metric[:, 2] > 0)
    # The tensors are accepted back as a metric array, as is an (n, 3, 3) form.
    s2 = cadapt.stats(m, metric)
    full = np.zeros((125, 3, 3))
    for k, (i, j) in enumerate([(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]):
        full[:, i, j] = full[:, j, i] = metric[:, k]
    assert cadapt.stats(m, full) == s2


def test_adapt_arrays_in_and_out(cube_model):
    pts, tets = cube_grid(2)
    out, report = cadapt.adapt(cube_model, cadapt.Mesh(pts, tets), np.full(len(pts), 0.3))
    assert report.converged and report.snap_failures == 0
    d = report.to_dict()
    assert d["output"]["tets"] == out.n_tets and d["metric"] == "metric array"
    assert cadapt.check(cube_model, out) == []
    ent = out.vertex_entities
    assert ent.shape == (out.n_vertices, 2) and set(ent[:, 0].tolist()) == {0, 1, 2, 3}
    # Vertices on faces carry (u, v), those inside none.
    on_face = ent[:, 0] == 2
    assert np.isfinite(out.vertex_params[on_face]).all()
    assert np.isnan(out.vertex_params[ent[:, 0] == 3]).all()


def test_optimize_only_keeps_the_vertices_and_the_options_are_checked(cube_model):
    pts, tets = cube_grid(4)
    # Jitter the interior points so that there is shape to gain.
    rng = np.random.default_rng(7)
    inner = np.all((pts > 1e-9) & (pts < 1 - 1e-9), axis=1)
    pts = pts.copy()
    pts[inner] += rng.uniform(-0.05, 0.05, size=(inner.sum(), 3))
    mesh = cadapt.Mesh(pts, tets)
    out, report = cadapt.adapt(cube_model, mesh, "iso:0.25", optimize_only=True)
    d = report.to_dict()
    assert report.stop == "not_run" and out.n_vertices == len(pts)
    o = d["optimization"]
    assert o["above_target_after"] > o["above_target_before"], o
    assert cadapt.check(cube_model, out) == []
    with pytest.raises(cadapt.UsageError, match="optimize_target 2"):
        cadapt.adapt(cube_model, mesh, "iso:0.25", optimize_target=2.0)


def _face_triangles(m, face):
    """The triangles of `m` on model face `face`, each as its sorted vertex coordinates."""
    pts = m.points
    tris = [tuple(sorted(tuple(pts[v]) for v in t)) for t, f in zip(m.triangles, m.triangle_faces) if f == face]
    return sorted(tris)


def test_size_bounds_gradation_and_required_entities(cube_model):
    pts, tets = cube_grid(2)
    mesh = cadapt.Mesh(pts, tets)
    plain, _ = cadapt.adapt(cube_model, mesh, "iso:0.2")
    # hmin 0.2 makes iso:0.1 iso:0.2.
    bounded, r = cadapt.adapt(cube_model, mesh, "iso:0.1", hmin=0.2)
    assert r.to_dict()["metric"] == "iso:0.1 --hmin 0.2"
    assert 0.8 < bounded.n_tets / plain.n_tets < 1.25
    with pytest.raises(cadapt.UsageError, match="hmin 0.3 must be below hmax 0.1"):
        cadapt.adapt(cube_model, mesh, "iso:0.2", hmin=0.3, hmax=0.1)
    with pytest.raises(cadapt.UsageError, match="callable"):
        cadapt.adapt(cube_model, mesh, lambda p: np.full(len(p), 0.2), hmax=0.1)
    # Gradation of a size jump at one vertex refines around it: more tets than without.
    sizes = np.full(len(pts), 0.3)
    sizes[0] = 0.02
    sharp, _ = cadapt.adapt(cube_model, mesh, sizes)
    graded, r = cadapt.adapt(cube_model, mesh, sizes, hgrad=1.3)
    assert r.to_dict()["metric"] == "metric array --hgrad 1.3"
    assert graded.n_tets > sharp.n_tets
    # A required face keeps its triangles; the others are refined.
    classified, _ = cadapt.classify(cube_model, mesh)
    kept, r = cadapt.adapt(cube_model, mesh, "iso:0.15", required=["face:1"])
    # The tets on the kept face's coarse triangles cannot all be sized: no convergence is
    # asked, only a valid mesh on the CAD.
    assert r.snap_failures == 0 and cadapt.check(cube_model, kept) == []
    before = _face_triangles(classified, 1)
    assert before and _face_triangles(kept, 1) == before
    assert len(_face_triangles(kept, 2)) >= 4 * len(_face_triangles(classified, 2))
    with pytest.raises(cadapt.UsageError, match="face:99: the model has no such entity"):
        cadapt.adapt(cube_model, mesh, "iso:0.15", required="face:99")
