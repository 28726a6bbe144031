//! Typed `u32` ids for mesh entities.
//!
//! An id is an index into the mesh's arrays. Ids stay valid across additions and removals
//! (removed slots go to a free list and may be reused by a later addition) and become
//! invalid only at [`crate::mesh::Mesh::compact`] (and
//! [`crate::mesh::Mesh::reorder_for_locality`]), which return the old-to-new maps.
//!
//! Ids are displayed numbered from 1 (`VertId(0)` prints as `1`): a mesh read from a file
//! has its entities in the file's order, so messages name them as Medit and Gmsh number
//! them. `Debug` shows the raw index.

macro_rules! id_type {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
        #[repr(transparent)]
        pub struct $name(pub u32);

        impl $name {
            /// The id as an array index.
            #[inline]
            pub const fn idx(self) -> usize {
                self.0 as usize
            }
            /// The id of array index `i`.
            ///
            /// # Panics
            /// If `i` does not fit in `u32`; meshes are limited to `u32::MAX` entities
            /// of each kind per partition.
            #[inline]
            pub fn from_idx(i: usize) -> Self {
                $name(u32::try_from(i).expect("mesh entity index exceeds u32"))
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "{}", u64::from(self.0) + 1)
            }
        }
    };
}

id_type!(
    /// A mesh vertex.
    VertId
);
id_type!(
    /// A tetrahedron.
    TetId
);
id_type!(
    /// A stored boundary or interface triangle (a mesh face classified on a model face).
    TriId
);
id_type!(
    /// A stored segment (a mesh edge classified on a model edge).
    SegId
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_display_from_one_and_debug_raw() {
        assert_eq!(VertId(0).to_string(), "1");
        assert_eq!(TetId(41).to_string(), "42");
        assert_eq!(VertId(u32::MAX).to_string(), "4294967296");
        assert_eq!(format!("{:?}", VertId(0)), "VertId(0)");
    }
}
