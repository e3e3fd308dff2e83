//! Kinematics of the cam mechanism (ch. 6.2, Fig. 21 and 22).

use std::f64::consts::TAU;

/// Cable pulled from rest by the cam at angle `theta_rad`:
/// `c(theta) = 2 sqrt(a^2 + b^2 - 2ab cos theta) - 2 |a - b|`, with `a` the cam radius and
/// `b` the crank arm. Two cables per hoop double the pull, so the range is `[0, 4 min(a, b)]`
/// (0.20 m for Table 1). Same form as the actuator length of eq. 7-1.
pub fn cable_displacement_m(theta_rad: f64, cam_radius_m: f64, crank_arm_m: f64) -> f64 {
    let (a, b) = (cam_radius_m, crank_arm_m);
    let reach = (a * a + b * b - 2.0 * a * b * theta_rad.cos())
        .max(0.0)
        .sqrt();
    2.0 * reach - 2.0 * (a - b).abs()
}

/// Phase of hoop actuator `k` (0 = head) of `n_actuators` with `n_waves` on the body:
/// `2 pi n_waves k / n_actuators`. Actuator k lags the head by this angle.
pub fn actuator_phase_rad(k: usize, n_actuators: usize, n_waves: usize) -> f64 {
    TAU * n_waves as f64 * k as f64 / n_actuators as f64
}

/// Wave speed in undeformed coordinates: one wavelength (`rest length / n_waves`) per cam
/// period, m/s.
pub fn wave_speed_mps(rest_length_m: f64, n_waves: usize, cam_period_s: f64) -> f64 {
    rest_length_m / n_waves as f64 / cam_period_s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn stroke_of_table_1_is_20_cm() {
        assert!(cable_displacement_m(0.0, 0.08, 0.05).abs() < 1e-15);
        assert!((cable_displacement_m(PI, 0.08, 0.05) - 0.20).abs() < 1e-12);
    }

    #[test]
    fn hand_computed_quarter_turn() {
        // theta = 90 deg: 2 sqrt(0.0064 + 0.0025) - 0.06 = 0.128665...
        let c = cable_displacement_m(PI / 2.0, 0.08, 0.05);
        assert!((c - (2.0 * 0.0089f64.sqrt() - 0.06)).abs() < 1e-12);
    }

    #[test]
    fn phases_and_wave_speed() {
        assert!((actuator_phase_rad(3, 12, 2) - PI).abs() < 1e-12);
        // 0.33 m / 2 waves per 60/54 s = 0.1485 m/s
        assert!((wave_speed_mps(0.33, 2, 60.0 / 54.0) - 0.1485).abs() < 1e-12);
    }
}
