//! Physical groups: named sets of model entities of one dimension (Gmsh's physical groups,
//! Medit's references), which carry a simulation's boundary conditions and materials
//! ("inlet", "walls", "fluid").
//!
//! A group holds model entities, not mesh cells: every cell classified on one of its
//! entities is in the group. Adaptation only ever gives new cells the entity of the cells
//! they replace, so groups survive it untouched; classification from scratch renames
//! entities, and [`PhysicalGroups::carried`] moves each group to the entities that took its
//! cells.

use super::GeomEntity;
use std::collections::{BTreeMap, HashMap};

/// One physical group: a tag within its dimension, an optional name, and its entities.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PhysicalGroup {
    /// Dimension of the group and of every entity in it (0 points, 1 curves, 2 surfaces,
    /// 3 volumes).
    pub dim: u8,
    /// The group's tag, unique within its dimension (Gmsh's physical tag, Medit's
    /// reference); positive in files written by Gmsh, any `i32` here.
    pub tag: i32,
    /// The name (`$PhysicalNames`), empty when the group has none.
    pub name: String,
    /// Tags of the model entities of dimension `dim` in the group, sorted, without repeats.
    pub entities: Vec<i32>,
}

/// The physical groups of a mesh, sorted by `(dim, tag)`; `(dim, tag)` is unique.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PhysicalGroups {
    groups: Vec<PhysicalGroup>,
}

impl PhysicalGroups {
    /// Groups from any list; groups with the same `(dim, tag)` are merged (entities united,
    /// the first non-empty name kept). Entities are sorted and deduplicated.
    pub fn new(groups: impl IntoIterator<Item = PhysicalGroup>) -> Self {
        let mut by_key: BTreeMap<(u8, i32), PhysicalGroup> = BTreeMap::new();
        for g in groups {
            match by_key.get_mut(&(g.dim, g.tag)) {
                Some(h) => {
                    h.entities.extend(g.entities);
                    if h.name.is_empty() {
                        h.name = g.name;
                    }
                }
                None => {
                    by_key.insert((g.dim, g.tag), g);
                }
            }
        }
        let groups = by_key
            .into_values()
            .map(|mut g| {
                g.entities.sort_unstable();
                g.entities.dedup();
                g
            })
            .collect();
        PhysicalGroups { groups }
    }

    /// Groups from per-entity physical tags (`(entity, tags)`, as MSH `$Entities` records
    /// them) and names by `(dim, tag)` (`$PhysicalNames`). A name whose group has no entity
    /// still makes an (empty) group.
    pub fn from_entity_tags<'a>(
        entity_tags: impl IntoIterator<Item = (GeomEntity, &'a [i32])>,
        names: &[(u8, i32, String)],
    ) -> Self {
        let mut groups: Vec<PhysicalGroup> = Vec::new();
        for (e, tags) in entity_tags {
            for &t in tags {
                groups.push(PhysicalGroup {
                    dim: e.dim,
                    tag: t,
                    name: String::new(),
                    entities: vec![e.tag],
                });
            }
        }
        for (dim, tag, name) in names {
            groups.push(PhysicalGroup {
                dim: *dim,
                tag: *tag,
                name: name.clone(),
                entities: Vec::new(),
            });
        }
        PhysicalGroups::new(groups)
    }

    /// Whether there is no group.
    pub fn is_empty(&self) -> bool {
        self.groups.is_empty()
    }

    /// Every group, sorted by `(dim, tag)`.
    pub fn all(&self) -> &[PhysicalGroup] {
        &self.groups
    }

    /// Tags of the groups holding entity `e`, increasing.
    pub fn tags_of(&self, e: GeomEntity) -> Vec<i32> {
        self.groups
            .iter()
            .filter(|g| g.dim == e.dim && g.entities.binary_search(&e.tag).is_ok())
            .map(|g| g.tag)
            .collect()
    }

    /// The lowest tag of the groups holding `e`: the one a format with a single reference
    /// per cell (Medit, a VTU cell array) writes. None when `e` is in no group.
    pub fn first_tag_of(&self, e: GeomEntity) -> Option<i32> {
        self.groups
            .iter()
            .find(|g| g.dim == e.dim && g.entities.binary_search(&e.tag).is_ok())
            .map(|g| g.tag)
    }

    /// [`Self::first_tag_of`] of every entity in some group, for writers that look up one
    /// tag per cell: a hash lookup instead of a search through every group.
    pub fn first_tags(&self) -> HashMap<GeomEntity, i32> {
        let mut map = HashMap::new();
        // Groups are sorted by (dim, tag): the first group seen holding an entity has its
        // lowest tag.
        for g in &self.groups {
            for &t in &g.entities {
                map.entry(GeomEntity::new(g.dim, t)).or_insert(g.tag);
            }
        }
        map
    }

    /// Whether some entity of dimension `dim` is in a group.
    pub fn has_dim(&self, dim: u8) -> bool {
        self.groups
            .iter()
            .any(|g| g.dim == dim && !g.entities.is_empty())
    }

    /// The groups moved onto renamed entities: `old_of` gives, for each entity of the new
    /// classification, the old entity most of its cells were on (absent: none). Every new
    /// entity joins the groups of its old entity; groups keep their tags and names, and a
    /// group none of whose entities has a successor is kept empty, so that its name is not
    /// lost silently.
    pub fn carried(&self, old_of: &HashMap<GeomEntity, GeomEntity>) -> PhysicalGroups {
        let mut groups: Vec<PhysicalGroup> = self
            .groups
            .iter()
            .map(|g| PhysicalGroup {
                entities: Vec::new(),
                ..g.clone()
            })
            .collect();
        for (new, old) in old_of {
            for (g, src) in groups.iter_mut().zip(&self.groups) {
                if src.dim == old.dim && new.dim == old.dim && src.entities.contains(&old.tag) {
                    g.entities.push(new.tag);
                }
            }
        }
        PhysicalGroups::new(groups)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_merge_by_key_and_follow_renamed_entities() {
        let g = PhysicalGroups::from_entity_tags(
            [
                (GeomEntity::face(3), &[10, 11][..]),
                (GeomEntity::face(1), &[10][..]),
                (GeomEntity::region(1), &[1][..]),
            ],
            &[(2, 10, "walls".into()), (2, 12, "unused".into())],
        );
        assert_eq!(g.all().len(), 4);
        assert_eq!(g.tags_of(GeomEntity::face(3)), vec![10, 11]);
        assert_eq!(g.first_tag_of(GeomEntity::face(1)), Some(10));
        assert_eq!(g.first_tag_of(GeomEntity::face(2)), None);
        let map = g.first_tags();
        for e in [
            GeomEntity::face(1),
            GeomEntity::face(2),
            GeomEntity::region(1),
        ] {
            assert_eq!(map.get(&e).copied(), g.first_tag_of(e), "{e:?}");
        }
        assert_eq!(g.all()[0].name, "walls");
        assert_eq!(g.all()[0].entities, vec![1, 3]);
        // Face 1 became 7 and face 3 became 8 and 9 (split); region 1 kept its tag.
        let map: HashMap<GeomEntity, GeomEntity> = [
            (GeomEntity::face(7), GeomEntity::face(1)),
            (GeomEntity::face(8), GeomEntity::face(3)),
            (GeomEntity::face(9), GeomEntity::face(3)),
            (GeomEntity::region(1), GeomEntity::region(1)),
        ]
        .into_iter()
        .collect();
        let c = g.carried(&map);
        let walls = c.all().iter().find(|g| g.tag == 10 && g.dim == 2).unwrap();
        assert_eq!(
            (walls.name.as_str(), &walls.entities[..]),
            ("walls", &[7, 8, 9][..])
        );
        assert_eq!(c.tags_of(GeomEntity::face(9)), vec![10, 11]);
        let unused = c.all().iter().find(|g| g.tag == 12).unwrap();
        assert!(unused.entities.is_empty() && unused.name == "unused");
        assert_eq!(c.tags_of(GeomEntity::region(1)), vec![1]);
    }
}
