use cadapt_geometry::{GeomEntity, GeometricModel};
use std::collections::HashMap;

/// One model entity as a mesh file records it (Gmsh `$Entities`).
#[derive(Clone, Debug, PartialEq)]
pub struct EntityRecord {
    /// The entity.
    pub entity: GeomEntity,
    /// Bounding box `[xmin, ymin, zmin, xmax, ymax, zmax]`, model units; for a vertex, its
    /// position twice.
    pub bbox: [f64; 6],
    /// Physical group tags the entity belongs to.
    pub physical: Vec<i32>,
    /// Tags of the bounding entities of dimension `dim - 1`, signed by orientation as Gmsh
    /// writes them (empty for a vertex).
    pub bounding: Vec<i32>,
    /// Lower-dimension entities embedded in this one without bounding it (a baffle face in
    /// a region, a curve inside a face). Gmsh's `$Entities` does not record them; the MSH
    /// reader infers them from the mesh and a CAD backend gives them exactly.
    pub embedded: Vec<GeomEntity>,
    /// A degenerate entity (a curve collapsed to a point, as at a sphere's pole), which
    /// carries no mesh entity.
    pub degenerate: bool,
}

impl EntityRecord {
    /// A record with no physical groups, embedded entities or degeneracy.
    pub fn new(entity: GeomEntity, bbox: [f64; 6], bounding: Vec<i32>) -> Self {
        EntityRecord {
            entity,
            bbox,
            physical: Vec::new(),
            bounding,
            embedded: Vec::new(),
            degenerate: false,
        }
    }
}

/// The model topology a mesh is classified on: the entities of each dimension and what
/// bounds them. An empty topology means an unclassified mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModelTopology {
    records: [Vec<EntityRecord>; 4],
    index: HashMap<GeomEntity, usize>,
}

impl ModelTopology {
    /// A topology from its records (any order; kept sorted by dimension then tag).
    pub fn from_records(records: impl IntoIterator<Item = EntityRecord>) -> Self {
        let mut t = ModelTopology::default();
        for r in records {
            t.records[r.entity.dim as usize].push(r);
        }
        for d in 0..4 {
            t.records[d].sort_by_key(|r| r.entity.tag);
            for (i, r) in t.records[d].iter().enumerate() {
                t.index.insert(r.entity, i);
            }
        }
        t
    }
    /// The topology of a geometric model: every entity with its box, its bounding entities
    /// (its boundary of one dimension less, embedded ones excluded), the entities embedded
    /// in it and whether it is degenerate.
    pub fn from_model(model: &dyn GeometricModel) -> Self {
        let mut records = Vec::new();
        for dim in 0..4u8 {
            for e in model.entities(dim) {
                let embedded = model.embedded(e);
                let bounding = if dim == 0 {
                    Vec::new()
                } else {
                    model
                        .adjacent(e, dim - 1)
                        .unwrap_or_default()
                        .iter()
                        .filter(|b| !embedded.contains(b))
                        .map(|b| b.tag)
                        .collect()
                };
                let mut r = EntityRecord::new(e, model.bbox(e).unwrap_or([f64::NAN; 6]), bounding);
                r.embedded = embedded;
                r.degenerate = model.is_degenerate(e);
                records.push(r);
            }
        }
        ModelTopology::from_records(records)
    }
    /// Whether no entity is recorded.
    pub fn is_empty(&self) -> bool {
        self.records.iter().all(Vec::is_empty)
    }
    /// Records of dimension `dim` in increasing tag order.
    pub fn of_dim(&self, dim: u8) -> &[EntityRecord] {
        &self.records[dim as usize]
    }
    /// All records, dimension by dimension.
    pub fn all(&self) -> impl Iterator<Item = &EntityRecord> {
        self.records.iter().flatten()
    }
    /// The record of `e`, if present.
    pub fn get(&self, e: GeomEntity) -> Option<&EntityRecord> {
        self.index
            .get(&e)
            .map(|&i| &self.records[e.dim as usize][i])
    }
    /// Mutable record of `e`, if present.
    pub fn get_mut(&mut self, e: GeomEntity) -> Option<&mut EntityRecord> {
        let i = *self.index.get(&e)?;
        Some(&mut self.records[e.dim as usize][i])
    }
    /// Whether `a` is `b` or lies in the closure of `b` by the recorded bounding and
    /// embedding relations. Unknown entities are in the closure of nothing but themselves.
    pub fn is_in_closure_of(&self, a: GeomEntity, b: GeomEntity) -> bool {
        if a == b {
            return true;
        }
        if a.dim >= b.dim {
            return false;
        }
        let Some(rb) = self.get(b) else { return false };
        rb.bounding
            .iter()
            .map(|&t| GeomEntity::new(b.dim - 1, t.abs()))
            .chain(rb.embedded.iter().copied())
            .any(|c| self.is_in_closure_of(a, c))
    }
    /// Whether some entity of dimension `dim + 1` lists `e` among its bounding entities.
    pub fn bounds_something(&self, e: GeomEntity) -> bool {
        e.dim < 3
            && self.records[e.dim as usize + 1]
                .iter()
                .any(|r| r.bounding.iter().any(|t| t.abs() == e.tag))
    }
}
