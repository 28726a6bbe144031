use std::fmt;

/// Topological dimension of a model entity: 0 vertex, 1 edge (curve), 2 face (surface),
/// 3 region (volume).
pub type ModelDim = u8;

/// A model entity named by its dimension and tag.
///
/// Invariant: `dim <= 3`. Tags are positive for entities of a real model (Gmsh's and OCCT's
/// `TopExp::MapShapes` indices are 1-based and agree for an imported STEP or BREP). Tags are
/// model-global today; a partitioned mesh will keep them global and add partition-local ids
/// beside them, so no code may assume tags are dense.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GeomEntity {
    /// Topological dimension, 0..=3.
    pub dim: ModelDim,
    /// Tag of the entity within its dimension.
    pub tag: i32,
}

impl GeomEntity {
    /// The entity `(dim, tag)`.
    ///
    /// # Panics
    /// If `dim > 3`; dimensions come from code, never from user input, which is validated by
    /// the readers before it gets here.
    pub const fn new(dim: ModelDim, tag: i32) -> Self {
        assert!(dim <= 3, "model entity dimension above 3");
        GeomEntity { dim, tag }
    }
    /// Model vertex `tag`.
    pub const fn vertex(tag: i32) -> Self {
        Self::new(0, tag)
    }
    /// Model edge (curve) `tag`.
    pub const fn edge(tag: i32) -> Self {
        Self::new(1, tag)
    }
    /// Model face (surface) `tag`.
    pub const fn face(tag: i32) -> Self {
        Self::new(2, tag)
    }
    /// Model region (volume) `tag`.
    pub const fn region(tag: i32) -> Self {
        Self::new(3, tag)
    }
}

impl fmt::Display for GeomEntity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = ["vertex", "edge", "face", "region"][self.dim as usize];
        write!(f, "model {kind} {}", self.tag)
    }
}
