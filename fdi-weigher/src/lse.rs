//! Least squares on any subset of the hexad, with its residuals and the diagonal of the
//! projector P = H(HᵀH)⁻¹Hᵀ, which turns a residual into a per-sensor error estimate.

use icd::ACCELS;
use icd::frames::SensorMask;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// The solution of one frame on one subset of sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// Specific force in body axes.
    pub x: Vector3<f64>,
    /// M − H·X, 0 for sensors outside the subset.
    pub residual: [f64; ACCELS],
    /// P_ii of the *unweighted* projector of the subset (0 outside it).
    pub p_diag: [f64; ACCELS],
}

impl Solution {
    /// Each sensor's error estimated against the others: r_i / (1 − P_ii). A bias b on
    /// sensor i alone shows as exactly b here (and as only b·(1 − P_ii) = b/2 in r_i).
    pub fn error_estimate(&self, used: SensorMask) -> [f64; ACCELS] {
        std::array::from_fn(|i| {
            if used & (1 << i) != 0 && self.p_diag[i] < 1.0 - 1e-9 { self.residual[i] / (1.0 - self.p_diag[i]) } else { 0.0 }
        })
    }

    /// Sum of squared residuals: equals pᵀp for any orthonormal parity matrix of the subset.
    pub fn parity_norm2(&self) -> f64 {
        self.residual.iter().map(|r| r * r).sum()
    }
}

/// What a subset of sensors fixes whatever the samples and weights: the inverse of its
/// unweighted normal matrix (HᵀH over the subset) and the diagonal of its projector. The
/// weigher keeps the last few (its subsets rarely change) instead of inverting per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Subset {
    pub used: SensorMask,
    normal_inv: Matrix3<f64>,
    p_diag: [f64; ACCELS],
}

impl Subset {
    /// `None` for fewer than three sensors or a degenerate subset.
    pub fn of(h: &SMatrix<f64, ACCELS, 3>, used: SensorMask) -> Option<Subset> {
        let mut normal = Matrix3::zeros();
        for i in (0..ACCELS).filter(|i| used & (1 << i) != 0) {
            let hi = h.row(i).transpose();
            normal += hi * hi.transpose();
        }
        let normal_inv = normal.try_inverse().filter(|_| used.count_ones() >= 3)?;
        let mut p_diag = [0.0; ACCELS];
        for i in (0..ACCELS).filter(|i| used & (1 << i) != 0) {
            let hi = h.row(i).transpose();
            p_diag[i] = hi.dot(&(normal_inv * hi));
        }
        Some(Subset { used, normal_inv, p_diag })
    }
}

/// Weighted LSE X = (HᵀWH)⁻¹HᵀW·M over the sensors of `used`; `None` if fewer than three
/// sensors (or a degenerate subset) leave the normal matrix singular.
pub fn solve(h: &SMatrix<f64, ACCELS, 3>, m: &[f64; ACCELS], used: SensorMask, weights: &[f64; ACCELS]) -> Option<Solution> {
    solve_on(h, m, &Subset::of(h, used)?, weights)
}

/// [`solve`] on a subset whose normal matrix is known. With every weight of the subset 1
/// the weighted normal matrix is the unweighted one bit for bit (a product by 1.0 is
/// exact), so its inverse is taken from the subset, not computed again.
pub fn solve_on(h: &SMatrix<f64, ACCELS, 3>, m: &[f64; ACCELS], subset: &Subset, weights: &[f64; ACCELS]) -> Option<Solution> {
    let used = subset.used;
    let in_use = |i: &usize| used & (1 << i) != 0;
    let unweighted = (0..ACCELS).filter(in_use).all(|i| weights[i] == 1.0);
    let mut normal_w = Matrix3::zeros();
    let mut rhs_w = Vector3::zeros();
    for i in (0..ACCELS).filter(in_use) {
        let hi = h.row(i).transpose();
        if !unweighted {
            normal_w += hi * hi.transpose() * weights[i];
        }
        rhs_w += hi * (weights[i] * m[i]);
    }
    let normal_w_inv = if unweighted { subset.normal_inv } else { normal_w.try_inverse()? };
    let x = normal_w_inv * rhs_w;
    let mut residual = [0.0; ACCELS];
    for i in (0..ACCELS).filter(in_use) {
        residual[i] = m[i] - h.row(i).transpose().dot(&x);
    }
    Some(Solution { x, residual, p_diag: subset.p_diag })
}

/// The last few subsets a weigher solved on (its subsets rarely change: a frame solves on
/// one or two).
#[derive(Debug, Clone, Default)]
pub struct Subsets {
    kept: [Option<Subset>; 4],
    next: usize,
}

impl Subsets {
    /// The subset of `used`, from those kept or made now (`None`: no solution on it).
    pub fn get(&mut self, h: &SMatrix<f64, ACCELS, 3>, used: SensorMask) -> Option<Subset> {
        if let Some(s) = self.kept.iter().flatten().find(|s| s.used == used) {
            return Some(*s);
        }
        let s = Subset::of(h, used)?;
        self.kept[self.next] = Some(s);
        self.next = (self.next + 1) % self.kept.len();
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kept subsets give the very bits the solve from scratch gives (the flights stay
    /// what they were, bit for bit), weighted or not.
    #[test]
    fn a_kept_subset_solves_bit_for_bit_as_from_scratch() {
        let h = icd::geometry::hexad_h();
        let mut kept = Subsets::default();
        let m = [0.31, -1.27, 4.09, 2.2, -0.013, 9.17];
        for used in [0b11_1111u8, 0b11_1101, 0b01_1011, 0b00_0111, 0b11_1111] {
            // Uniform weights other than 1 too: the shortcut must not take them for unweighted.
            for w in [[1.0; 6], [1.0, 0.75, 0.5, 1.0, 0.05, 0.25], [0.5; 6]] {
                let from_scratch = reference(&h, &m, used, &w);
                let subset = kept.get(&h, used).unwrap();
                assert_eq!(solve_on(&h, &m, &subset, &w), from_scratch, "{used:06b} {w:?}");
            }
        }
        assert!(kept.get(&h, 0b00_0011).is_none(), "two sensors: no solution");
    }

    /// The last four subsets are kept, the oldest making way for a fifth.
    #[test]
    fn the_last_four_subsets_are_kept() {
        let h = icd::geometry::hexad_h();
        let mut kept = Subsets::default();
        let sets = [0b11_1111u8, 0b11_1110, 0b11_1101, 0b11_1011, 0b11_0111];
        let held = |k: &Subsets| -> Vec<SensorMask> { k.kept.iter().flatten().map(|s| s.used).collect() };
        for used in &sets[..4] {
            kept.get(&h, *used);
        }
        assert_eq!(held(&kept), &sets[..4]);
        kept.get(&h, sets[4]);
        assert_eq!(held(&kept), [sets[4], sets[1], sets[2], sets[3]]);
    }

    /// The solve as it was written before subsets were kept (the reference of the test above).
    fn reference(h: &SMatrix<f64, ACCELS, 3>, m: &[f64; ACCELS], used: SensorMask, weights: &[f64; ACCELS]) -> Option<Solution> {
        let mut normal_w = Matrix3::zeros();
        let mut rhs_w = Vector3::zeros();
        let mut normal = Matrix3::zeros();
        for i in (0..ACCELS).filter(|i| used & (1 << i) != 0) {
            let hi = h.row(i).transpose();
            normal_w += hi * hi.transpose() * weights[i];
            rhs_w += hi * (weights[i] * m[i]);
            normal += hi * hi.transpose();
        }
        let normal_w_inv = normal_w.try_inverse().filter(|_| used.count_ones() >= 3)?;
        let normal_inv = normal.try_inverse()?;
        let x = normal_w_inv * rhs_w;
        let mut residual = [0.0; ACCELS];
        let mut p_diag = [0.0; ACCELS];
        for i in (0..ACCELS).filter(|i| used & (1 << i) != 0) {
            let hi = h.row(i).transpose();
            residual[i] = m[i] - hi.dot(&x);
            p_diag[i] = hi.dot(&(normal_inv * hi));
        }
        Some(Solution { x, residual, p_diag })
    }
    use icd::frames::ALL_ACCELS;
    use icd::geometry::hexad_h;

    #[test]
    fn full_hexad_lse_is_half_h_transpose() {
        let h = hexad_h();
        let m = [0.3, -1.2, 4.0, 2.2, 0.0, 9.1];
        let s = solve(&h, &m, ALL_ACCELS, &[1.0; 6]).unwrap();
        let want = h.transpose() * SMatrix::<f64, 6, 1>::from_row_slice(&m) * 0.5;
        assert!((s.x - want).norm() < 1e-12);
        assert!(s.p_diag.iter().all(|p| (p - 0.5).abs() < 1e-12));
    }

    #[test]
    fn a_single_bias_is_estimated_exactly_against_the_others() {
        let h = hexad_h();
        let f = Vector3::new(20.0, 1.0, -3.0);
        for k in 0..ACCELS {
            let mut m: [f64; 6] = std::array::from_fn(|i| h.row(i).transpose().dot(&f));
            m[k] += 0.098;
            let s = solve(&h, &m, ALL_ACCELS, &[1.0; 6]).unwrap();
            assert!((s.residual[k] - 0.049).abs() < 1e-12, "own residual shows b/2");
            let e = s.error_estimate(ALL_ACCELS);
            assert!((e[k] - 0.098).abs() < 1e-12);
        }
    }

    #[test]
    fn three_sensors_solve_exactly_and_two_do_not() {
        let h = hexad_h();
        let f = Vector3::new(1.0, 2.0, 3.0);
        let m: [f64; 6] = std::array::from_fn(|i| h.row(i).transpose().dot(&f));
        let s = solve(&h, &m, 0b000_111, &[1.0; 6]).unwrap();
        assert!((s.x - f).norm() < 1e-12);
        assert!(s.parity_norm2() < 1e-20);
        assert!(solve(&h, &m, 0b000_011, &[1.0; 6]).is_none());
        // Three sensors have no redundancy (P_ii = 1): no error estimate, not 0/0.
        let inconsistent = [m[0] + 0.1, m[1], m[2], 0.0, 0.0, 0.0];
        let s = solve(&h, &inconsistent, 0b000_111, &[1.0; 6]).unwrap();
        assert_eq!(s.error_estimate(0b000_111), [0.0; ACCELS]);
    }
}
