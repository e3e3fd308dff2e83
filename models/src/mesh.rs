//! Kinematics of the braided mesh (ch. 6.1, Fig. 20).

/// Axial strain of the braided mesh for a hoop contraction `c_m`, eq. 6-7:
///
/// `eps = (sqrt((d / cos(alpha/2))^2 - (d - c)^2) - d tan(alpha/2)) / (d tan(alpha/2))`
///
/// `circumference_m` is `d`, the maximum circumference of the mesh, and `alpha_rad` the
/// braid start angle. Valid for `0 <= c <= d`; the strain is 0 at `c = 0`.
pub fn axial_strain(c_m: f64, circumference_m: f64, alpha_rad: f64) -> f64 {
    let d = circumference_m;
    let half = 0.5 * alpha_rad;
    // eq. 6-6: the rest axial length of one mesh element.
    let e_rest = d * half.tan();
    // eq. 6-4: the axial length after the hoop contracted by c.
    let strand = d / half.cos();
    let hoop = d - c_m;
    let e_deformed = (strand * strand - hoop * hoop).max(0.0).sqrt();
    // eq. 6-5
    (e_deformed - e_rest) / e_rest
}

/// Hoop contraction that produces axial strain `eps`: the inverse of eq. 6-7 on
/// `0 <= c <= d`. `None` when `eps` is outside the mesh's range
/// `[0, (1/cos(alpha/2) - tan(alpha/2)) / tan(alpha/2)]`.
pub fn hoop_contraction_m(eps: f64, circumference_m: f64, alpha_rad: f64) -> Option<f64> {
    let d = circumference_m;
    let half = 0.5 * alpha_rad;
    let e_rest = d * half.tan();
    let strand = d / half.cos();
    let e_deformed = e_rest * (1.0 + eps);
    let hoop_sq = strand * strand - e_deformed * e_deformed;
    if !eps.is_finite() || eps < -1e-12 || hoop_sq < 0.0 {
        return None;
    }
    let c = d - hoop_sq.sqrt();
    (c >= -1e-12 && c <= d).then_some(c.max(0.0))
}

/// The largest strain the mesh can reach (hoop fully closed, `c = d`).
pub fn max_strain(alpha_rad: f64) -> f64 {
    let half = 0.5 * alpha_rad;
    (1.0 / half.cos() - half.tan()) / half.tan()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_peak_strain_of_second_prototype() {
        // Table 1: d = pi * 0.22 m, stroke 4b = 0.20 m, alpha = 30 deg: eps = 1.81 (computed
        // by eq. 6-7; the thesis does not print it).
        let d = std::f64::consts::PI * 0.22;
        let eps = axial_strain(0.20, d, 30f64.to_radians());
        assert!((eps - 1.8097).abs() < 1e-3, "{eps}");
    }

    #[test]
    fn zero_contraction_is_zero_strain() {
        assert!(axial_strain(0.0, 0.7, 0.5).abs() < 1e-12);
    }

    #[test]
    fn inverse_round_trips() {
        let d = 0.69;
        let alpha = 30f64.to_radians();
        for i in 0..=20 {
            let c = 0.03 * i as f64;
            let eps = axial_strain(c, d, alpha);
            let back = hoop_contraction_m(eps, d, alpha).expect("in range");
            assert!((back - c).abs() < 1e-9, "{c} -> {eps} -> {back}");
        }
        assert!(hoop_contraction_m(-0.1, d, alpha).is_none());
        assert!(hoop_contraction_m(max_strain(alpha) + 0.1, d, alpha).is_none());
    }

    #[test]
    fn hand_computed_value() {
        // d = 1, alpha = 90 deg, c = 0.5: e = tan 45 = 1, e' = sqrt(2 - 0.25) = 1.3229
        let eps = axial_strain(0.5, 1.0, std::f64::consts::FRAC_PI_2);
        assert!((eps - (1.75f64.sqrt() - 1.0)).abs() < 1e-12);
    }
}
