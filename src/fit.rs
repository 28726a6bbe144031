//! How a mesh sits against its model: both bounding boxes and, when they differ by a unit
//! factor or by an offset, the likely cause. Classification puts it in its errors when a
//! mesh vertex or tet is on no model entity, so a mesh in metres against a STEP in mm, or
//! exported with another origin, says so instead of only "does the mesh match the model?".

use crate::mesh::Mesh;

/// An axis-aligned box: `[x0, y0, z0, x1, y1, z1]`, model units.
pub type BBox = [f64; 6];

/// The empty box (inverted, all infinite), which growing by any point makes that point's.
pub const EMPTY_BBOX: BBox = [
    f64::INFINITY,
    f64::INFINITY,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NEG_INFINITY,
    f64::NEG_INFINITY,
];

/// The box of every live vertex of `mesh` ([`EMPTY_BBOX`] for an empty mesh).
pub fn mesh_bbox(mesh: &Mesh) -> BBox {
    let mut b = EMPTY_BBOX;
    for v in mesh.verts() {
        let p = mesh.coord(v).to_array();
        for k in 0..3 {
            b[k] = b[k].min(p[k]);
            b[k + 3] = b[k + 3].max(p[k]);
        }
    }
    b
}

/// The length of the box's diagonal, model units.
pub fn diagonal(b: &BBox) -> f64 {
    (0..3)
        .map(|k| (b[k + 3] - b[k]).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn centre(b: &BBox) -> [f64; 3] {
    [0, 1, 2].map(|k| 0.5 * (b[k] + b[k + 3]))
}

/// Unit factors between a model and a mesh that are not powers of ten, with what each
/// usually means (model size over mesh size).
const UNIT_FACTORS: [(f64, &str); 5] = [
    (25.4, "the model in mm, the mesh in inches"),
    (2.54, "the model in cm, the mesh in inches"),
    (1.0 / 0.0254, "the model in inches, the mesh in m"),
    (12.0, "the model in inches, the mesh in feet"),
    (304.8, "the model in mm, the mesh in feet"),
];

/// How close (relative) a size ratio must be to a unit factor to be named. Bounding boxes
/// of CAD entities may be loose (OCCT's enclose control points), so not tight.
const FACTOR_TOLERANCE: f64 = 0.15;

/// A mesh's and a model's boxes, compared.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// The mesh's vertices' box.
    pub mesh: BBox,
    /// The model's entities' box.
    pub model: BBox,
}

impl Fit {
    /// The model's diagonal over the mesh's (NaN when either is empty or flat).
    pub fn scale(&self) -> f64 {
        let (a, b) = (diagonal(&self.model), diagonal(&self.mesh));
        if a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0 {
            a / b
        } else {
            f64::NAN
        }
    }

    /// The likely cause of a misfit in plain words, if the boxes show one: a unit factor
    /// (a power of ten, or inches or feet against metric units) or, at the same size, an
    /// offset between their centres.
    pub fn hint(&self) -> Option<String> {
        let s = self.scale();
        if !s.is_finite() {
            return None;
        }
        let near = |f: f64| (s / f - 1.0).abs() < FACTOR_TOLERANCE;
        if near(1.0) {
            let (a, b) = (centre(&self.model), centre(&self.mesh));
            let d = [0, 1, 2].map(|k| b[k] - a[k]);
            let dist = d.iter().map(|x| x * x).sum::<f64>().sqrt();
            if dist > 0.05 * diagonal(&self.model) {
                return Some(format!(
                    "the two are the same size but the mesh's centre is ({:.4e}, {:.4e}, \
                     {:.4e}) away from the model's: another origin or placement?",
                    d[0], d[1], d[2]
                ));
            }
            return None;
        }
        for k in (-9i32..=9).filter(|k| *k != 0) {
            let f = 10f64.powi(k);
            if near(f) {
                let (bigger, times) = if k > 0 {
                    ("model", f)
                } else {
                    ("mesh", 1.0 / f)
                };
                let common = match k {
                    3 => " (for example the model in mm, the mesh in m)",
                    -3 => " (for example the model in m, the mesh in mm)",
                    1 => " (for example the model in mm, the mesh in cm)",
                    -1 => " (for example the model in cm, the mesh in mm)",
                    2 => " (for example the model in cm, the mesh in m)",
                    -2 => " (for example the model in m, the mesh in cm)",
                    _ => "",
                };
                return Some(format!(
                    "the {bigger} is {times:e} times the other's size: the two are likely in \
                     different length units{common}; scale the mesh or export it in the \
                     model's units"
                ));
            }
        }
        for (f, what) in UNIT_FACTORS {
            for (g, inverse) in [(f, false), (1.0 / f, true)] {
                if near(g) {
                    let what = if inverse {
                        what.replace("the model", "THE_MESH")
                            .replace("the mesh", "the model")
                            .replace("THE_MESH", "the mesh")
                    } else {
                        what.to_string()
                    };
                    return Some(format!(
                        "the model is {s:.4} times the mesh's size: likely {what}; scale the \
                         mesh or export it in the model's units"
                    ));
                }
            }
        }
        None
    }
}

impl std::fmt::Display for Fit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let b = |x: &BBox| {
            format!(
                "[{:.6e}, {:.6e}, {:.6e}] to [{:.6e}, {:.6e}, {:.6e}]",
                x[0], x[1], x[2], x[3], x[4], x[5]
            )
        };
        write!(
            f,
            "mesh bounding box {}, model's {}",
            b(&self.mesh),
            b(&self.model)
        )?;
        if let Some(h) = self.hint() {
            write!(f, "; {h}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit(mesh: BBox) -> Fit {
        Fit {
            mesh,
            model: [0.0, 0.0, 0.0, 40.0, 20.0, 10.0],
        }
    }

    #[test]
    fn unit_factors_and_offsets_are_named() {
        let m = fit([0.0, 0.0, 0.0, 0.04, 0.02, 0.01]);
        let h = m.hint().expect("mm against m");
        assert!(
            h.contains("1e3 times") && h.contains("model in mm, the mesh in m"),
            "{h}"
        );
        let h = fit([0.0, 0.0, 0.0, 40e3, 20e3, 10e3]).hint().unwrap();
        assert!(
            h.contains("mesh is 1e3 times") && h.contains("model in m,"),
            "{h}"
        );
        let inch = 1.0 / 25.4;
        let h = fit([0.0, 0.0, 0.0, 40.0 * inch, 20.0 * inch, 10.0 * inch])
            .hint()
            .unwrap();
        assert!(h.contains("model in mm, the mesh in inches"), "{h}");
        let h = fit([0.0, 0.0, 0.0, 40.0 * 25.4, 20.0 * 25.4, 10.0 * 25.4])
            .hint()
            .unwrap();
        assert!(h.contains("mesh in mm, the model in inches"), "{h}");
        let h = fit([100.0, 0.0, 0.0, 140.0, 20.0, 10.0]).hint().unwrap();
        assert!(h.contains("same size") && h.contains("1.0000e2"), "{h}");
        // A mesh that fits, or one of no recognisable factor, gets no hint.
        assert_eq!(fit([0.0, 0.0, 0.0, 40.0, 20.0, 10.0]).hint(), None);
        assert_eq!(fit([0.0, 0.0, 0.0, 4.0 * 3.3, 2.0 * 3.3, 3.3]).hint(), None);
        let text = m.to_string();
        assert!(
            text.contains("mesh bounding box [0.000000e0, 0.000000e0, 0.000000e0] to")
                && text.contains("model's [0.000000e0")
                && text.contains("units"),
            "{text}"
        );
    }
}
