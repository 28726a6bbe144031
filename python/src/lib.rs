//! `cadapt._cadapt`: the native half of the `cadapt` Python package. The public API, its
//! argument checking and its documentation are in `cadapt/__init__.py`; this module holds
//! the objects (`Model`, `Mesh`, `Report`) and the commands, with the CLI's semantics and
//! messages. Units are model units throughout; metric tensors are `[m11, m12, m22, m13,
//! m23, m33]` (MMG's `.sol` order), in model units⁻².

use cadapt::adapt::{adapt as run_adapt, AdaptError as DriverError, Options};
use cadapt::budget::{default_max_tets, estimated_tets};
use cadapt::classify::{classify as run_classify, ClassifyOptions, MAX_RELATIVE_TOL};
use cadapt::geometry::GeometricModel;
use cadapt::geometry_check::check_against_model;
use cadapt::io::{self, MeshFile};
use cadapt::mesh::{GeomEntity, Mesh, PhysicalGroup, PhysicalGroups, VertId, NO_PARAMS};
use cadapt::metric::{
    check_vertex_metrics, load_metric_with_model, MeshMetric, Metric, MetricSource, SourceError,
    VertexField, SIZE_RANGE,
};
use cadapt::model::model_size;
use glam::DVec3;
use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

create_exception!(
    _cadapt,
    Error,
    PyException,
    "Base class of every cadapt error."
);
create_exception!(
    _cadapt,
    UsageError,
    Error,
    "An option value out of its range, or an unknown option (the CLI's exit status 2)."
);
create_exception!(
    _cadapt,
    FileError,
    Error,
    "A mesh, field or metric file that cannot be read or written, or is malformed; the \
     message names the file, the place in it and the fault."
);
create_exception!(
    _cadapt,
    ModelError,
    Error,
    "A CAD model that cannot be read, or a geometric query that failed."
);
create_exception!(
    _cadapt,
    MetricError,
    Error,
    "A metric that is not valid: a bad SPEC, a tensor that is not SPD, a size out of range, \
     a wrong count, a metric callable that raised or returned a bad array."
);
create_exception!(
    _cadapt,
    MeshError,
    Error,
    "A mesh whose tets are invalid (inverted, duplicated, overlapping) or that cannot be \
     classified onto the model."
);
create_exception!(
    _cadapt,
    AdaptError,
    Error,
    "An adaptation that could not run, or that asks for more tets than `max_tets`."
);

fn file_err(e: impl std::fmt::Display) -> PyErr {
    FileError::new_err(e.to_string())
}

fn metric_err(e: impl std::fmt::Display) -> PyErr {
    MetricError::new_err(e.to_string())
}

fn model_err(e: impl std::fmt::Display) -> PyErr {
    ModelError::new_err(e.to_string())
}

// ---------------------------------------------------------------- Model

/// A CAD model (OCCT 7.6 through cadapt's bridge). Entity tags are OCCT's
/// `TopExp::MapShapes` indices, which are Gmsh's tags for the same file.
#[pyclass(module = "cadapt._cadapt", name = "Model", frozen)]
struct PyModel {
    model: Box<dyn GeometricModel>,
    origin: String,
}

#[pymethods]
impl PyModel {
    /// Load a STEP, BREP or IGES file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let model = py
            .detach(|| cadapt::model::load_model(&path))
            .map_err(model_err)?;
        Ok(PyModel {
            model,
            origin: path.display().to_string(),
        })
    }

    /// A model from the bytes of a BREP file (OCCT's native format), as any OCCT build
    /// writes them: they go through a temporary file, never as OCCT objects.
    #[staticmethod]
    fn from_brep(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        let dir = tempfile::tempdir().map_err(file_err)?;
        let path = dir.path().join("model.brep");
        std::fs::write(&path, data).map_err(file_err)?;
        let model = py
            .detach(|| cadapt::model::load_model(&path))
            .map_err(|e| ModelError::new_err(format!("BREP bytes: {e}")))?;
        Ok(PyModel {
            model,
            origin: "<brep bytes>".into(),
        })
    }

    /// Entities of dimension `dim` (0 vertices, 1 edges, 2 faces, 3 solids), by tag.
    fn entities(&self, dim: u8) -> PyResult<Vec<i32>> {
        if dim > 3 {
            return Err(UsageError::new_err(format!("dimension {dim} is not 0..3")));
        }
        Ok(self.model.entities(dim).iter().map(|e| e.tag).collect())
    }

    /// The diagonal of the model's bounding box, model units.
    fn size(&self) -> PyResult<f64> {
        model_size(self.model.as_ref()).map_err(model_err)
    }

    fn __repr__(&self) -> String {
        let n = |d| self.model.entities(d).len();
        format!(
            "Model({:?}: {} solids, {} faces, {} edges, {} vertices)",
            self.origin,
            n(3),
            n(2),
            n(1),
            n(0)
        )
    }
}

// ---------------------------------------------------------------- Mesh

/// A physical group as Python sees it: `(dim, tag, name, entities)`.
type GroupSpec = (u8, i32, String, Vec<i32>);

/// A tetrahedral mesh with its classification and physical groups. Vertex ids are dense,
/// `0..n_vertices`, in the order of `points`.
#[pyclass(module = "cadapt._cadapt", name = "Mesh", frozen)]
struct PyMesh {
    file: MeshFile,
    /// The file it was read from, for metric and field files keyed by its node tags.
    path: Option<PathBuf>,
}

impl PyMesh {
    fn from_mesh(mut mesh: Mesh) -> Self {
        mesh.compact();
        let n = mesh.n_verts() as u64;
        PyMesh {
            file: MeshFile {
                mesh,
                node_tags: (1..=n).collect(),
                node_data: Vec::new(),
            },
            path: None,
        }
    }
    fn mesh(&self) -> &Mesh {
        &self.file.mesh
    }
}

/// `(rows, k)` integer indices into `n` vertices, checked.
fn indices<const K: usize>(
    a: &PyReadonlyArray2<'_, i64>,
    n: usize,
    what: &str,
) -> PyResult<Vec<[VertId; K]>> {
    let a = a.as_array();
    if a.ncols() != K {
        return Err(UsageError::new_err(format!(
            "{what} must have {K} columns, not {}",
            a.ncols()
        )));
    }
    let mut out = Vec::with_capacity(a.nrows());
    for (r, row) in a.rows().into_iter().enumerate() {
        let mut v = [VertId(0); K];
        for (k, x) in row.iter().enumerate() {
            if *x < 0 || *x as u64 >= n as u64 {
                return Err(MeshError::new_err(format!(
                    "{what} row {r} uses vertex {x}, but there are {n} (0-based)"
                )));
            }
            v[k] = VertId::from_idx(*x as usize);
        }
        if (0..K).any(|i| (0..i).any(|j| v[i] == v[j])) {
            return Err(MeshError::new_err(format!(
                "{what} row {r} repeats a vertex"
            )));
        }
        out.push(v);
    }
    Ok(out)
}

fn tags(a: Option<PyReadonlyArray1<'_, i64>>, n: usize, what: &str) -> PyResult<Vec<i32>> {
    match a {
        None => Ok(vec![0; n]),
        Some(a) => {
            let a = a.as_array();
            if a.len() != n {
                return Err(UsageError::new_err(format!(
                    "{what} has {} values for {n} cells",
                    a.len()
                )));
            }
            a.iter()
                .map(|x| {
                    i32::try_from(*x)
                        .map_err(|_| UsageError::new_err(format!("{what} value {x} is not 32-bit")))
                })
                .collect()
        }
    }
}

#[pymethods]
impl PyMesh {
    /// A mesh from arrays: `points` `(n, 3)`, `tets` `(m, 4)` 0-based, positively
    /// oriented. Optional triangles `(k, 3)` with their entity tags, region tags of the tets,
    /// and physical groups `[(dim, tag, name, entities)]`. With triangles it reads as the
    /// equivalent Medit file would (classification from the cells' tags); without, it is
    /// unclassified.
    #[new]
    #[pyo3(signature = (points, tets, *, regions=None, triangles=None, faces=None, groups=None))]
    fn new(
        points: PyReadonlyArray2<'_, f64>,
        tets: PyReadonlyArray2<'_, i64>,
        regions: Option<PyReadonlyArray1<'_, i64>>,
        triangles: Option<PyReadonlyArray2<'_, i64>>,
        faces: Option<PyReadonlyArray1<'_, i64>>,
        groups: Option<Vec<GroupSpec>>,
    ) -> PyResult<Self> {
        let p = points.as_array();
        if p.ncols() != 3 {
            return Err(UsageError::new_err(format!(
                "points must have 3 columns, not {}",
                p.ncols()
            )));
        }
        let mut mesh = Mesh::new();
        mesh.reserve(p.nrows(), 0);
        for (i, row) in p.rows().into_iter().enumerate() {
            let x = DVec3::new(row[0], row[1], row[2]);
            if let Some(fault) = io::coord_fault(x) {
                return Err(MeshError::new_err(format!("point {i} {fault}")));
            }
            mesh.add_vertex(x, None, NO_PARAMS);
        }
        let n = mesh.n_verts();
        let t = indices::<4>(&tets, n, "tets")?;
        let r = tags(regions, t.len(), "regions")?;
        for (v, r) in t.into_iter().zip(r) {
            mesh.add_tet(v, r);
        }
        let mut file = MeshFile {
            node_tags: (1..=n as u64).collect(),
            mesh,
            node_data: Vec::new(),
        };
        if let Some(tris) = triangles {
            let f = indices::<3>(&tris, n, "triangles")?;
            let ft = tags(faces, f.len(), "faces")?;
            for (v, e) in f.into_iter().zip(ft) {
                file.mesh.add_tri(v, e);
            }
            io::medit::complete_from_references(&mut file, &vec![0; n], &[]);
        }
        if let Some(groups) = groups {
            for (dim, ..) in &groups {
                if *dim > 3 {
                    return Err(UsageError::new_err(format!(
                        "a physical group of dimension {dim} (0..3)"
                    )));
                }
            }
            file.mesh.physical =
                PhysicalGroups::new(groups.into_iter().map(|(dim, tag, name, entities)| {
                    PhysicalGroup {
                        dim,
                        tag,
                        name,
                        entities,
                    }
                }));
        }
        Ok(PyMesh { file, path: None })
    }

    /// Read a mesh file: `.msh` (4.1, 2.2), `.mesh`, `.meshb`, `.vtu`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let file = py.detach(|| io::read_mesh(&path)).map_err(file_err)?;
        Ok(PyMesh {
            file,
            path: Some(path),
        })
    }

    /// Write the mesh, the format by extension (`.msh`, `.mesh`, `.meshb`, `.vtu`), all or
    /// nothing. `binary`, `msh_parametric`, `msh_all_elements` and `medit_refs` are the
    /// CLI's; `vtu_format` is raw, zlib or ascii.
    #[allow(clippy::too_many_arguments)] // Python keyword arguments, the CLI's options
    #[pyo3(signature = (path, *, binary=false, msh_parametric=false, msh_all_elements=false, medit_refs="auto", vtu_format="raw"))]
    fn save(
        &self,
        py: Python<'_>,
        path: PathBuf,
        binary: bool,
        msh_parametric: bool,
        msh_all_elements: bool,
        medit_refs: &str,
        vtu_format: &str,
    ) -> PyResult<()> {
        let refs = match medit_refs {
            "auto" => io::medit::Refs::Auto,
            "entity" => io::medit::Refs::Entity,
            "physical" => io::medit::Refs::Physical,
            r => {
                return Err(UsageError::new_err(format!(
                    "medit_refs `{r}` is not auto, entity or physical"
                )))
            }
        };
        let vtu: io::vtu::VtuEncoding = vtu_format.parse().map_err(UsageError::new_err)?;
        let opts = io::WriteOptions {
            msh: io::msh::MshOptions {
                encoding: if binary {
                    io::msh::Encoding::Binary
                } else {
                    io::msh::Encoding::Ascii
                },
                native_parametric: msh_parametric,
                all_elements: msh_all_elements,
            },
            medit_refs: refs,
        };
        let mesh = self.mesh();
        py.detach(|| {
            if io::extension(&path) == "vtu" {
                io::write_atomic(&path, |w| {
                    io::vtu::write_encoded_to(w, mesh, &Default::default(), &[], vtu)
                })
            } else {
                io::check_mesh_output(&path)?;
                io::write_atomic(&path, |w| io::write_mesh_with(w, &path, mesh, &opts, &[]))
            }
        })
        .map_err(file_err)
    }

    /// Vertex positions, `(n, 3)`, model units.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let m = self.mesh();
        let v: Vec<f64> = m.verts().flat_map(|v| m.coord(v).to_array()).collect();
        Array2::from_shape_vec((m.n_verts(), 3), v)
            .unwrap_or_else(|_| Array2::zeros((0, 3)))
            .into_pyarray(py)
    }

    /// Tets, `(m, 4)`, 0-based vertex indices, positively oriented.
    #[getter]
    fn tets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let m = self.mesh();
        let v: Vec<i64> = m
            .tets()
            .flat_map(|t| m.tet(t).map(|v| v.idx() as i64))
            .collect();
        Array2::from_shape_vec((m.n_tets(), 4), v)
            .unwrap_or_else(|_| Array2::zeros((0, 4)))
            .into_pyarray(py)
    }

    /// The region (model solid tag) of each tet, `(m,)`.
    #[getter]
    fn tet_regions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let m = self.mesh();
        Array1::from_iter(m.tets().map(|t| m.tet_region(t) as i64)).into_pyarray(py)
    }

    /// Boundary and interface triangles, `(k, 3)`, 0-based.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let m = self.mesh();
        let v: Vec<i64> = m
            .tris()
            .flat_map(|f| m.tri(f).map(|v| v.idx() as i64))
            .collect();
        Array2::from_shape_vec((m.n_tris(), 3), v)
            .unwrap_or_else(|_| Array2::zeros((0, 3)))
            .into_pyarray(py)
    }

    /// The model face of each triangle, `(k,)`.
    #[getter]
    fn triangle_faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let m = self.mesh();
        Array1::from_iter(m.tris().map(|f| m.tri_face(f) as i64)).into_pyarray(py)
    }

    /// Segments on model edges, `(s, 2)`, 0-based.
    #[getter]
    fn segments<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let m = self.mesh();
        let v: Vec<i64> = m
            .segs()
            .flat_map(|s| m.seg(s).map(|v| v.idx() as i64))
            .collect();
        Array2::from_shape_vec((m.n_segs(), 2), v)
            .unwrap_or_else(|_| Array2::zeros((0, 2)))
            .into_pyarray(py)
    }

    /// The model edge of each segment, `(s,)`.
    #[getter]
    fn segment_edges<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let m = self.mesh();
        Array1::from_iter(m.segs().map(|s| m.seg_edge(s) as i64)).into_pyarray(py)
    }

    /// Each vertex's model entity as `(dim, tag)`, `(n, 2)`; `(-1, -1)` where unclassified.
    #[getter]
    fn vertex_entities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let m = self.mesh();
        let v: Vec<i64> = m
            .verts()
            .flat_map(|v| match m.vert_class(v) {
                Some(e) => [e.dim as i64, e.tag as i64],
                None => [-1, -1],
            })
            .collect();
        Array2::from_shape_vec((m.n_verts(), 2), v)
            .unwrap_or_else(|_| Array2::zeros((0, 2)))
            .into_pyarray(py)
    }

    /// Each vertex's parameters on its entity, `(n, 2)`: `(t, nan)` on an edge, `(u, v)`
    /// on a face, NaN elsewhere.
    #[getter]
    fn vertex_params<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let m = self.mesh();
        let v: Vec<f64> = m.verts().flat_map(|v| m.vert_params(v)).collect();
        Array2::from_shape_vec((m.n_verts(), 2), v)
            .unwrap_or_else(|_| Array2::zeros((0, 2)))
            .into_pyarray(py)
    }

    /// Physical groups: `[(dim, tag, name, entities)]`, sorted by `(dim, tag)`.
    #[getter]
    fn physical_groups(&self) -> Vec<GroupSpec> {
        self.mesh()
            .physical
            .all()
            .iter()
            .map(|g| (g.dim, g.tag, g.name.clone(), g.entities.clone()))
            .collect()
    }

    /// The lowest physical group of each cell of dimension `dim` (3 tets, 2 triangles, 1
    /// segments) through its entity, 0 where none.
    fn cell_physical<'py>(&self, py: Python<'py>, dim: u8) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let m = self.mesh();
        let g = &m.physical;
        let first = |e: GeomEntity| g.first_tag_of(e).unwrap_or(0) as i64;
        let v: Vec<i64> = match dim {
            3 => m
                .tets()
                .map(|t| first(GeomEntity::region(m.tet_region(t))))
                .collect(),
            2 => m
                .tris()
                .map(|f| first(GeomEntity::face(m.tri_face(f))))
                .collect(),
            1 => m
                .segs()
                .map(|s| first(GeomEntity::edge(m.seg_edge(s))))
                .collect(),
            d => {
                return Err(UsageError::new_err(format!(
                    "cell dimension {d} is not 1..3"
                )))
            }
        };
        Ok(Array1::from(v).into_pyarray(py))
    }

    /// Whether the mesh carries classification (triangles or a model topology).
    #[getter]
    fn is_classified(&self) -> bool {
        self.mesh().is_classified()
    }

    /// Number of vertices.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.mesh().n_verts()
    }

    /// Number of tets.
    #[getter]
    fn n_tets(&self) -> usize {
        self.mesh().n_tets()
    }

    fn __repr__(&self) -> String {
        let m = self.mesh();
        format!(
            "Mesh({} vertices, {} tets, {} triangles, {} segments, {} physical groups)",
            m.n_verts(),
            m.n_tets(),
            m.n_tris(),
            m.n_segs(),
            m.physical.all().len()
        )
    }
}

// ---------------------------------------------------------------- Report

/// What `adapt` did: the CLI's `--report` JSON.
#[pyclass(module = "cadapt._cadapt", name = "Report", frozen)]
struct PyReport {
    json: String,
    converged: bool,
    snap_failures: usize,
    stop: String,
}

#[pymethods]
impl PyReport {
    /// The report as JSON text (the CLI's `--report`).
    #[getter]
    fn json(&self) -> &str {
        &self.json
    }
    /// Whether L'max ≤ L_up at the end.
    #[getter]
    fn converged(&self) -> bool {
        self.converged
    }
    /// Boundary vertices left off the CAD (target 0).
    #[getter]
    fn snap_failures(&self) -> usize {
        self.snap_failures
    }
    /// Why the loop ended: converged, stalled, stuck, iteration_cap, no_progress or
    /// not_run (optimize_only).
    #[getter]
    fn stop(&self) -> &str {
        &self.stop
    }
    fn __repr__(&self) -> String {
        format!(
            "Report(converged={}, stop={:?}, snap_failures={})",
            self.converged, self.stop, self.snap_failures
        )
    }
}

// ---------------------------------------------------------------- a metric from Python

/// A metric given by a Python callable on `(m, 3)` points returning `(m,)` sizes or `(m,
/// 6)` tensors (the Python side normalizes other forms), evaluated exactly at every new
/// vertex as the analytic presets are: once over the whole mesh in batches, then at each new
/// vertex on its own (one point per call, so the value at a point never depends on which
/// other points share its call, and the result does not depend on the thread count). A
/// failure (an exception, a bad array, Ctrl-C) is kept, later calls give the parents'
/// interpolation, and `stop` asks the driver to end at its next iteration.
struct PyCallableSource {
    func: Py<PyAny>,
    name: String,
    failure: Mutex<Option<PyErr>>,
    stop: Arc<AtomicBool>,
}

/// Points per call when the whole mesh is evaluated.
const BATCH: usize = 1 << 16;

impl PyCallableSource {
    fn fail(&self, e: PyErr) {
        let mut f = self.failure.lock().unwrap_or_else(|p| p.into_inner());
        if f.is_none() {
            *f = Some(e);
        }
        self.stop.store(true, Ordering::SeqCst);
    }

    /// The metrics of the callable at `points`.
    fn eval(&self, py: Python<'_>, points: &[DVec3]) -> PyResult<Vec<Metric>> {
        let flat: Vec<f64> = points.iter().flat_map(|x| x.to_array()).collect();
        let arr = Array2::from_shape_vec((points.len(), 3), flat)
            .map_err(|e| MetricError::new_err(e.to_string()))?
            .into_pyarray(py);
        let out = self.func.call1(py, (arr,))?;
        let out: PyReadonlyArrayDyn<'_, f64> = out.extract(py).map_err(|_| {
            MetricError::new_err(format!(
                "metric callable {}: its result is not an array of floats",
                self.name
            ))
        })?;
        let a = out.as_array();
        let m = points.len();
        let bad =
            |why: String| MetricError::new_err(format!("metric callable {}: {why}", self.name));
        let mut metrics = Vec::with_capacity(m);
        match a.shape() {
            [n] if *n == m => {
                for (i, h) in a.iter().enumerate() {
                    let x = Metric::isotropic(*h)
                        .map_err(|e| bad(format!("point {i} {:?}: size {h}: {e}", points[i])))?;
                    metrics.push(x);
                }
            }
            [n, 6] if *n == m => {
                let s = a.as_standard_layout();
                let v = s.as_slice().unwrap_or(&[]);
                for (i, c) in v.chunks_exact(6).enumerate() {
                    let x = Metric::from_components([c[0], c[1], c[2], c[3], c[4], c[5]])
                        .map_err(|e| bad(format!("point {i} {:?}: {e}", points[i])))?;
                    metrics.push(x);
                }
            }
            s => {
                return Err(bad(format!(
                    "for {m} points it returned shape {s:?}; expected ({m},) sizes or ({m}, 6) \
                     tensors"
                )))
            }
        }
        for (i, x) in metrics.iter().enumerate() {
            let h = x.eigen().sizes();
            let (lo, hi) = (h[2].min(h[0]), h[0].max(h[2]));
            if !(lo >= SIZE_RANGE.0 && hi <= SIZE_RANGE.1) {
                return Err(bad(format!(
                    "point {i} {:?}: desired sizes {lo:e} to {hi:e} outside {:e}..{:e}",
                    points[i], SIZE_RANGE.0, SIZE_RANGE.1
                )));
            }
        }
        Ok(metrics)
    }

    fn take_failure(&self) -> Option<PyErr> {
        self.failure
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
    }
}

impl MetricSource for PyCallableSource {
    fn describe(&self) -> String {
        format!("python:{}", self.name)
    }
    fn vertex_metrics(&self, mesh: &Mesh) -> Result<Vec<Metric>, SourceError> {
        let live: Vec<VertId> = mesh.verts().collect();
        let mut out = vec![Metric::IDENTITY; mesh.vert_capacity()];
        let result = Python::attach(|py| -> PyResult<()> {
            for chunk in live.chunks(BATCH) {
                let pts: Vec<DVec3> = chunk.iter().map(|v| mesh.coord(*v)).collect();
                let ms = self.eval(py, &pts)?;
                for (v, m) in chunk.iter().zip(ms) {
                    out[v.idx()] = m;
                }
            }
            Ok(())
        });
        match result {
            Ok(()) => Ok(out),
            Err(e) => {
                let why = e.to_string();
                self.fail(e);
                Err(SourceError::BadSpec {
                    spec: self.describe(),
                    why,
                })
            }
        }
    }
    fn new_vertex(&self, x: DVec3, parents: &[(Metric, f64)]) -> Metric {
        let fallback = || Metric::interpolate(parents);
        if self.stop.load(Ordering::SeqCst) {
            return fallback();
        }
        match Python::attach(|py| self.eval(py, &[x])) {
            Ok(m) => m.first().copied().unwrap_or_else(fallback),
            Err(e) => {
                self.fail(e);
                fallback()
            }
        }
    }
    fn is_analytic(&self) -> bool {
        true
    }
}

// ---------------------------------------------------------------- commands

/// The options of `adapt`, by the CLI's names.
#[derive(Default)]
struct AdaptArgs {
    l_up: Option<f64>,
    l_low: Option<f64>,
    alpha: Option<f64>,
    max_iterations: Option<usize>,
    final_rounds: Option<usize>,
    optimize_passes: Option<usize>,
    optimize_target: Option<f64>,
    optimize_only: Option<bool>,
    chords_first: Option<bool>,
    hmin: Option<f64>,
    hmax: Option<f64>,
    hgrad: Option<f64>,
    /// `--hausd` as given: a number of model units, `"auto"` or `"none"`; None: `auto` for a
    /// SPEC or an array metric (the CLI's default), none for a callable.
    hausd: Option<String>,
    required: Option<String>,
    threads: Option<usize>,
    tol: Option<f64>,
    max_tets: Option<u64>,
}

/// Option names `adapt` accepts.
const ADAPT_OPTIONS: &[&str] = &[
    "l_up",
    "l_low",
    "alpha",
    "max_iterations",
    "final_rounds",
    "optimize_passes",
    "optimize_target",
    "optimize_only",
    "chords_first",
    "hmin",
    "hmax",
    "hgrad",
    "hausd",
    "required",
    "threads",
    "tol",
    "max_tets",
];

fn adapt_args(options: Option<&Bound<'_, PyDict>>) -> PyResult<AdaptArgs> {
    let mut a = AdaptArgs::default();
    let Some(d) = options else { return Ok(a) };
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let bad = |e: PyErr| UsageError::new_err(format!("option {k}: {e}"));
        match k.as_str() {
            "l_up" => a.l_up = v.extract().map_err(bad)?,
            "l_low" => a.l_low = v.extract().map_err(bad)?,
            "alpha" => a.alpha = v.extract().map_err(bad)?,
            "max_iterations" => a.max_iterations = v.extract().map_err(bad)?,
            "final_rounds" => a.final_rounds = v.extract().map_err(bad)?,
            "optimize_passes" => a.optimize_passes = v.extract().map_err(bad)?,
            "optimize_target" => a.optimize_target = v.extract().map_err(bad)?,
            "optimize_only" => a.optimize_only = v.extract().map_err(bad)?,
            "chords_first" => a.chords_first = v.extract().map_err(bad)?,
            "hmin" => a.hmin = v.extract().map_err(bad)?,
            "hmax" => a.hmax = v.extract().map_err(bad)?,
            "hgrad" => a.hgrad = v.extract().map_err(bad)?,
            "hausd" => {
                // A number of model units, or "auto" / "none" as on the command line.
                a.hausd = Some(match v.extract::<f64>() {
                    Ok(d) => d.to_string(),
                    Err(_) => v.extract::<String>().map_err(bad)?,
                })
            }
            "required" => {
                // A comma-separated string, as on the command line, or a list of names.
                a.required = Some(match v.extract::<String>() {
                    Ok(s) => s,
                    Err(_) => v.extract::<Vec<String>>().map_err(bad)?.join(","),
                })
            }
            "threads" => a.threads = v.extract().map_err(bad)?,
            "tol" => a.tol = v.extract().map_err(bad)?,
            "max_tets" => a.max_tets = v.extract().map_err(bad)?,
            _ => {
                return Err(UsageError::new_err(format!(
                    "unknown option `{k}` (adapt takes {})",
                    ADAPT_OPTIONS.join(", ")
                )))
            }
        }
    }
    Ok(a)
}

/// The CLI's `--tol` checks.
fn check_tol(tol: Option<f64>, model: &dyn GeometricModel) -> PyResult<()> {
    if let Some(t) = tol {
        if !(t.is_finite() && t > 0.0) {
            return Err(UsageError::new_err(format!(
                "tol {t} must be a positive number"
            )));
        }
        let size = model_size(model).map_err(model_err)?;
        if t > MAX_RELATIVE_TOL * size {
            return Err(UsageError::new_err(format!(
                "tol {t} is not small against the model (size {size:.3e}): at most \
                 {MAX_RELATIVE_TOL:e} of it"
            )));
        }
    }
    Ok(())
}

/// Refuse broken tets and classify from scratch, as the CLI's `adapt` and `classify` do.
fn classify_checked(
    mesh: &mut Mesh,
    model: &dyn GeometricModel,
    tol: Option<f64>,
) -> PyResult<cadapt::classify::ClassifyReport> {
    let v = mesh.check_cells();
    if let Some(first) = v.first() {
        let more = if v.len() > 1 {
            format!(" (and {} more)", v.len() - 1)
        } else {
            String::new()
        };
        return Err(MeshError::new_err(format!("invalid mesh: {first}{more}")));
    }
    run_classify(mesh, model, &ClassifyOptions { tolerance: tol })
        .map_err(|e| MeshError::new_err(format!("classifying the mesh onto the model: {e}")))
}

/// Classify `mesh` onto `model` from scratch; returns the classified mesh and the
/// classification report as JSON.
#[pyfunction]
#[pyo3(signature = (model, mesh, tol=None))]
fn classify(
    py: Python<'_>,
    model: &PyModel,
    mesh: &PyMesh,
    tol: Option<f64>,
) -> PyResult<(PyMesh, String)> {
    check_tol(tol, model.model.as_ref())?;
    let mut m = mesh.file.mesh.clone();
    let report = py.detach(|| classify_checked(&mut m, model.model.as_ref(), tol))?;
    let json = serde_json::to_string(&report).map_err(|e| Error::new_err(e.to_string()))?;
    Ok((PyMesh::from_mesh(m), json))
}

/// The CLI's `check`: an unclassified mesh is classified first; returns the violations and
/// the report's figures as JSON.
#[pyfunction]
#[pyo3(signature = (model, mesh, tol=None))]
fn check(
    py: Python<'_>,
    model: &PyModel,
    mesh: &PyMesh,
    tol: Option<f64>,
) -> PyResult<(Vec<String>, String)> {
    check_tol(tol, model.model.as_ref())?;
    let mut m = mesh.file.mesh.clone();
    let model = model.model.as_ref();
    let r = py.detach(|| -> PyResult<_> {
        let classified = if m.is_classified() {
            None
        } else {
            Some(classify_checked(&mut m, model, tol)?)
        };
        let t = match (tol, &classified) {
            (Some(t), _) => t,
            (None, Some(r)) => r.tolerance,
            (None, None) => cadapt::classify::default_tolerance(model).map_err(model_err)?,
        };
        check_against_model(&mut m, model, t).map_err(model_err)
    })?;
    let json = serde_json::to_string(&r).map_err(|e| Error::new_err(e.to_string()))?;
    Ok((r.violations.clone(), json))
}

/// A metric source from what the Python side normalized: `("spec", str)`, `("sizes",
/// (n,))`, `("tensors", (n, 6))` or `("callable", f)`.
fn metric_source<'m>(
    kind: &str,
    value: &Bound<'_, PyAny>,
    mesh: &PyMesh,
    model: Option<&'m dyn GeometricModel>,
    stop: &Arc<AtomicBool>,
) -> PyResult<Source<'m>> {
    let n = mesh.mesh().n_verts();
    match kind {
        "spec" => {
            let spec: String = value.extract()?;
            let here = mesh.path.clone().unwrap_or_default();
            load_metric_with_model(&spec, &here, &mesh.file, model)
                .map(Source::Boxed)
                .map_err(|e| match e {
                    cadapt::metric::LoadError::Io(e) => file_err(e),
                    cadapt::metric::LoadError::Source(e) => metric_err(e),
                })
        }
        "sizes" => {
            let a: PyReadonlyArray1<'_, f64> = value.extract()?;
            let a = a.as_array();
            if a.len() != n {
                return Err(MetricError::new_err(format!(
                    "metric array: {} sizes for a mesh of {n} vertices",
                    a.len()
                )));
            }
            let v: Vec<f64> = a.iter().copied().collect();
            Ok(Source::Boxed(Box::new(
                VertexField::from_sizes("metric array", &v).map_err(metric_err)?,
            )))
        }
        "tensors" => {
            let a: PyReadonlyArray2<'_, f64> = value.extract()?;
            let a = a.as_array();
            if a.nrows() != n || a.ncols() != 6 {
                return Err(MetricError::new_err(format!(
                    "metric array: shape ({}, {}) for a mesh of {n} vertices; expected ({n}, 6)",
                    a.nrows(),
                    a.ncols()
                )));
            }
            let v: Vec<[f64; 6]> = a
                .rows()
                .into_iter()
                .map(|r| [r[0], r[1], r[2], r[3], r[4], r[5]])
                .collect();
            Ok(Source::Boxed(Box::new(
                VertexField::new("metric array", v).map_err(metric_err)?,
            )))
        }
        "callable" => {
            let name = value
                .getattr("__name__")
                .and_then(|n| n.extract::<String>())
                .unwrap_or_else(|_| "callable".into());
            Ok(Source::Callable(PyCallableSource {
                func: value.clone().unbind(),
                name,
                failure: Mutex::new(None),
                stop: stop.clone(),
            }))
        }
        k => Err(UsageError::new_err(format!("metric kind `{k}`"))),
    }
}

/// A metric source as built from the Python argument: a callable is kept typed, so that
/// its failure can be read after the run.
enum Source<'m> {
    Boxed(Box<dyn MetricSource + 'm>),
    Callable(PyCallableSource),
}

impl Source<'_> {
    fn as_dyn(&self) -> &dyn MetricSource {
        match self {
            Source::Boxed(b) => b.as_ref(),
            Source::Callable(c) => c,
        }
    }
    fn failure(&self) -> Option<PyErr> {
        match self {
            Source::Callable(c) => c.take_failure(),
            Source::Boxed(_) => None,
        }
    }
}

/// `adapt` (see `cadapt.adapt`).
#[pyfunction]
#[pyo3(signature = (model, mesh, kind, metric, options=None, plots=None))]
fn adapt(
    py: Python<'_>,
    model: &PyModel,
    mesh: &PyMesh,
    kind: &str,
    metric: &Bound<'_, PyAny>,
    options: Option<&Bound<'_, PyDict>>,
    plots: Option<PathBuf>,
) -> PyResult<(PyMesh, PyReport)> {
    let a = adapt_args(options)?;
    let mut opts =
        Options::new(a.l_up, a.l_low, a.alpha).map_err(|e| UsageError::new_err(e.to_string()))?;
    if let Some(n) = a.max_iterations {
        if n == 0 {
            return Err(UsageError::new_err("max_iterations must be at least 1"));
        }
        opts.max_iterations = n;
    }
    if let Some(n) = a.final_rounds {
        opts.final_rounds = n;
    }
    if let Some(n) = a.optimize_passes {
        opts.optimize_passes = n;
    }
    if let Some(q) = a.optimize_target {
        if !(q > 0.0 && q <= 1.0) {
            return Err(UsageError::new_err(format!(
                "optimize_target {q} must be in (0, 1]"
            )));
        }
        opts.optimize_target = q;
    }
    opts.optimize_only = a.optimize_only.unwrap_or(false);
    opts.chords_first = a.chords_first.unwrap_or(false);
    cadapt::metric::check_size_bounds(a.hmin, a.hmax, "").map_err(UsageError::new_err)?;
    if let Some(b) = a.hgrad {
        cadapt::metric::check_gradation(b, "").map_err(UsageError::new_err)?;
    }
    let hausd = a
        .hausd
        .as_deref()
        .map(|s| cadapt::metric::ChordalBound::parse(s, "").map_err(UsageError::new_err))
        .transpose()?;
    let max_tets = match a.max_tets {
        Some(0) => return Err(UsageError::new_err("max_tets must be at least 1")),
        Some(n) => n,
        None => default_max_tets(),
    };
    let pool = match a.threads {
        Some(0) => return Err(UsageError::new_err("threads must be at least 1")),
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| Error::new_err(e.to_string()))?,
        ),
        None => None,
    };
    if let Some(dir) = &plots {
        // Checked before adapting.
        cadapt::stats::plots::plot_paths(dir).map_err(FileError::new_err)?;
    }
    let geom = model.model.as_ref();
    check_tol(a.tol, geom)?;
    let mut m = mesh.file.mesh.clone();
    py.detach(|| classify_checked(&mut m, geom, a.tol))?;
    let stop = Arc::new(AtomicBool::new(false));
    let classified = PyMesh {
        file: MeshFile {
            mesh: m,
            node_tags: mesh.file.node_tags.clone(),
            node_data: mesh.file.node_data.clone(),
        },
        path: mesh.path.clone(),
    };
    let mut holder = metric_source(kind, metric, &classified, Some(geom), &stop)?;
    // Faces kept as they are take no chordal bound (their mesh cannot follow it).
    let kept = match &a.required {
        Some(list) => cadapt::required::parse_required(list, geom, &classified.file.mesh.physical)
            .map_err(UsageError::new_err)?,
        None => Vec::new(),
    };
    // The chordal bound first, so that hmin and hmax bound it too.
    // The driver holds the boundary to the same bound (a callable keeps none).
    opts.chordal = match (&holder, hausd) {
        (Source::Boxed(_), bound) => bound.unwrap_or(cadapt::metric::ChordalBound::DEFAULT),
        _ => cadapt::metric::ChordalBound::Off,
    };
    holder = match (holder, hausd) {
        (Source::Boxed(b), bound) => Source::Boxed(
            cadapt::metric::Chordal::wrap(
                b,
                geom,
                bound.unwrap_or(cadapt::metric::ChordalBound::DEFAULT),
                opts.l_up,
                &kept,
            )
            .map_err(metric_err)?
            .0,
        ),
        (Source::Callable(_), Some(b)) if b != cadapt::metric::ChordalBound::Off => {
            return Err(UsageError::new_err(
                "hausd bounds a SPEC or an array metric; a callable bounds its own sizes",
            ))
        }
        (c, _) => c,
    };
    if a.hmin.is_some() || a.hmax.is_some() {
        holder = match holder {
            Source::Boxed(b) => Source::Boxed(Box::new(
                cadapt::metric::Bounded::new(b, a.hmin, a.hmax).map_err(metric_err)?,
            )),
            Source::Callable(_) => {
                return Err(UsageError::new_err(
                    "hmin and hmax bound a SPEC or an array metric; a callable bounds its own \
                     sizes",
                ))
            }
        };
    }
    if let Some(beta) = a.hgrad {
        let graded = VertexField::graded(holder.as_dyn(), &classified.file.mesh, beta);
        let graded = match graded {
            Ok((g, _)) => g,
            Err(e) => {
                return Err(match holder.failure() {
                    Some(cause) => {
                        let err = MetricError::new_err(format!("metric: {e}"));
                        err.set_cause(py, Some(cause));
                        err
                    }
                    None => metric_err(e),
                })
            }
        };
        holder = Source::Boxed(Box::new(graded));
    }
    let source = holder.as_dyn();
    let mut m = classified.file.mesh;
    if let Some(list) = &a.required {
        let required = cadapt::required::parse_required(list, geom, &m.physical)
            .map_err(UsageError::new_err)?;
        m.set_required(&required);
    }
    let mut field = match MeshMetric::new(source, &m) {
        Ok(f) => f,
        Err(e) => {
            return Err(match holder.failure() {
                Some(cause) => {
                    let err = MetricError::new_err(format!("metric {}: {e}", source.describe()));
                    err.set_cause(py, Some(cause));
                    err
                }
                None => metric_err(e),
            })
        }
    };
    check_vertex_metrics(&source.describe(), &m, field.all()).map_err(metric_err)?;
    let estimate = estimated_tets(&m, field.all(), opts.l_low, opts.l_up).max(m.n_tets() as f64);
    if estimate.is_nan() || estimate > max_tets as f64 {
        return Err(AdaptError::new_err(format!(
            "metric {}: the adapted mesh would have about {estimate:.2e} tets (its volume in \
             metric space over that of a unit tet), more than max_tets {max_tets}; coarsen \
             the metric or raise max_tets",
            source.describe()
        )));
    }
    let interrupt: Mutex<Option<PyErr>> = Mutex::new(None);
    let result = py.detach(|| {
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let mut run = || {
                    run_adapt(&mut m, geom, &mut field, &opts, |_| {
                        if stop.load(Ordering::SeqCst) {
                            ControlFlow::Break(())
                        } else {
                            ControlFlow::Continue(())
                        }
                    })
                };
                match &pool {
                    Some(p) => p.install(run),
                    None => run(),
                }
            });
            // Signals are delivered to the main thread, which waits here: a Ctrl-C makes
            // the driver stop at its next iteration.
            while !worker.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(50));
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    *interrupt.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                    stop.store(true, Ordering::SeqCst);
                }
            }
            worker.join()
        })
    });
    if let Some(e) = interrupt.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    if let Some(cause) = holder.failure() {
        let err = MetricError::new_err(format!(
            "metric {} failed during the adaptation; nothing was returned",
            source.describe()
        ));
        err.set_cause(py, Some(cause));
        return Err(err);
    }
    let report = match result {
        Err(_) => return Err(Error::new_err("internal error: the adaptation panicked")),
        Ok(Err(e @ DriverError::Geom(_))) => return Err(model_err(e)),
        Ok(Err(e)) => return Err(AdaptError::new_err(e.to_string())),
        Ok(Ok(r)) => r,
    };
    if let Some(dir) = plots {
        use cadapt::stats::plots as p;
        let s = match &report.output {
            Some(s) => s.clone(),
            None => cadapt::stats::mesh_stats(&m, field.all(), opts.l_low, opts.l_up),
        };
        let seed = p::seed_figures_for(&report.metric);
        let title = format!("adapted — metric {}", report.metric);
        let mut outputs = io::Outputs::new();
        let (lp, qp) = p::plot_paths(&dir).map_err(FileError::new_err)?;
        let l = outputs.add(&lp).map_err(file_err)?;
        let q = outputs.add(&qp).map_err(file_err)?;
        let (ls, qs) = (
            p::length_svg(&s, seed.as_ref(), &title),
            p::quality_svg(&s, seed.as_ref(), &title),
        );
        outputs
            .write(l, |w| w.write_all(ls.as_bytes()))
            .map_err(file_err)?;
        outputs
            .write(q, |w| w.write_all(qs.as_bytes()))
            .map_err(file_err)?;
        outputs.commit().map_err(file_err)?;
    }
    let json = serde_json::to_string(&report).map_err(|e| Error::new_err(e.to_string()))?;
    let stop_name = serde_json::to_value(report.stop)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default();
    drop(field);
    Ok((
        PyMesh::from_mesh(m),
        PyReport {
            json,
            converged: report.converged,
            snap_failures: report.snap_failures,
            stop: stop_name,
        },
    ))
}

/// The CLI's `stats`: the Fig. 32 figures of `mesh` under the metric, as JSON.
#[pyfunction]
#[pyo3(signature = (mesh, kind, metric, model=None, l_low=None, l_up=None, plots=None))]
#[allow(clippy::too_many_arguments)] // Python keyword arguments, the CLI's options
fn stats(
    py: Python<'_>,
    mesh: &PyMesh,
    kind: &str,
    metric: &Bound<'_, PyAny>,
    model: Option<&PyModel>,
    l_low: Option<f64>,
    l_up: Option<f64>,
    plots: Option<PathBuf>,
) -> PyResult<String> {
    let (lo, up) = match (l_low, l_up) {
        (None, None) => (0.5f64.sqrt(), 2f64.sqrt()),
        (Some(lo), None) => (lo, 2.0 * lo),
        (None, Some(up)) => (0.5 * up, up),
        (Some(lo), Some(up)) => (lo, up),
    };
    if !(lo.is_finite() && up.is_finite() && lo > 0.0 && lo < up) {
        return Err(UsageError::new_err(format!(
            "the length band [{lo}, {up}] must satisfy 0 < l_low < l_up"
        )));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let geom = model.map(|m| m.model.as_ref());
    let holder = metric_source(kind, metric, mesh, geom, &stop)?;
    let source = holder.as_dyn();
    let metrics = match source.vertex_metrics(mesh.mesh()) {
        Ok(m) => m,
        Err(e) => {
            return Err(match holder.failure() {
                Some(cause) => {
                    let err = MetricError::new_err(e.to_string());
                    err.set_cause(py, Some(cause));
                    err
                }
                None => metric_err(e),
            })
        }
    };
    check_vertex_metrics(&source.describe(), mesh.mesh(), &metrics).map_err(metric_err)?;
    let s = py.detach(|| cadapt::stats::mesh_stats(mesh.mesh(), &metrics, lo, up));
    if let Some(dir) = plots {
        use cadapt::stats::plots as p;
        let seed = p::seed_figures_for(&source.describe());
        let title = format!("metric {}", source.describe());
        let mut outputs = io::Outputs::new();
        let (lp, qp) = p::plot_paths(&dir).map_err(FileError::new_err)?;
        let l = outputs.add(&lp).map_err(file_err)?;
        let q = outputs.add(&qp).map_err(file_err)?;
        let (ls, qs) = (
            p::length_svg(&s, seed.as_ref(), &title),
            p::quality_svg(&s, seed.as_ref(), &title),
        );
        outputs
            .write(l, |w| w.write_all(ls.as_bytes()))
            .map_err(file_err)?;
        outputs
            .write(q, |w| w.write_all(qs.as_bytes()))
            .map_err(file_err)?;
        outputs.commit().map_err(file_err)?;
    }
    serde_json::to_string(&s).map_err(|e| Error::new_err(e.to_string()))
}

/// The CLI's `metric`: a metric from vertex fields (`[(name, components, values)]`, values
/// vertex after vertex); returns `(n, 6)` tensors in MMG order.
#[pyfunction]
#[pyo3(signature = (mesh, fields, target_tets=None, error=None, norm=2.0, hmin=None, hmax=None, aniso_max=1000.0, gradation=Some(1.5)))]
#[allow(clippy::too_many_arguments)] // Python keyword arguments, the CLI's options
fn metric_from_fields<'py>(
    py: Python<'py>,
    mesh: &PyMesh,
    fields: Vec<(String, usize, Vec<f64>)>,
    target_tets: Option<f64>,
    error: Option<f64>,
    norm: f64,
    hmin: Option<f64>,
    hmax: Option<f64>,
    aniso_max: f64,
    gradation: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    use cadapt::solution::error_metric::{ErrorMetricOptions, Target};
    let m = mesh.mesh();
    let target = match (target_tets, error) {
        (Some(_), Some(_)) => {
            return Err(UsageError::new_err("give target_tets or error, not both"))
        }
        (Some(n), None) => Target::Tets(n),
        (None, Some(e)) => Target::Error(e),
        (None, None) => return Err(UsageError::new_err("give target_tets=N or error=E")),
    };
    if let Some(b) = gradation {
        if !(b.is_finite() && b > 1.0) {
            return Err(UsageError::new_err(format!(
                "gradation {b} must be a number above 1 (None: no gradation)"
            )));
        }
    }
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for v in m.verts() {
        lo = lo.min(m.coord(v));
        hi = hi.max(m.coord(v));
    }
    let diag = (hi - lo).length();
    let o = ErrorMetricOptions {
        norm,
        target,
        h_min: hmin.unwrap_or(1e-6 * diag),
        h_max: hmax.unwrap_or(diag),
        aniso_max,
        l_low: 0.5f64.sqrt(),
        l_up: 2f64.sqrt(),
    };
    o.validate()
        .map_err(|e| UsageError::new_err(e.to_string()))?;
    let mut fs = Vec::new();
    for (name, k, values) in fields {
        fs.push(
            cadapt::solution::Field::new("the fields argument", name, k, values, m)
                .map_err(|e| UsageError::new_err(e.to_string()))?,
        );
    }
    let (metrics, _) = py
        .detach(|| cadapt::solution::pipeline::metric_from_fields(m, &fs, &o, gradation))
        .map_err(metric_err)?;
    check_vertex_metrics("metric_from_fields", m, &metrics).map_err(metric_err)?;
    let v: Vec<f64> = m.verts().flat_map(|v| metrics[v.idx()].0).collect();
    Ok(Array2::from_shape_vec((m.n_verts(), 6), v)
        .unwrap_or_else(|_| Array2::zeros((0, 6)))
        .into_pyarray(py))
}

/// The package's native module.
#[pymodule]
fn _cadapt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyModel>()?;
    m.add_class::<PyMesh>()?;
    m.add_class::<PyReport>()?;
    m.add_function(wrap_pyfunction!(classify, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(adapt, m)?)?;
    m.add_function(wrap_pyfunction!(stats, m)?)?;
    m.add_function(wrap_pyfunction!(metric_from_fields, m)?)?;
    m.add("Error", py.get_type::<Error>())?;
    m.add("UsageError", py.get_type::<UsageError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("MetricError", py.get_type::<MetricError>())?;
    m.add("MeshError", py.get_type::<MeshError>())?;
    m.add("AdaptError", py.get_type::<AdaptError>())?;
    Ok(())
}
