//! Coulomb friction with separate static and kinetic coefficients (Table 2).
//!
//! Rapier solves one friction coefficient per contact manifold, and its friction impulse is
//! bounded by `mu * normal impulse` both while sticking and while sliding. The hook below picks
//! that coefficient per step from the slip speed at the contact at the start of the step:
//! below `stick_speed_mps` the static coefficient bounds the holding force, above it the
//! kinetic one sets the sliding force. A contact that starts to slide therefore loses a third
//! of its grip (0.3 to 0.2), as with a Coulomb static/kinetic law.

use rapier2d_f64::prelude::*;

/// The contact hook that switches the friction coefficient by slip speed.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SlipFriction {
    pub static_friction: f64,
    pub kinetic_friction: f64,
    pub stick_speed_mps: f64,
}

impl SlipFriction {
    /// The coefficient for a contact slipping at `slip_speed_mps`.
    pub(crate) fn coefficient(&self, slip_speed_mps: f64) -> f64 {
        if slip_speed_mps < self.stick_speed_mps {
            self.static_friction
        } else {
            self.kinetic_friction
        }
    }
}

impl PhysicsHooks for SlipFriction {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let bodies = context.bodies;
        let (h1, h2) = (context.rigid_body1, context.rigid_body2);
        let Some(rigid) = context.rigid_mut() else {
            return;
        };
        let normal = *rigid.normal;
        let mut slip = 0.0f64;
        for contact in rigid.solver_contacts.iter() {
            // The hook sees world-space anchors; the ground is fixed, so the relative
            // velocity is that of the body side(s).
            let v1 = h1
                .and_then(|h| bodies.get(h))
                .map_or(Vector::ZERO, |b| b.velocity_at_point(contact.anchor1));
            let v2 = h2
                .and_then(|h| bodies.get(h))
                .map_or(Vector::ZERO, |b| b.velocity_at_point(contact.anchor2));
            let rel = v2 - v1;
            let tangential = rel - normal * rel.dot(normal);
            slip = slip.max(tangential.length());
        }
        *rigid.friction = self.coefficient(slip);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn static_below_threshold_kinetic_above() {
        // Guards the switch of Table 2's coefficients at the stick speed.
        let f = SlipFriction {
            static_friction: 0.3,
            kinetic_friction: 0.2,
            stick_speed_mps: 0.005,
        };
        assert_eq!(f.coefficient(0.0), 0.3);
        assert_eq!(f.coefficient(0.004), 0.3);
        assert_eq!(f.coefficient(0.006), 0.2);
    }
}
