//! Hoop actuator commands: eq. 7-1 with the cam phases of ch. 6.2 and a start-up ramp.

use crate::cam;

use super::params::SimParams;

/// Rest length of hoop actuator `i` (0 = head) at `time_s` by eq. 7-1 without the ramp:
/// `d - 2 sqrt(a^2 + b^2 - 2ab cos(omega t - phi_i))`, `phi_i = 2 pi n_waves i / N`, m.
pub fn eq_7_1_length_m(params: &SimParams, i: usize, time_s: f64) -> f64 {
    let (a, b) = (params.cam_radius_m, params.crank_arm_m);
    let theta = cam_angle_rad(params, i, time_s);
    params.actuator_d_m - 2.0 * (a * a + b * b - 2.0 * a * b * theta.cos()).max(0.0).sqrt()
}

/// Cam angle `omega t - phi_i` of actuator `i`, rad.
pub fn cam_angle_rad(params: &SimParams, i: usize, time_s: f64) -> f64 {
    params.cam_angular_speed_radps() * time_s
        - cam::actuator_phase_rad(i, params.n_segments, params.n_waves)
}

/// Smooth start-up weight in `[0, 1]`: `3s^2 - 2s^3` of `s = t / ramp_s`, 1 without a ramp.
pub fn ramp_weight(params: &SimParams, time_s: f64) -> f64 {
    if params.ramp_s <= 0.0 {
        return 1.0;
    }
    let s = (time_s / params.ramp_s).clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// Commanded rest length of actuator `i` at `time_s`, m: the relaxed height blended into
/// eq. 7-1 over `ramp_s`, so that the stiff actuators do not jerk the body at t = 0.
pub fn command_m(params: &SimParams, i: usize, time_s: f64) -> f64 {
    let relaxed = params.built_height_m();
    relaxed + ramp_weight(params, time_s) * (eq_7_1_length_m(params, i, time_s) - relaxed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn eq_7_1_range_and_phase() {
        // Guards eq. 7-1 by hand: theta = 0 gives 0.5 - 2 * 0.01 = 0.48 m, theta = pi gives
        // 0.5 - 2 * 0.15 = 0.20 m; actuator 3 of 12 with 1 wave lags by pi/2.
        let p = SimParams::fig31(1);
        assert!((eq_7_1_length_m(&p, 0, 0.0) - 0.48).abs() < 1e-12);
        let half_turn = PI / p.cam_angular_speed_radps();
        assert!((eq_7_1_length_m(&p, 0, half_turn) - 0.20).abs() < 1e-12);
        let quarter = 0.5 * half_turn;
        let expected = 0.5 - 2.0 * (0.08f64 * 0.08 + 0.07 * 0.07).sqrt();
        assert!((eq_7_1_length_m(&p, 3, 0.0) - expected).abs() < 1e-12);
        assert!((eq_7_1_length_m(&p, 3, quarter) - 0.48).abs() < 1e-12);
    }

    #[test]
    fn ramp_starts_relaxed_and_ends_on_eq_7_1() {
        // Guards the start-up blend: relaxed at t = 0, exactly eq. 7-1 after ramp_s.
        let p = SimParams::default();
        assert!((command_m(&p, 5, 0.0) - p.relaxed_height_m()).abs() < 1e-15);
        let t = p.ramp_s + 0.1;
        assert_eq!(command_m(&p, 5, t), eq_7_1_length_m(&p, 5, t));
    }
}
