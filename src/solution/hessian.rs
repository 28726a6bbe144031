//! Hessian recovery from vertex values by a least-squares quadratic fit over vertex patches.
//!
//! At vertex `v`, the quadratic `q(d) = c + g·d + ½ dᵀ H d` in `d = x − x_v` is fitted, in
//! the least-squares sense, to the values at every vertex of a patch around `v` (its star's
//! vertices and `v` itself, grown ring by ring until the fit is well posed), and `H` is the
//! recovered Hessian. A quadratic field is reproduced exactly (to round-off) wherever the
//! patch determines a quadratic, so at boundary vertices as at interior ones. For a smooth
//! field the error is first order in the local edge length: the fit's residual is the cubic
//! term, O(h³), divided by the O(h²) scale of the second-order unknowns. Measured on
//! perturbed Kuhn grids (12³ and 24³ cells, `sin(2x + y) e^{1.5 z}`): the RMS error falls
//! at order 1.35 inside and 1.00 on the boundary (asserted above 0.85); the largest
//! interior error falls from 3.07 to 1.76 (measured at 0d06afc).
//!
//! Coordinates are centred on `v` and divided by the patch radius before the fit, so the
//! normal matrix is scale-free and its conditioning reflects the patch's shape only.

use crate::mesh::{Mesh, VertId};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use thiserror::Error;

/// A symmetric 3×3 tensor stored as `[h11, h12, h22, h13, h23, h33]` (the order of
/// [`crate::metric::Metric`]); for a Hessian, field units per model unit².
pub type Sym3 = [f64; 6];

/// Points a patch needs before its fit is trusted: 3 times the 10 unknowns, so that the fit
/// averages rather than interpolates. In practice the 2-ring: with the 1-ring (about 15
/// points inside a tet mesh) the error's RMS is similar but its largest values, on patches
/// near a degenerate configuration, did not fall under refinement on perturbed grids.
const MIN_PATCH_POINTS: usize = 30;

/// Rings of neighbours a patch may grow to.
const MAX_RINGS: usize = 4;

/// Smallest singular value, relative to the largest, of the fit's scaled design matrix for a
/// patch to be accepted: below it the patch lies near a quadric cone (flat, or on a line)
/// and does not determine every second derivative.
const MIN_CONDITION: f64 = 1e-6;

/// Why Hessians could not be recovered.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HessianError {
    /// Even the widest patch around a vertex does not determine a quadratic (a mesh of
    /// fewer than 10 vertices, or all of them on a plane).
    #[error(
        "vertex {vertex}: no patch of up to {MAX_RINGS} rings of neighbours determines a \
         quadratic fit ({points} points)"
    )]
    Undetermined {
        /// 1-based vertex in file order.
        vertex: usize,
        /// Points in the widest patch.
        points: usize,
    },
}

/// The recovered Hessian of the scalar `values` (indexed by vertex id, one per slot) at
/// every vertex of `mesh` (dead slots zero). Units: field units per model unit².
pub fn recover_hessians(mesh: &Mesh, values: &[f64]) -> Result<Vec<Sym3>, HessianError> {
    assert_eq!(
        values.len(),
        mesh.vert_capacity(),
        "one value per vertex slot"
    );
    (0..mesh.vert_capacity())
        .into_par_iter()
        .map(|i| {
            let v = VertId::from_idx(i);
            if mesh.is_vert_alive(v) {
                vertex_hessian(mesh, values, v)
            } else {
                Ok([0.0; 6])
            }
        })
        .collect()
}

/// Second differences below this fraction of the field's largest magnitude are round-off.
const ROUND_OFF: f64 = 1e-10;

/// Whether `hessians` of `values` are round-off only — the field is linear to double
/// precision: at every vertex, `|H| s²` (`s` the vertex's longest edge, so the second
/// difference the fit saw) is below `1e-10` of the field's largest magnitude.
pub fn is_linear(mesh: &Mesh, values: &[f64], hessians: &[Sym3]) -> bool {
    let scale = mesh
        .verts()
        .map(|v| values[v.idx()].abs())
        .fold(0.0f64, f64::max);
    mesh.verts().all(|v| {
        let x = mesh.coord(v);
        let s2 = mesh
            .vert_neighbours(v)
            .iter()
            .map(|w| (mesh.coord(*w) - x).length_squared())
            .fold(0.0f64, f64::max);
        let h = hessians[v.idx()].iter().fold(0.0f64, |m, c| m.max(c.abs()));
        h * s2 <= ROUND_OFF * scale
    })
}

/// The fit at one vertex, growing the patch ring by ring until it is well posed.
fn vertex_hessian(mesh: &Mesh, values: &[f64], v: VertId) -> Result<Sym3, HessianError> {
    let mut patch = vec![v];
    let mut frontier = vec![v];
    for _ in 0..MAX_RINGS {
        let mut next = Vec::new();
        for w in &frontier {
            next.extend(mesh.vert_neighbours(*w));
        }
        next.sort_unstable();
        next.dedup();
        next.retain(|w| patch.binary_search(w).is_err());
        if next.is_empty() {
            break;
        }
        patch.extend(&next);
        patch.sort_unstable();
        frontier = next;
        if patch.len() >= MIN_PATCH_POINTS {
            if let Some(h) = fit(mesh, values, v, &patch) {
                return Ok(h);
            }
        }
    }
    Err(HessianError::Undetermined {
        vertex: v.idx() + 1,
        points: patch.len(),
    })
}

/// Least-squares quadratic through `patch`'s values, centred at `v`; None when the patch
/// does not determine it ([`MIN_CONDITION`]).
fn fit(mesh: &Mesh, values: &[f64], v: VertId, patch: &[VertId]) -> Option<Sym3> {
    let x0 = mesh.coord(v);
    let scale = patch
        .iter()
        .map(|w| (mesh.coord(*w) - x0).length())
        .fold(0.0f64, f64::max);
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let n = patch.len();
    let mut a = DMatrix::<f64>::zeros(n, 10);
    let mut b = DVector::<f64>::zeros(n);
    for (r, w) in patch.iter().enumerate() {
        let d = (mesh.coord(*w) - x0) / scale;
        let row = [
            1.0,
            d.x,
            d.y,
            d.z,
            0.5 * d.x * d.x,
            0.5 * d.y * d.y,
            0.5 * d.z * d.z,
            d.x * d.y,
            d.x * d.z,
            d.y * d.z,
        ];
        for (k, x) in row.iter().enumerate() {
            a[(r, k)] = *x;
        }
        b[r] = values[w.idx()];
    }
    // Normal equations: with coordinates scaled to the unit ball their condition number is
    // the square of the design matrix's, checked from the eigenvalues. (nalgebra 0.33's
    // SVD `solve` of a tall matrix gave wrong solutions here, residuals 1e-3 on exact
    // quadratic data.)
    let ata = a.transpose() * &a;
    let atb = a.transpose() * &b;
    let eig = ata.clone().symmetric_eigenvalues();
    let (lo, hi) = eig
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), x| (l.min(*x), h.max(*x)));
    if !(lo > MIN_CONDITION * MIN_CONDITION * hi && lo.is_finite()) {
        return None;
    }
    let c = ata.cholesky()?.solve(&atb);
    let k = 1.0 / (scale * scale);
    Some([c[4] * k, c[7] * k, c[5] * k, c[8] * k, c[9] * k, c[6] * k])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::fixtures;
    use glam::DVec3;

    /// A Kuhn grid with interior vertices moved by up to 0.25 of the spacing, the same for
    /// every run (a fixed linear congruential sequence): unstructured enough that no
    /// symmetry cancels the fit's error.
    fn perturbed_grid(n: usize) -> Mesh {
        let mut m = fixtures::kuhn_grid(n);
        let h = 1.0 / n as f64;
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let verts: Vec<_> = m.verts().collect();
        for v in verts {
            let x = m.coord(v);
            let jitter = DVec3::new(rnd(), rnd(), rnd()) * 0.5 * h * 0.5;
            let inside = |c: f64| c > 1e-9 && c < 1.0 - 1e-9;
            let mask = DVec3::new(
                inside(x.x) as i32 as f64,
                inside(x.y) as i32 as f64,
                inside(x.z) as i32 as f64,
            );
            m.set_coord(v, x + jitter * mask);
        }
        m
    }

    fn is_boundary(x: DVec3) -> bool {
        [x.x, x.y, x.z].iter().any(|c| *c < 1e-9 || *c > 1.0 - 1e-9)
    }

    #[test]
    fn quadratics_are_exact_everywhere_on_a_perturbed_grid() {
        let m = perturbed_grid(5);
        let q = |x: DVec3| {
            3.0 + x.x - 2.0 * x.z + x.x * x.x + 7.0 * x.x * x.y - 4.0 * x.y * x.z + 2.5 * x.z * x.z
        };
        let vals: Vec<f64> = m.coords().iter().map(|x| q(*x)).collect();
        let h = recover_hessians(&m, &vals).unwrap();
        let want = [2.0, 7.0, 0.0, 0.0, -4.0, 5.0];
        for v in m.verts() {
            for k in 0..6 {
                assert!(
                    (h[v.idx()][k] - want[k]).abs() < 1e-8,
                    "vertex {v:?} at {} (boundary {}): {:?}",
                    m.coord(v),
                    is_boundary(m.coord(v)),
                    h[v.idx()]
                );
            }
        }
    }

    /// The root mean square, over interior and over boundary vertices, of the Frobenius
    /// error of the recovered Hessian of a smooth non-polynomial field, and the largest
    /// interior error.
    fn errors(n: usize) -> (f64, f64, f64) {
        let m = perturbed_grid(n);
        let f = |x: DVec3| (2.0 * x.x + x.y).sin() * (1.5 * x.z).exp();
        let exact = |x: DVec3| {
            let s = (2.0 * x.x + x.y).sin() * (1.5 * x.z).exp();
            let c = (2.0 * x.x + x.y).cos() * (1.5 * x.z).exp();
            [-4.0 * s, -2.0 * s, -s, 3.0 * c, 1.5 * c, 2.25 * s]
        };
        let vals: Vec<f64> = m.coords().iter().map(|x| f(*x)).collect();
        let h = recover_hessians(&m, &vals).unwrap();
        let mut sums = [(0.0f64, 0usize); 2];
        let mut worst = 0.0f64;
        for v in m.verts() {
            let x = m.coord(v);
            let e = exact(x);
            let w = [1.0, 2.0, 1.0, 2.0, 2.0, 1.0];
            let err2 = (0..6)
                .map(|k| w[k] * (h[v.idx()][k] - e[k]).powi(2))
                .sum::<f64>();
            let b = is_boundary(x) as usize;
            sums[b].0 += err2;
            sums[b].1 += 1;
            if b == 0 {
                worst = worst.max(err2.sqrt());
            }
        }
        let rms = |(s, n): (f64, usize)| (s / n as f64).sqrt();
        (rms(sums[0]), rms(sums[1]), worst)
    }

    #[test]
    fn smooth_field_converges_at_first_order_inside_and_on_the_boundary() {
        let (i1, b1, w1) = errors(12);
        let (i2, b2, w2) = errors(24);
        let order_inner = (i1 / i2).log2();
        let order_boundary = (b1 / b2).log2();
        eprintln!(
            "RMS Hessian error: interior {i1:.3e} -> {i2:.3e} (order {order_inner:.2}), \
             boundary {b1:.3e} -> {b2:.3e} (order {order_boundary:.2}); largest interior \
             {w1:.3e} -> {w2:.3e}"
        );
        assert!(order_inner > 0.85, "interior order {order_inner}");
        assert!(order_boundary > 0.85, "boundary order {order_boundary}");
        assert!(w2 < w1, "the largest interior error grew: {w1} -> {w2}");
    }

    #[test]
    fn a_linear_field_is_told_from_a_slightly_curved_one() {
        let m = perturbed_grid(4);
        let lin: Vec<f64> = m.coords().iter().map(|x| 3.0 + x.x - 2.0 * x.z).collect();
        let h = recover_hessians(&m, &lin).unwrap();
        assert!(is_linear(&m, &lin, &h));
        let q: Vec<f64> = m
            .coords()
            .iter()
            .map(|x| 3.0 + x.x - 2.0 * x.z + 1e-6 * x.y * x.y)
            .collect();
        let h = recover_hessians(&m, &q).unwrap();
        assert!(!is_linear(&m, &q, &h));
    }

    #[test]
    fn a_flat_mesh_is_refused() {
        let mut m = Mesh::new();
        for i in 0..4 {
            m.add_vertex(DVec3::new(i as f64, 0.0, 0.0), None, crate::mesh::NO_PARAMS);
        }
        m.add_tet([VertId(0), VertId(1), VertId(2), VertId(3)], 1);
        let e = recover_hessians(&m, &[0.0; 4]).unwrap_err();
        assert!(matches!(e, HessianError::Undetermined { .. }), "{e}");
    }
}
