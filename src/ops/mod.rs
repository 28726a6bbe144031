//! Local mesh modifications. Each builds a [`crate::cavity::Cavity`]; the caller evaluates
//! and applies it.

mod split;

pub use split::{split_edge, split_parameter};
