"""cadapt: anisotropic tetrahedral mesh adaptation on CAD models by local mesh modification
(Li, Shephard & Beall 2005), from Python.

    import cadapt
    model = cadapt.Model.load("part.step")          # or Model.from_cadquery(workplane)
    mesh = cadapt.Mesh.load("part.msh")             # or Mesh(points, tets), Mesh.from_meshio(m)
    out, report = cadapt.adapt(model, mesh, "wall:0.002,0.1,0.05", l_up=1.5)
    assert cadapt.check(model, out) == []
    out.save("adapted.msh")                         # .msh, .mesh, .meshb, .vtu

Units are the model's. A metric is a SPEC string (``shock:T``, ``iso:H``, ``wall:HN,HT,W``,
a ``.sol``/``.solb``/``.msh`` file), an ``(n,)`` array of sizes or an ``(n, 6)`` array of
tensors ``[m11, m12, m22, m13, m23, m33]`` (MMG's order; an ``(n, 3, 3)`` array is taken
too) at the mesh's vertices, or a callable on an ``(m, 3)`` array of points returning one of
those forms for the ``m`` points; a callable is evaluated exactly at every new vertex, as the
analytic presets are, and must be a pure function of the points.

Errors raise :class:`Error` subclasses with the command line's messages. ``adapt`` releases
the GIL while it works; Ctrl-C stops it at the end of its current refinement iteration and
raises ``KeyboardInterrupt``, returning nothing.
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Callable, Union

import numpy as np

from . import _cadapt
from ._cadapt import (
    AdaptError,
    Error,
    FileError,
    MeshError,
    MetricError,
    ModelError,
    UsageError,
)

__all__ = [
    "Model",
    "Mesh",
    "Report",
    "adapt",
    "classify",
    "check",
    "stats",
    "metric_from_fields",
    "Error",
    "UsageError",
    "FileError",
    "ModelError",
    "MetricError",
    "MeshError",
    "AdaptError",
]

MetricLike = Union[str, os.PathLike, np.ndarray, Callable[[np.ndarray], np.ndarray]]

# MMG's component order: (row, column) of m11 m12 m22 m13 m23 m33.
_MMG_ORDER = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]


def _tensors_from(a: np.ndarray, what: str) -> np.ndarray:
    """An ``(m,)`` or ``(m, 6)`` float array from any accepted metric array form."""
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    if a.ndim == 3 and a.shape[1:] == (3, 3):
        if not np.allclose(a, np.transpose(a, (0, 2, 1)), rtol=1e-10, atol=0.0):
            raise MetricError(f"{what}: the (m, 3, 3) tensors are not symmetric")
        a = np.ascontiguousarray(np.stack([a[:, i, j] for i, j in _MMG_ORDER], axis=1))
    return a


class Model:
    """A CAD model, read by Debian's OCCT 7.6 inside cadapt. Entity tags are OCCT's
    ``TopExp::MapShapes`` indices (Gmsh's tags for the same file)."""

    def __init__(self, native: "_cadapt.Model"):
        self._native = native

    @staticmethod
    def load(path: Union[str, os.PathLike]) -> "Model":
        """Read a STEP (``.step``/``.stp``), BREP (``.brep``) or IGES (``.igs``/``.iges``)
        file. Raises :class:`ModelError`."""
        return Model(_cadapt.Model.load(os.fspath(path)))

    @staticmethod
    def from_brep(data: bytes) -> "Model":
        """A model from the bytes of a BREP file, as any OCCT build writes them."""
        return Model(_cadapt.Model.from_brep(bytes(data)))

    @staticmethod
    def from_cadquery(obj: Any) -> "Model":
        """A model from a cadquery ``Workplane`` or ``Shape``, or an OCP ``TopoDS_Shape``.

        The shape is written to BREP by the caller's own OCCT (OCP's) and read back by
        cadapt's: no OCCT object crosses between the two builds. A ``Workplane`` gives all
        its solids (as one compound when there are several)."""
        shape = obj
        if hasattr(shape, "vals") and hasattr(shape, "toOCC"):  # a cadquery Workplane
            solids = [v for v in shape.vals() if hasattr(v, "wrapped")]
            if not solids:
                raise ModelError("the Workplane holds no shape")
            if len(solids) == 1:
                shape = solids[0]
            else:
                import cadquery as cq

                shape = cq.Compound.makeCompound(solids)
        if hasattr(shape, "wrapped"):  # a cadquery Shape
            shape = shape.wrapped
        try:
            from OCP.BRepTools import BRepTools
        except ImportError as e:  # pragma: no cover - only without OCP
            raise ModelError("from_cadquery needs cadquery (OCP) installed") from e
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "shape.brep")
            # Format version 1 with no triangulation: what every OCCT since 6 reads.
            try:
                from OCP.TopTools import TopTools_FormatVersion

                ok = BRepTools.Write_s(
                    shape, path, False, False, TopTools_FormatVersion.TopTools_FormatVersion_VERSION_1
                )
            except (ImportError, TypeError, AttributeError):
                ok = BRepTools.Write_s(shape, path)
            if ok is False or not os.path.exists(path):
                raise ModelError("OCP could not write the shape as BREP")
            with open(path, "rb") as f:
                data = f.read()
        return Model.from_brep(data)

    def entities(self, dim: int) -> list[int]:
        """Tags of the entities of dimension ``dim`` (0 vertices .. 3 solids)."""
        return self._native.entities(dim)

    @property
    def size(self) -> float:
        """The diagonal of the model's bounding box, model units."""
        return self._native.size()

    def __repr__(self) -> str:
        return repr(self._native)


class Mesh:
    """A tetrahedral mesh with its classification on model entities and its physical
    groups. Arrays are numpy copies; vertex indices are 0-based into ``points``."""

    def __init__(
        self,
        points: Any,
        tets: Any,
        *,
        regions: Any = None,
        triangles: Any = None,
        faces: Any = None,
        groups: Any = None,
    ):
        """A mesh from arrays: ``points`` ``(n, 3)``, ``tets`` ``(m, 4)`` positively oriented,
        optional ``regions`` ``(m,)``, ``triangles`` ``(k, 3)`` with their model ``faces``
        ``(k,)``, and ``groups`` ``[(dim, tag, name, entities)]``. Without triangles the mesh
        is unclassified; ``adapt`` and ``classify`` classify it onto the model."""
        if isinstance(points, _cadapt.Mesh):
            self._native = points
            return
        p = np.ascontiguousarray(np.asarray(points, dtype=np.float64))
        t = np.ascontiguousarray(np.asarray(tets, dtype=np.int64))
        kw: dict[str, Any] = {}
        if regions is not None:
            kw["regions"] = np.ascontiguousarray(np.asarray(regions, dtype=np.int64))
        if triangles is not None:
            kw["triangles"] = np.ascontiguousarray(np.asarray(triangles, dtype=np.int64))
            if faces is not None:
                kw["faces"] = np.ascontiguousarray(np.asarray(faces, dtype=np.int64))
        if groups is not None:
            kw["groups"] = [
                (int(d), int(tag), str(name), [int(e) for e in ents])
                for d, tag, name, ents in groups
            ]
        self._native = _cadapt.Mesh(p, t, **kw)

    @staticmethod
    def load(path: Union[str, os.PathLike]) -> "Mesh":
        """Read ``.msh`` (Gmsh 4.1 or 2.2), ``.mesh``/``.meshb`` (Medit) or ``.vtu``.
        Raises :class:`FileError` naming the file, the line or byte, and the fault."""
        return Mesh(_cadapt.Mesh.load(os.fspath(path)), None)

    @staticmethod
    def from_meshio(m: Any) -> "Mesh":
        """A mesh from a ``meshio.Mesh``: its ``tetra`` cells, and its ``triangle`` cells
        with their entity tags (``gmsh:geometrical``, else ``medit:ref``) and physical
        groups (``gmsh:physical`` with the names of ``field_data``), read as the
        equivalent Medit file would be."""
        tets, regions, tris, faces = [], [], [], []
        pairs: set[tuple[int, int, int]] = set()

        def data(key: str, k: int):
            v = m.cell_data.get(key)
            return None if v is None else np.asarray(v[k])

        for k, block in enumerate(m.cells):
            geo = data("gmsh:geometrical", k)
            if geo is None:
                geo = data("medit:ref", k)
            phys = data("gmsh:physical", k)
            n = len(block.data)
            ent = geo if geo is not None else (phys if phys is not None else np.zeros(n, int))
            dim = {"tetra": 3, "triangle": 2}.get(block.type)
            if dim is None:
                continue
            if phys is not None:
                pairs.update(zip([dim] * n, phys.tolist(), ent.tolist()))
            (tets if dim == 3 else tris).append(np.asarray(block.data))
            (regions if dim == 3 else faces).append(ent)
        if not tets:
            raise MeshError("the meshio mesh has no tetra cells")
        names = {(int(v[1]), int(v[0])): k for k, v in getattr(m, "field_data", {}).items()
                 if len(v) == 2}
        groups: dict[tuple[int, int], set[int]] = {}
        for dim, tag, e in pairs:
            if tag != 0:
                groups.setdefault((dim, int(tag)), set()).add(int(e))
        group_list = [(d, t, names.get((d, t), ""), sorted(es)) for (d, t), es in groups.items()]
        return Mesh(
            m.points[:, :3],
            np.concatenate(tets),
            regions=np.concatenate(regions),
            triangles=np.concatenate(tris) if tris else None,
            faces=np.concatenate(faces) if tris else None,
            groups=group_list or None,
        )

    def to_meshio(self, *, parameters: bool = False) -> Any:
        """The mesh as a ``meshio.Mesh``: ``tetra``, ``triangle`` and ``line`` (segment)
        cells in one block per model entity, ``gmsh:geometrical`` (model entity) and ``gmsh:physical`` (lowest
        physical group, 0 for none) cell data, group names as ``field_data`` (``{name:
        [tag, dim]}``), with ``parameters`` the vertex parameters as point data
        ``cadapt:parameters`` (two components, which meshio's MSH writer refuses), and for a
        classified mesh each vertex's entity as ``gmsh:dim_tags`` (so that meshio can write
        it as MSH 4.1)."""
        import meshio

        cells, geo, phys = [], [], []
        # One block per model entity, as meshio gives Gmsh's element blocks: its MSH writer
        # writes each block under one entity.
        for kind, conn, ents, dim in [
            ("tetra", self.tets, self.tet_regions, 3),
            ("triangle", self.triangles, self.triangle_faces, 2),
            ("line", self.segments, self.segment_edges, 1),
        ]:
            groups = self.cell_physical(dim)
            for e in np.unique(ents):
                sel = ents == e
                cells.append((kind, conn[sel]))
                geo.append(ents[sel])
                phys.append(groups[sel])
        field_data = {name: np.array([tag, dim]) for dim, tag, name, _ in self.physical_groups
                      if name}
        point_data = {"cadapt:parameters": self.vertex_params} if parameters else {}
        entities = self.vertex_entities
        if len(entities) and (entities[:, 0] >= 0).all():
            # What meshio's MSH 4.1 writer needs to place nodes in entity blocks.
            point_data["gmsh:dim_tags"] = entities
        return meshio.Mesh(
            self.points,
            cells,
            cell_data={"gmsh:geometrical": geo, "gmsh:physical": phys},
            field_data=field_data,
            point_data=point_data,
        )

    def save(self, path: Union[str, os.PathLike], **options: Any) -> None:
        """Write the mesh, the format by extension: ``.msh`` (MSH 4.1, physical groups,
        parameters), ``.mesh``/``.meshb`` (Medit), ``.vtu``. All or nothing. Options, as
        the CLI's: ``binary``, ``msh_parametric``, ``msh_all_elements``, ``medit_refs``
        (``auto``, ``entity``, ``physical``), ``vtu_format`` (``raw``, ``zlib``,
        ``ascii``)."""
        known = {"binary", "msh_parametric", "msh_all_elements", "medit_refs", "vtu_format"}
        unknown = set(options) - known
        if unknown:
            raise UsageError(f"unknown option(s) {sorted(unknown)} (save takes {sorted(known)})")
        self._native.save(os.fspath(path), **options)

    @property
    def points(self) -> np.ndarray:
        """Vertex positions ``(n, 3)``, model units."""
        return self._native.points

    @property
    def tets(self) -> np.ndarray:
        """Tets ``(m, 4)``, 0-based, positively oriented."""
        return self._native.tets

    @property
    def tet_regions(self) -> np.ndarray:
        """The model solid of each tet ``(m,)``."""
        return self._native.tet_regions

    @property
    def triangles(self) -> np.ndarray:
        """Boundary and interface triangles ``(k, 3)``."""
        return self._native.triangles

    @property
    def triangle_faces(self) -> np.ndarray:
        """The model face of each triangle ``(k,)``."""
        return self._native.triangle_faces

    @property
    def segments(self) -> np.ndarray:
        """Segments on model edges ``(s, 2)``."""
        return self._native.segments

    @property
    def segment_edges(self) -> np.ndarray:
        """The model edge of each segment ``(s,)``."""
        return self._native.segment_edges

    @property
    def vertex_entities(self) -> np.ndarray:
        """Each vertex's model entity ``(dim, tag)``, ``(n, 2)``; ``(-1, -1)`` if none."""
        return self._native.vertex_entities

    @property
    def vertex_params(self) -> np.ndarray:
        """Each vertex's parameters on its entity ``(n, 2)`` (NaN where none)."""
        return self._native.vertex_params

    @property
    def physical_groups(self) -> list[tuple[int, int, str, list[int]]]:
        """``[(dim, tag, name, entities)]``; ``name`` is ``""`` for an unnamed group."""
        return self._native.physical_groups

    def cell_physical(self, dim: int) -> np.ndarray:
        """The lowest physical group tag of each cell of dimension ``dim`` (3 tets, 2
        triangles, 1 segments), 0 where the cell's entity is in none."""
        return self._native.cell_physical(dim)

    @property
    def is_classified(self) -> bool:
        """Whether the mesh carries classification (triangles or a model topology)."""
        return self._native.is_classified

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return self._native.n_vertices

    @property
    def n_tets(self) -> int:
        """Number of tets."""
        return self._native.n_tets

    def __repr__(self) -> str:
        return repr(self._native)


class Report:
    """What :func:`adapt` did: the command line's ``--report`` JSON."""

    def __init__(self, native: "_cadapt.Report"):
        self._native = native

    @property
    def json(self) -> str:
        """The report as JSON text."""
        return self._native.json

    def to_dict(self) -> dict[str, Any]:
        """The report as a dict (statistics of input and output, iterations, operation
        counts, vetoes, snap failures, stop reason, times)."""
        return json.loads(self._native.json)

    @property
    def converged(self) -> bool:
        """Whether ``L'max <= L_up`` at the end."""
        return self._native.converged

    @property
    def snap_failures(self) -> int:
        """Boundary vertices left off the CAD (target 0)."""
        return self._native.snap_failures

    @property
    def stop(self) -> str:
        """``converged``, ``stalled``, ``iteration_cap`` or ``no_progress``."""
        return self._native.stop

    def __repr__(self) -> str:
        return repr(self._native)


def _metric_args(metric: MetricLike) -> tuple[str, Any]:
    """What the native side takes: a kind and its value."""
    if isinstance(metric, (str, os.PathLike)):
        return "spec", os.fspath(metric)
    if callable(metric):
        f = metric
        name = getattr(f, "__name__", "callable")

        def evaluate(points: np.ndarray) -> np.ndarray:
            return _tensors_from(f(points), f"metric callable {name}")

        evaluate.__name__ = name
        return "callable", evaluate
    a = _tensors_from(metric, "metric array")
    if a.ndim == 1:
        return "sizes", a
    if a.ndim == 2 and a.shape[1] == 6:
        return "tensors", a
    raise MetricError(
        f"metric array of shape {a.shape}: expected (n,) sizes, (n, 6) or (n, 3, 3) tensors"
    )


def _mesh(mesh: Mesh) -> "_cadapt.Mesh":
    if not isinstance(mesh, Mesh):
        raise UsageError(f"expected a cadapt.Mesh, got {type(mesh).__name__}")
    return mesh._native


def _model(model: Model) -> "_cadapt.Model":
    if not isinstance(model, Model):
        raise UsageError(f"expected a cadapt.Model, got {type(model).__name__}")
    return model._native


def adapt(model: Model, mesh: Mesh, metric: MetricLike, *, plots: Union[str, os.PathLike, None] = None,
          **options: Any) -> tuple[Mesh, Report]:
    """Adapt ``mesh`` to ``metric`` on ``model`` (the seed's Fig. 6): classify it onto the
    model from scratch, coarsen, refine, snap new boundary vertices onto the CAD, correct
    shapes. Returns the adapted mesh (physical groups kept) and the report; the input mesh
    is not changed.

    Options are the CLI's, by name: ``l_up``, ``l_low``, ``alpha``, ``max_iterations``,
    ``final_rounds``, ``optimize_passes``, ``optimize_target``, ``optimize_only``,
    ``chords_first``, ``hmin``, ``hmax``, ``hausd`` (these three not with a callable metric; ``hausd`` is a
    number of model units, ``"auto"`` (the default, but for a callable metric) or ``"none"``), ``hgrad``,
    ``required`` (a string
    ``"face:1,edge:4"`` or a list of such names and physical group names), ``threads``,
    ``tol``, ``max_tets``; ``plots`` is where the Fig. 32 histograms go: an existing
    directory (``edge-lengths.svg``, ``quality.svg`` in it) or a file prefix in one
    (``PREFIX-edge-lengths.svg``, ``PREFIX-quality.svg``).

    An adaptation that did not converge or left vertices off the CAD is not an error: see
    ``report.converged`` and ``report.snap_failures``.
    """
    kind, value = _metric_args(metric)
    native, report = _cadapt.adapt(
        _model(model), _mesh(mesh), kind, value, options,
        None if plots is None else os.fspath(plots),
    )
    return Mesh(native, None), Report(report)


def classify(model: Model, mesh: Mesh, *, tol: float | None = None) -> tuple[Mesh, dict[str, Any]]:
    """Classify ``mesh`` onto ``model`` from scratch (the CLI's ``classify``): returns the
    classified mesh and the report (counts per dimension, tolerance, agreement with the
    mesh's own tags)."""
    native, report = _cadapt.classify(_model(model), _mesh(mesh), tol)
    return Mesh(native, None), json.loads(report)


def check(model: Model, mesh: Mesh, *, tol: float | None = None, report: bool = False) -> Any:
    """The CLI's ``check``: every violation (mesh invariants, vertices off their entity or
    their parameters' point, cells on missing entities, entities without mesh), as a list of
    messages; empty when the mesh passes. With ``report=True``, ``(violations, figures)``
    where ``figures`` is the ``--json`` dict (distances, chord error, volumes)."""
    violations, figures = _cadapt.check(_model(model), _mesh(mesh), tol)
    return (violations, json.loads(figures)) if report else violations


def stats(mesh: Mesh, metric: MetricLike, *, model: Model | None = None,
          l_low: float | None = None, l_up: float | None = None,
          plots: Union[str, os.PathLike, None] = None) -> dict[str, Any]:
    """The seed's Fig. 32 figures of ``mesh`` under ``metric`` (the CLI's ``stats --json``):
    counts, edge lengths in metric space (min, max, mean, fraction in the band and in [0.7,
    1.5], histogram) and η' (min, mean, fractions above 0.1 and 0.2, histogram). ``model``
    is needed for ``wall:`` metrics; ``plots`` writes the two SVG histograms."""
    kind, value = _metric_args(metric)
    s = _cadapt.stats(
        _mesh(mesh), kind, value, None if model is None else _model(model), l_low, l_up,
        None if plots is None else os.fspath(plots),
    )
    return json.loads(s)


def metric_from_fields(mesh: Mesh, fields: dict[str, Any], *, target_tets: float | None = None,
                       error: float | None = None, norm: float = 2.0, hmin: float | None = None,
                       hmax: float | None = None, aniso_max: float = 1000.0,
                       gradation: float | None = 1.5) -> np.ndarray:
    """A metric from vertex fields (the CLI's ``metric``): ``fields`` maps names to ``(n,)``
    or ``(n, k)`` arrays at the mesh's vertices. Hessian recovery, Lp error
    equidistribution for ``target_tets`` or ``error``, size bounds, anisotropy bound,
    gradation (``None`` for none). Returns ``(n, 6)`` tensors in MMG order, ready to pass
    to :func:`adapt`."""
    fs = []
    for name, values in fields.items():
        a = np.asarray(values, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[0] != mesh.n_vertices:
            raise UsageError(
                f"field {name!r}: shape {a.shape} for a mesh of {mesh.n_vertices} vertices"
            )
        fs.append((str(name), int(a.shape[1]), a.reshape(-1).tolist()))
    return _cadapt.metric_from_fields(
        _mesh(mesh), fs, target_tets, error, norm, hmin, hmax, aniso_max, gradation
    )
