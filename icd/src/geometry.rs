//! Sensor geometry (DESIGN §4).
//!
//! Six accelerometers on a cone about body x with half-cone angle α = acos(1/√3), at
//! azimuths 0°, 60°, …, 300°: `h_i = [cos α, sin α cos θ_i, sin α sin θ_i]`. With that
//! angle HᵀH = 2I, so every sensor carries the same information (P_ii = 1/2) and the
//! least-squares solution is simply X = HᵀM / 2. Three gyros sit on an orthogonal triad
//! skewed the same way (azimuths 0°, 120°, 240° on the same cone), which makes the triad
//! orthonormal: body rates are recovered as Gᵀ times the gyro outputs.

use crate::ACCELS;
use crate::frames::SensorMask;
use nalgebra::{Matrix3, SMatrix, SymmetricEigen};

/// Half-cone angle of the hexad, acos(1/√3) = 54.7356°.
pub fn half_cone_angle_rad() -> f64 {
    (1.0f64 / 3.0f64.sqrt()).acos()
}

/// Measurement matrix H (6×3): row i is the sensing axis of accelerometer i+1 in body axes.
pub fn hexad_h() -> SMatrix<f64, ACCELS, 3> {
    let alpha = half_cone_angle_rad();
    SMatrix::<f64, ACCELS, 3>::from_fn(|i, j| {
        let theta = (60.0 * i as f64).to_radians();
        match j {
            0 => alpha.cos(),
            1 => alpha.sin() * theta.cos(),
            _ => alpha.sin() * theta.sin(),
        }
    })
}

/// Gyro triad G (3×3): row j is the sensing axis of gyro j+1 in body axes (orthonormal).
pub fn gyro_triad() -> Matrix3<f64> {
    let alpha = half_cone_angle_rad();
    Matrix3::from_fn(|i, j| {
        let theta = (120.0 * i as f64).to_radians();
        match j {
            0 => alpha.cos(),
            1 => alpha.sin() * theta.cos(),
            _ => alpha.sin() * theta.sin(),
        }
    })
}

/// The least-squares projector P = H(HᵀH)⁻¹Hᵀ of the full hexad.
pub fn projector() -> SMatrix<f64, ACCELS, ACCELS> {
    let h = hexad_h();
    let hth_inv = (h.transpose() * h).try_inverse().expect("hexad geometry is full rank");
    h * hth_inv * h.transpose()
}

/// The residual projector I − P of the sensors of `used` (P = H_S(H_SᵀH_S)⁻¹H_Sᵀ), embedded
/// in 6×6 with zero rows and columns for the others; `None` below three sensors. The LSE
/// residual of the subset is this matrix times the outputs.
pub fn residual_projector(used: SensorMask) -> Option<SMatrix<f64, ACCELS, ACCELS>> {
    if used.count_ones() < 3 {
        return None;
    }
    let h = hexad_h();
    let mut normal = Matrix3::zeros();
    for i in (0..ACCELS).filter(|i| used & (1 << i) != 0) {
        let hi = h.row(i).transpose();
        normal += hi * hi.transpose();
    }
    let inv = normal.try_inverse()?;
    Some(SMatrix::from_fn(|r, c| {
        if used & (1 << r) == 0 || used & (1 << c) == 0 {
            return 0.0;
        }
        let p = h.row(r).transpose().dot(&(inv * h.row(c).transpose()));
        if r == c { 1.0 - p } else { -p }
    }))
}

/// A parity matrix V (3×6) of the full hexad: VH = 0 and VVᵀ = I, so p = V·M sees only
/// sensor errors, never the specific force. Its rows span the left null space of H; they
/// are the unit-eigenvalue eigenvectors of I − P, ordered for determinism.
pub fn parity_matrix() -> SMatrix<f64, 3, ACCELS> {
    let residual_projector = SMatrix::<f64, ACCELS, ACCELS>::identity() - projector();
    let eig = SymmetricEigen::new(residual_projector);
    let mut order: Vec<usize> = (0..ACCELS).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    SMatrix::<f64, 3, ACCELS>::from_fn(|r, c| eig.eigenvectors[(c, order[r])])
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: f64 = 1e-12;

    #[test]
    fn half_cone_angle_is_54_7356_deg() {
        assert!((half_cone_angle_rad().to_degrees() - 54.7356).abs() < 1e-4);
    }

    #[test]
    fn hth_is_twice_identity() {
        let h = hexad_h();
        let hth = h.transpose() * h;
        assert!((hth - Matrix3::<f64>::identity() * 2.0).abs().max() < TOL, "{hth}");
    }

    #[test]
    fn projector_diagonal_is_one_half() {
        let p = projector();
        for i in 0..ACCELS {
            assert!((p[(i, i)] - 0.5).abs() < TOL, "P[{i}{i}] = {}", p[(i, i)]);
        }
        // A projector is idempotent.
        assert!((p * p - p).abs().max() < TOL);
    }

    #[test]
    fn parity_matrix_annihilates_h_and_is_orthonormal() {
        let v = parity_matrix();
        let h = hexad_h();
        assert!((v * h).abs().max() < TOL, "VH = {}", v * h);
        assert!((v * v.transpose() - Matrix3::identity()).abs().max() < TOL);
        // VᵀV is the residual projector I − P.
        let ip = SMatrix::<f64, ACCELS, ACCELS>::identity() - projector();
        assert!((v.transpose() * v - ip).abs().max() < TOL);
    }

    #[test]
    fn residual_projector_of_the_full_hexad_is_i_minus_p() {
        let ip = SMatrix::<f64, ACCELS, ACCELS>::identity() - projector();
        assert!((residual_projector(crate::frames::ALL_ACCELS).unwrap() - ip).abs().max() < TOL);
        assert!(residual_projector(0b11).is_none());
        // Three sensors (any three of the hexad span space): a solution, and nothing left to
        // test it by — the residual projector is zero.
        assert!(residual_projector(0b000111).unwrap().abs().max() < TOL);
        // Five sensors: the residual projector of their own least squares — symmetric,
        // idempotent, blind to any specific force (IP·H = 0 on their rows) — with the row and
        // the column of the sensor out all zero.
        let five = crate::frames::ALL_ACCELS & !(1 << 2);
        let ip5 = residual_projector(five).unwrap();
        assert!((ip5 * ip5 - ip5).abs().max() < TOL && (ip5 - ip5.transpose()).abs().max() < TOL);
        assert!((ip5 * hexad_h()).abs().max() < TOL);
        assert!((0..ACCELS).all(|k| ip5[(2, k)] == 0.0 && ip5[(k, 2)] == 0.0), "{ip5}");
    }

    #[test]
    fn gyro_triad_is_orthonormal_and_skewed() {
        let g = gyro_triad();
        assert!((g * g.transpose() - Matrix3::identity()).abs().max() < TOL);
        // No gyro lies along a body axis.
        assert!(g.iter().all(|x| x.abs() < 0.99));
    }

    #[test]
    fn every_sensor_axis_is_a_unit_vector() {
        let h = hexad_h();
        for i in 0..ACCELS {
            assert!((h.row(i).norm() - 1.0).abs() < TOL);
        }
    }
}
