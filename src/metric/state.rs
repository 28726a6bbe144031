use super::{edge_length, Metric, MetricSource, SourceError};
use crate::mesh::{Mesh, VertId};
use crate::quality::eta;
use glam::DVec3;

/// The metric at every vertex of a mesh, with the source that gives new vertices theirs.
///
/// Invariant: `len() >= mesh.vert_capacity()` for the mesh it was built for, kept by
/// [`MeshMetric::set`] whenever a vertex is added (the cavity does it at apply, the one
/// place metrics are transferred). Aspect ratios are cached for Remark 3's choice.
pub struct MeshMetric<'s> {
    source: &'s dyn MetricSource,
    metrics: Vec<Metric>,
    aspect: Vec<f64>,
}

impl<'s> MeshMetric<'s> {
    /// Evaluate `source` at every vertex of `mesh`.
    pub fn new(source: &'s dyn MetricSource, mesh: &Mesh) -> Result<Self, SourceError> {
        let metrics = source.vertex_metrics(mesh)?;
        let aspect = crate::quality::aspect_ratios(&metrics);
        Ok(MeshMetric {
            source,
            metrics,
            aspect,
        })
    }
    /// The source.
    pub fn source(&self) -> &'s dyn MetricSource {
        self.source
    }
    /// Metric at vertex `v`.
    #[inline]
    pub fn at(&self, v: VertId) -> &Metric {
        &self.metrics[v.idx()]
    }
    /// All metrics, indexed by vertex id.
    pub fn all(&self) -> &[Metric] {
        &self.metrics
    }
    /// Number of slots.
    pub fn len(&self) -> usize {
        self.metrics.len()
    }
    /// Whether there are no slots.
    pub fn is_empty(&self) -> bool {
        self.metrics.is_empty()
    }
    /// The metric a vertex at physical `x` created from `parents` (vertex, weight) would get.
    pub fn for_new_vertex(&self, x: DVec3, parents: &[(VertId, f64)]) -> Metric {
        let p: Vec<(Metric, f64)> = parents
            .iter()
            .map(|(v, w)| (self.metrics[v.idx()], *w))
            .collect();
        self.source.new_vertex(x, &p)
    }
    /// Store the metric of vertex `v` (growing the arrays as needed).
    pub fn set(&mut self, v: VertId, m: Metric) {
        if v.idx() >= self.metrics.len() {
            self.metrics.resize(v.idx() + 1, Metric::IDENTITY);
            self.aspect.resize(v.idx() + 1, 1.0);
        }
        self.metrics[v.idx()] = m;
        self.aspect[v.idx()] = m.aspect_ratio();
    }
    /// Metric length (eq. 6) of edge `ab` of `mesh`.
    #[inline]
    pub fn length(&self, mesh: &Mesh, a: VertId, b: VertId) -> f64 {
        edge_length(mesh.coord(a), mesh.coord(b), self.at(a), self.at(b))
    }
    /// Cached aspect ratio of the metric at vertex `v`.
    #[inline]
    pub fn aspect(&self, v: VertId) -> f64 {
        self.aspect[v.idx()]
    }
    /// η' (eq. 10, signed) of a tet at positions `pos` whose vertex metrics are `metrics`
    /// with aspect ratios `aspect`, using the metric of the highest aspect ratio (Remark 3).
    pub fn quality_of(pos: [DVec3; 4], metrics: [&Metric; 4], aspect: [f64; 4]) -> f64 {
        eta(pos, metrics, aspect)
    }
    /// η' (signed) of the tet `verts` of `mesh`.
    pub fn quality(&self, mesh: &Mesh, verts: [VertId; 4]) -> f64 {
        eta(
            verts.map(|v| mesh.coord(v)),
            verts.map(|v| &self.metrics[v.idx()]),
            verts.map(|v| self.aspect[v.idx()]),
        )
    }
}
