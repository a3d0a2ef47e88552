//! The servo as a torque-limited position loop: what an XL430 in position mode does
//! with its goal, as a DC motor with a proportional controller.
//!
//! The controller's output is the PWM duty `u = clamp(e / e_sat, −1, 1)` for a position
//! error `e`; the motor then gives `τ = τ_stall · (u − ω / ω_no_load)`: full duty against a
//! stalled horn is the stall torque, full duty with no load runs at the no-load speed.
//! `e_sat` comes from the Position P Gain: the X series computes `PWM = KPP · e_ticks`
//! with `KPP = gain / 128` and saturates at PWM 885, so the factory gain 640 saturates at
//! 177 ticks (15.6°) — a compliant servo, as the real one is.
//!
//! In the rigid-body engine this is a joint motor with stiffness `τ_stall / e_sat`
//! towards `q + clamp(e, ±e_sat)` and damping `τ_stall / ω_no_load` towards zero speed
//! (both implicit, so the 1 kHz substep stays stable), its force capped at twice the
//! stall torque (full duty braking against a back-driven motor).

use retarget::Actuator;

pub use retarget::body::{FACTORY_POSITION_P_GAIN, FULL_PWM};
/// The gain the physics rig runs every servo at by default: 4 × factory (saturation at
/// 44 ticks, 3.9°; 20.6 N·m/rad for an XL430). At the factory gain the ankles' 2 × 5.2
/// N·m/rad is less than the 12.5 N·m/rad gravity stiffness of humanoid20 standing (its
/// centre of mass 0.36 m over the ankles): it sags over and falls within 2 s; 2 × the
/// factory gain still falls; 4 × stands. Balance assumes the same gain
/// ([`retarget::body::POSITION_P_GAIN`]).
pub const LEG_POSITION_P_GAIN: f32 = retarget::body::POSITION_P_GAIN;
/// Viscous friction of the gear train with torque off (N·m·s/rad).
const FREE_DAMPING: f32 = 0.01;
/// Coulomb-ish drag of the gear train with torque off (N·m): the most the joint resists.
const FREE_MAX_TORQUE: f32 = 0.05;

/// One servo's motor and controller constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoMotor {
    /// Stall torque (N·m).
    pub stall_torque_nm: f32,
    /// No-load speed (rad/s).
    pub no_load_rad_s: f32,
    /// Position error at which the controller reaches full duty (rad).
    pub saturation_rad: f32,
}

/// What the joint motor is asked for in one substep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorCommand {
    /// Target position (rad).
    pub target_rad: f32,
    /// Stiffness (N·m/rad).
    pub stiffness: f32,
    /// Damping (N·m·s/rad).
    pub damping: f32,
    /// Torque cap (N·m).
    pub max_torque_nm: f32,
    /// Whether the controller is at full duty.
    pub saturated: bool,
}

impl ServoMotor {
    /// The motor of `actuator` under a controller with Position P Gain `p_gain` on a
    /// 4096-tick encoder.
    pub fn new(actuator: Actuator, p_gain: f32) -> ServoMotor {
        ServoMotor {
            stall_torque_nm: actuator.stall_torque_nm,
            no_load_rad_s: actuator.no_load_speed_deg_s.to_radians(),
            saturation_rad: Actuator::saturation_rad(p_gain),
        }
    }

    /// The joint motor's command for goal `goal_rad` at position `q_rad`, torque on or off.
    pub fn command(&self, goal_rad: f32, q_rad: f32, torque_on: bool) -> MotorCommand {
        if !torque_on {
            return MotorCommand {
                target_rad: q_rad,
                stiffness: 0.0,
                damping: FREE_DAMPING,
                max_torque_nm: FREE_MAX_TORQUE,
                saturated: false,
            };
        }
        let e = goal_rad - q_rad;
        let saturated = e.abs() >= self.saturation_rad;
        let e = e.clamp(-self.saturation_rad, self.saturation_rad);
        MotorCommand {
            target_rad: q_rad + e,
            stiffness: self.stall_torque_nm / self.saturation_rad,
            damping: self.stall_torque_nm / self.no_load_rad_s,
            max_torque_nm: 2.0 * self.stall_torque_nm,
            saturated,
        }
    }

    /// The torque the motor model gives for a command at speed `omega` (N·m), as the
    /// engine's implicit motor would at the start of the substep (for the load reading).
    pub fn torque(&self, cmd: &MotorCommand, q_rad: f32, omega: f32) -> f32 {
        (cmd.stiffness * (cmd.target_rad - q_rad) - cmd.damping * omega)
            .clamp(-cmd.max_torque_nm, cmd.max_torque_nm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xl430() -> ServoMotor {
        ServoMotor::new(
            Actuator::for_model("XL430-W250").unwrap_or(Actuator {
                stall_torque_nm: 1.4,
                no_load_speed_deg_s: 342.0,
            }),
            FACTORY_POSITION_P_GAIN,
        )
    }

    #[test]
    fn factory_gain_saturates_at_177_ticks() {
        let m = xl430();
        assert!((m.saturation_rad.to_degrees() - 177.0 * 360.0 / 4096.0).abs() < 0.01);
    }

    #[test]
    fn stall_torque_at_full_duty_and_zero_at_no_load_speed() {
        let m = xl430();
        let c = m.command(1.0, 0.0, true);
        assert!(c.saturated);
        assert!((m.torque(&c, 0.0, 0.0) - 1.4).abs() < 1e-5);
        assert!(m.torque(&c, 0.0, m.no_load_rad_s).abs() < 1e-5);
        // Inside the linear band: proportional.
        let c = m.command(m.saturation_rad / 2.0, 0.0, true);
        assert!(!c.saturated);
        assert!((m.torque(&c, 0.0, 0.0) - 0.7).abs() < 1e-5);
        // Torque off: only the gear drag.
        let c = m.command(1.0, 0.0, false);
        assert!(m.torque(&c, 0.0, 10.0).abs() <= 0.05 + 1e-6);
    }
}
