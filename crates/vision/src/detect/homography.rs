//! Plane-to-plane homography from point correspondences (the paper's Eq. 3): with h₃₃ = 1 the
//! eight unknowns solve `A h = b`, directly for four pairs and in the least-squares sense
//! (`h = (AᵀA)⁻¹ Aᵀ b`) for more.

use nalgebra::{Matrix3, SMatrix, SVector};

/// A homography `m' ~ H m` between two planes.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Homography(pub Matrix3<f64>);

impl Homography {
    /// The homography mapping each `from[i]` to `to[i]` (n ≥ 4 pairs, Eq. 3); `None` when the
    /// system is singular (three collinear points, repeated points) or not finite.
    pub fn from_pairs(from: &[[f64; 2]], to: &[[f64; 2]]) -> Option<Self> {
        if from.len() != to.len() || from.len() < 4 {
            return None;
        }
        // normal equations AᵀA h = Aᵀb, accumulated row by row (for n = 4 this is the direct
        // solution of the square system up to rounding)
        let mut ata = SMatrix::<f64, 8, 8>::zeros();
        let mut atb = SVector::<f64, 8>::zeros();
        for (p, q) in from.iter().zip(to) {
            let (x, y, xp, yp) = (p[0], p[1], q[0], q[1]);
            let r1 = SVector::<f64, 8>::from_column_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -x * xp, -y * xp]);
            let r2 = SVector::<f64, 8>::from_column_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -x * yp, -y * yp]);
            ata += r1 * r1.transpose() + r2 * r2.transpose();
            atb += r1 * xp + r2 * yp;
        }
        let h = if from.len() == 4 {
            // square system: solve A h = b directly (better conditioned than the normal equations)
            let mut a = SMatrix::<f64, 8, 8>::zeros();
            let mut b = SVector::<f64, 8>::zeros();
            for (i, (p, q)) in from.iter().zip(to).enumerate() {
                let (x, y, xp, yp) = (p[0], p[1], q[0], q[1]);
                a.set_row(
                    2 * i,
                    &SVector::<f64, 8>::from_column_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -x * xp, -y * xp]).transpose(),
                );
                a.set_row(
                    2 * i + 1,
                    &SVector::<f64, 8>::from_column_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -x * yp, -y * yp]).transpose(),
                );
                b[2 * i] = xp;
                b[2 * i + 1] = yp;
            }
            a.lu().solve(&b)?
        } else {
            ata.cholesky()?.solve(&atb)
        };
        let m = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
        if m.iter().all(|v| v.is_finite()) { Some(Self(m)) } else { None }
    }

    /// Maps a point; `None` at the line at infinity.
    #[inline]
    pub fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let m = &self.0;
        let w = m[(2, 0)] * p[0] + m[(2, 1)] * p[1] + m[(2, 2)];
        if w.abs() < 1e-12 {
            return None;
        }
        Some([
            (m[(0, 0)] * p[0] + m[(0, 1)] * p[1] + m[(0, 2)]) / w,
            (m[(1, 0)] * p[0] + m[(1, 1)] * p[1] + m[(1, 2)]) / w,
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_and_more_pairs_recover_a_known_homography() {
        let h = Matrix3::new(1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 1e-3, -2e-3, 1.0);
        let truth = Homography(h);
        let src: Vec<[f64; 2]> = vec![[0.0, 0.0], [100.0, 0.0], [100.0, 80.0], [0.0, 80.0], [50.0, 40.0], [20.0, 70.0]];
        let dst: Vec<[f64; 2]> = src.iter().map(|&p| truth.apply(p).unwrap()).collect();
        for n in [4, 6] {
            let est = Homography::from_pairs(&src[..n], &dst[..n]).unwrap();
            // exact data: only rounding error, relative 1e-9 is far above f64 noise for
            // coordinates of ~100 with a condition number ~1e5 for the normal equations
            assert!((est.0 - h).abs().max() < 1e-9 * 100.0, "n={n}: {}", est.0);
        }
        let collinear = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]];
        assert!(Homography::from_pairs(&collinear, &dst[..4]).is_none());
    }
}
