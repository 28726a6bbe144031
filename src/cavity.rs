//! The one mechanism every modification goes through (DESIGN section 4): a set of tets to
//! remove, new tets over the same cavity boundary, new vertices, and the boundary cells that
//! change. A cavity is *evaluated* without touching the mesh, then *applied*; metric transfer
//! to new vertices happens at apply and nowhere else.

use crate::mesh::{GeomEntity, Mesh, Params, SegId, TetId, TriId, VertId};
use crate::metric::{MeshMetric, Metric};
use glam::DVec3;

/// A vertex of a new cell: an existing one, or the `i`-th new vertex of the cavity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum V {
    /// An existing vertex.
    Old(VertId),
    /// Index into [`Cavity::new_verts`].
    New(usize),
}

/// A vertex the cavity creates.
#[derive(Clone, Debug, PartialEq)]
pub struct NewVertex {
    /// Physical position.
    pub pos: DVec3,
    /// Model entity it is classified on.
    pub class: GeomEntity,
    /// Parameters on that entity ([`crate::mesh::NO_PARAMS`] if not known yet).
    pub params: Params,
    /// Existing vertices it is made from, with weights, for metric transfer.
    pub parents: Vec<(VertId, f64)>,
}

/// A local modification, not yet applied.
#[derive(Clone, Debug, Default)]
pub struct Cavity {
    /// Tets removed.
    pub remove_tets: Vec<TetId>,
    /// Tets added, with their region tag; must fill exactly the removed tets' union.
    pub add_tets: Vec<([V; 4], i32)>,
    /// Vertices created.
    pub new_verts: Vec<NewVertex>,
    /// Triangles removed.
    pub remove_tris: Vec<TriId>,
    /// Triangles added, with their model face tag.
    pub add_tris: Vec<([V; 3], i32)>,
    /// Segments removed.
    pub remove_segs: Vec<SegId>,
    /// Segments added, with their model edge tag.
    pub add_segs: Vec<([V; 2], i32)>,
}

/// What a cavity would do, measured in metric space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// Smallest signed physical volume of a new tet, model units³ (≤ 0: inverted or flat).
    pub min_volume: f64,
    /// Worst η' of the new tets (signed).
    pub worst_quality: f64,
    /// Longest new edge in metric space.
    pub max_length: f64,
    /// Shortest new edge in metric space.
    pub min_length: f64,
    /// Whether every new cell's vertices lie in the closure of its entity (Fig. 14).
    pub classification_ok: bool,
}

impl Evaluation {
    /// Whether applying leaves no inverted or flat tet and a valid classification.
    pub fn is_valid(&self) -> bool {
        self.min_volume > 0.0 && self.classification_ok
    }
}

/// What an applied cavity created.
#[derive(Clone, Debug, Default)]
pub struct Applied {
    /// Ids of the new vertices, in [`Cavity::new_verts`] order.
    pub verts: Vec<VertId>,
    /// Ids of the new tets.
    pub tets: Vec<TetId>,
}

impl Cavity {
    fn pos(&self, mesh: &Mesh, v: V) -> DVec3 {
        match v {
            V::Old(x) => mesh.coord(x),
            V::New(i) => self.new_verts[i].pos,
        }
    }

    fn class(&self, mesh: &Mesh, v: V) -> Option<GeomEntity> {
        match v {
            V::Old(x) => mesh.vert_class(x),
            V::New(i) => Some(self.new_verts[i].class),
        }
    }

    /// Measure the cavity without changing the mesh.
    pub fn evaluate(&self, mesh: &Mesh, field: &MeshMetric) -> Evaluation {
        let new_metrics: Vec<Metric> = self
            .new_verts
            .iter()
            .map(|n| field.for_new_vertex(n.pos, &n.parents))
            .collect();
        let new_aspect: Vec<f64> = new_metrics.iter().map(Metric::aspect_ratio).collect();
        let metric = |v: V| -> Metric {
            match v {
                V::Old(x) => *field.at(x),
                V::New(i) => new_metrics[i],
            }
        };
        let aspect = |v: V| -> f64 {
            match v {
                V::Old(x) => field.aspect(x),
                V::New(i) => new_aspect[i],
            }
        };
        let mut e = Evaluation {
            min_volume: f64::INFINITY,
            worst_quality: f64::INFINITY,
            max_length: 0.0,
            min_length: f64::INFINITY,
            classification_ok: true,
        };
        let topo = &mesh.topology;
        let closure = |c: Option<GeomEntity>, cell: GeomEntity| match c {
            None => false,
            Some(c) if topo.is_empty() => c.dim < cell.dim || c == cell,
            Some(c) => topo.is_in_closure_of(c, cell),
        };
        let mut edges: Vec<(V, V)> = Vec::new();
        for (tv, region) in &self.add_tets {
            let p = tv.map(|v| self.pos(mesh, v));
            let m = tv.map(metric);
            let vol = crate::mesh::signed_volume(p);
            e.min_volume = e.min_volume.min(vol);
            let q = MeshMetric::quality_of(p, [&m[0], &m[1], &m[2], &m[3]], tv.map(aspect));
            e.worst_quality = e.worst_quality.min(q);
            for v in tv {
                if !closure(self.class(mesh, *v), GeomEntity::region(*region)) {
                    e.classification_ok = false;
                }
            }
            for [a, b] in crate::mesh::TET_EDGES {
                let (x, y) = (tv[a], tv[b]);
                if matches!(x, V::New(_)) || matches!(y, V::New(_)) {
                    edges.push((x, y));
                }
            }
        }
        for (fv, face) in &self.add_tris {
            for v in fv {
                if !closure(self.class(mesh, *v), GeomEntity::face(*face)) {
                    e.classification_ok = false;
                }
            }
        }
        for (sv, edge) in &self.add_segs {
            for v in sv {
                if !closure(self.class(mesh, *v), GeomEntity::edge(*edge)) {
                    e.classification_ok = false;
                }
            }
        }
        for (x, y) in edges {
            let l = crate::metric::edge_length(
                self.pos(mesh, x),
                self.pos(mesh, y),
                &metric(x),
                &metric(y),
            );
            e.max_length = e.max_length.max(l);
            e.min_length = e.min_length.min(l);
        }
        e
    }

    /// Apply the cavity: create the vertices (with their metric from the field's source),
    /// remove and add the cells. The caller has evaluated it.
    pub fn apply(self, mesh: &mut Mesh, field: &mut MeshMetric) -> Applied {
        let mut out = Applied::default();
        for n in &self.new_verts {
            let m = field.for_new_vertex(n.pos, &n.parents);
            let v = mesh.add_vertex(n.pos, Some(n.class), n.params);
            field.set(v, m);
            out.verts.push(v);
        }
        let id = |v: V| match v {
            V::Old(x) => x,
            V::New(i) => out.verts[i],
        };
        for t in &self.remove_tets {
            mesh.remove_tet(*t);
        }
        for f in &self.remove_tris {
            mesh.remove_tri(*f);
        }
        for s in &self.remove_segs {
            mesh.remove_seg(*s);
        }
        for (tv, r) in &self.add_tets {
            let t = mesh.add_tet(tv.map(id), *r);
            out.tets.push(t);
        }
        for (fv, face) in &self.add_tris {
            mesh.add_tri(fv.map(id), *face);
        }
        for (sv, edge) in &self.add_segs {
            mesh.add_seg(sv.map(id), *edge);
        }
        out
    }
}
