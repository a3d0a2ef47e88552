//! One simulated XL430-W250: its control table and position dynamics.
//!
//! In position mode the servo drives Present Position toward Goal Position with a
//! trapezoidal profile: acceleration from Profile Acceleration (0 = unlimited), cruise
//! speed from Profile Velocity (0 = the servo's maximum), both capped by the Velocity
//! Limit and the motor's no-load speed. A servo given a response lag
//! ([`SimServoConfig::response_lag_s`], the rig's declared actuator latency) follows its
//! goal through a first-order lag of that time constant, so a moving goal is tracked
//! that much late, as the rig's servos are (and as the output loop, commanding ahead by
//! the same latency, expects). An optional obstacle (the `stall` fault) blocks
//! motion at one position; pushing against it for [`STALL_OVERLOAD_S`] raises the
//! overload hardware error, which turns torque off until a reboot, as the real servo does.

use super::control_table::{
    addr, hardware_error, item_at, ControlTable, ACCELERATION_UNIT_TICKS_S2, VELOCITY_UNIT_TICKS_S,
};

/// The motor's no-load speed at 11.1 V: 57 rpm, in Profile Velocity units (0.229 rpm).
pub const MAX_SPEED_UNITS: f64 = 57.0 / 0.229;
/// How long the servo may push against an obstacle before it reports overload.
pub const STALL_OVERLOAD_S: f64 = 0.5;
/// Integration step of the dynamics.
const STEP_S: f64 = 0.001;

/// Initial set-up of one simulated servo.
#[derive(Debug, Clone, PartialEq)]
pub struct SimServoConfig {
    /// Bus id (1..=252).
    pub id: u8,
    /// Min Position Limit written into EEPROM (ticks).
    pub min_ticks: i32,
    /// Max Position Limit written into EEPROM (ticks).
    pub max_ticks: i32,
    /// Where the horn is at power-up (ticks).
    pub initial_ticks: i32,
    /// Time constant of the horn's first-order lag behind its goal (s; 0 = none).
    pub response_lag_s: f64,
}

impl SimServoConfig {
    /// A servo with the full 0..4095 range, resting at the centre.
    pub fn centred(id: u8) -> Self {
        Self {
            id,
            min_ticks: 0,
            max_ticks: 4095,
            initial_ticks: 2048,
            response_lag_s: 0.0,
        }
    }
}

/// One simulated servo.
#[derive(Debug, Clone)]
pub struct SimServo {
    table: ControlTable,
    pos_ticks: f64,
    vel_ticks_s: f64,
    last_s: f64,
    stall_at_ticks: Option<f64>,
    stalled_for_s: f64,
    registered: Option<(u16, Vec<u8>)>,
    /// See [`SimServoConfig::response_lag_s`].
    lag_s: f64,
    /// The goal after the response lag (ticks): what the profile drives toward.
    lagged_goal: f64,
}

impl SimServo {
    /// A servo as configured, with its clock starting at `now_s`.
    pub fn new(cfg: &SimServoConfig, now_s: f64) -> Self {
        let mut table = ControlTable::factory();
        table.set_at(addr::ID, i64::from(cfg.id));
        table.set_at(addr::MIN_POSITION_LIMIT, i64::from(cfg.min_ticks));
        table.set_at(addr::MAX_POSITION_LIMIT, i64::from(cfg.max_ticks));
        let mut s = Self {
            table,
            pos_ticks: f64::from(cfg.initial_ticks),
            vel_ticks_s: 0.0,
            last_s: now_s,
            stall_at_ticks: None,
            stalled_for_s: 0.0,
            registered: None,
            lag_s: if cfg.response_lag_s.is_finite() {
                cfg.response_lag_s.max(0.0)
            } else {
                0.0
            },
            lagged_goal: f64::from(cfg.initial_ticks),
        };
        s.table
            .set_at(addr::GOAL_POSITION, i64::from(cfg.initial_ticks));
        s.publish();
        s
    }

    /// The servo's current bus id.
    pub fn id(&self) -> u8 {
        self.table.get_at(addr::ID) as u8
    }

    /// The control table.
    pub fn table(&self) -> &ControlTable {
        &self.table
    }

    /// Mutable control table (the device applies validated writes through this).
    pub fn table_mut(&mut self) -> &mut ControlTable {
        &mut self.table
    }

    /// Position in ticks (unrounded).
    pub fn position_ticks(&self) -> f64 {
        self.pos_ticks
    }

    /// Goal Position in ticks.
    pub fn goal_ticks(&self) -> i64 {
        self.table.get_at(addr::GOAL_POSITION)
    }

    /// Torque Enable.
    pub fn torque_enabled(&self) -> bool {
        self.table.get_at(addr::TORQUE_ENABLE) == 1
    }

    /// Hardware Error Status.
    pub fn hardware_error(&self) -> u8 {
        self.table.get_at(addr::HARDWARE_ERROR_STATUS) as u8
    }

    /// Return Delay Time in seconds (item 9, units of 2 µs).
    pub fn return_delay_s(&self) -> f64 {
        self.table.get_at(addr::RETURN_DELAY_TIME) as f64 * 2e-6
    }

    /// Sets the horn's state from a [`super::plant::Plant`] at `now_s`: position (ticks),
    /// velocity (ticks/s) and load (0.1 % of stall torque, signed), then publishes it.
    pub fn set_state_from_plant(
        &mut self,
        pos_ticks: f64,
        vel_ticks_s: f64,
        load_permille: i64,
        now_s: f64,
    ) {
        self.pos_ticks = pos_ticks;
        self.vel_ticks_s = vel_ticks_s;
        self.last_s = now_s;
        self.publish();
        self.table
            .set_at(addr::PRESENT_LOAD, load_permille.clamp(-1000, 1000));
    }

    /// Puts an obstacle at `ticks` (or removes it).
    pub fn set_stall(&mut self, ticks: Option<i32>) {
        self.stall_at_ticks = ticks.map(f64::from);
    }

    /// A write registered by Reg Write, waiting for Action.
    pub fn registered(&self) -> Option<&(u16, Vec<u8>)> {
        self.registered.as_ref()
    }

    /// Stores (or clears) the registered write and the Registered Instruction flag.
    pub fn set_registered(&mut self, w: Option<(u16, Vec<u8>)>) {
        self.table
            .set_at(addr::REGISTERED_INSTRUCTION, i64::from(w.is_some()));
        self.registered = w;
    }

    /// Turns torque on or off; on, the goal becomes the present position so the servo
    /// holds still (as the XL430 does). Refused while a hardware error is latched.
    pub fn set_torque(&mut self, on: bool) {
        if on && self.hardware_error() != 0 {
            return;
        }
        if on && !self.torque_enabled() {
            self.table
                .set_at(addr::GOAL_POSITION, self.pos_ticks.round() as i64);
            self.lagged_goal = self.pos_ticks.round();
        }
        self.table.set_at(addr::TORQUE_ENABLE, i64::from(on));
        if !on {
            self.vel_ticks_s = 0.0;
        }
    }

    /// What a reboot does: RAM back to defaults, errors cleared, torque off, the goal at
    /// the present position.
    pub fn reboot(&mut self) {
        self.table.reset_ram();
        self.registered = None;
        self.vel_ticks_s = 0.0;
        self.stalled_for_s = 0.0;
        self.table
            .set_at(addr::GOAL_POSITION, self.pos_ticks.round() as i64);
        self.lagged_goal = self.pos_ticks.round();
        self.publish();
    }

    /// Advances the dynamics to `now_s`.
    pub fn update(&mut self, now_s: f64) {
        let mut dt_total = now_s - self.last_s;
        if dt_total <= 0.0 {
            return;
        }
        self.last_s = now_s;
        // After a long jump of simulated time only the last few seconds matter: the
        // servo has long settled. Bounds the work per call.
        if dt_total > 5.0 {
            dt_total = 5.0;
        }
        while dt_total > 0.0 {
            let dt = dt_total.min(STEP_S);
            self.step(dt);
            dt_total -= dt;
        }
        self.publish();
    }

    fn limits(&self) -> (f64, f64) {
        let profile_v = self.table.get_at(addr::PROFILE_VELOCITY) as f64;
        let limit_v = self.table.get_at(addr::VELOCITY_LIMIT) as f64;
        let mut v_units = MAX_SPEED_UNITS.min(if limit_v > 0.0 { limit_v } else { f64::MAX });
        if profile_v > 0.0 {
            v_units = v_units.min(profile_v);
        }
        let profile_a = self.table.get_at(addr::PROFILE_ACCELERATION) as f64;
        let a = if profile_a > 0.0 {
            profile_a * ACCELERATION_UNIT_TICKS_S2
        } else {
            f64::INFINITY
        };
        (v_units * VELOCITY_UNIT_TICKS_S, a)
    }

    fn step(&mut self, dt: f64) {
        if !self.torque_enabled() {
            self.vel_ticks_s = 0.0;
            self.stalled_for_s = 0.0;
            return;
        }
        let goal = if self.lag_s > 0.0 {
            let target = self.goal_ticks() as f64;
            self.lagged_goal += (target - self.lagged_goal) * (1.0 - (-dt / self.lag_s).exp());
            self.lagged_goal
        } else {
            self.goal_ticks() as f64
        };
        let (vmax, amax) = self.limits();
        let err = goal - self.pos_ticks;
        // Fastest speed from which the servo can still stop at the goal.
        let brake = if amax.is_finite() {
            (2.0 * amax * err.abs()).sqrt()
        } else {
            f64::INFINITY
        };
        let v_des = err.signum() * vmax.min(brake).min(err.abs() / dt);
        let dv = if amax.is_finite() {
            (v_des - self.vel_ticks_s).clamp(-amax * dt, amax * dt)
        } else {
            v_des - self.vel_ticks_s
        };
        self.vel_ticks_s += dv;
        let mut next = self.pos_ticks + self.vel_ticks_s * dt;
        if (goal - next).signum() != err.signum() && err != 0.0 {
            next = goal;
            self.vel_ticks_s = 0.0;
        }
        if let Some(at) = self.stall_at_ticks {
            // Blocked when the goal lies beyond the obstacle and this step would reach it.
            let goal_side = (goal - at).signum();
            let pos_side = if (self.pos_ticks - at).abs() < 1e-9 {
                0.0
            } else {
                (self.pos_ticks - at).signum()
            };
            if goal != at && pos_side != goal_side && (next - at) * goal_side >= 0.0 {
                next = at;
                self.vel_ticks_s = 0.0;
                self.stalled_for_s += dt;
                if self.stalled_for_s >= STALL_OVERLOAD_S {
                    let e = self.hardware_error() | hardware_error::OVERLOAD;
                    self.table.set_at(addr::HARDWARE_ERROR_STATUS, i64::from(e));
                    self.table.set_at(addr::TORQUE_ENABLE, 0);
                }
            } else {
                self.stalled_for_s = 0.0;
            }
        }
        self.pos_ticks = next;
    }

    /// Writes the servo's state into its read-only items.
    fn publish(&mut self) {
        let vel_units = self.vel_ticks_s / VELOCITY_UNIT_TICKS_S;
        let threshold = self.table.get_at(24) as f64;
        let moving = vel_units.abs() > threshold.max(1.0)
            || (self.torque_enabled() && (self.goal_ticks() as f64 - self.pos_ticks).abs() > 1.0);
        self.table
            .set_at(addr::PRESENT_POSITION, self.pos_ticks.round() as i64);
        self.table
            .set_at(addr::PRESENT_VELOCITY, vel_units.round() as i64);
        self.table.set_at(addr::MOVING, i64::from(moving));
        let load = if self.stalled_for_s > 0.0 { 1000 } else { 0 };
        self.table.set_at(addr::PRESENT_LOAD, load);
        self.table
            .set_at(addr::REALTIME_TICK, ((self.last_s * 1000.0) as i64) % 32768);
        if let Some(it) = item_at(addr::MOVING_STATUS) {
            let in_position = !moving && self.torque_enabled();
            self.table.set_raw(it, i64::from(in_position));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn servo() -> SimServo {
        let mut s = SimServo::new(&SimServoConfig::centred(1), 0.0);
        s.set_torque(true);
        s
    }

    #[test]
    fn torque_off_servo_does_not_move() {
        let mut s = SimServo::new(&SimServoConfig::centred(1), 0.0);
        s.table_mut().set_at(addr::GOAL_POSITION, 3000);
        s.update(1.0);
        assert_eq!(s.table().get_at(addr::PRESENT_POSITION), 2048);
    }

    #[test]
    fn unlimited_profile_moves_at_the_no_load_speed() {
        let mut s = servo();
        s.table_mut().set_at(addr::GOAL_POSITION, 4000);
        s.update(0.1);
        // 57 rpm = 3891 ticks/s → about 389 ticks in 0.1 s.
        let moved = s.position_ticks() - 2048.0;
        assert!((moved - 389.1).abs() < 3.0, "moved {moved}");
        assert_eq!(s.table().get_at(addr::MOVING), 1);
        s.update(2.0);
        assert_eq!(s.table().get_at(addr::PRESENT_POSITION), 4000);
        assert_eq!(s.table().get_at(addr::MOVING), 0);
    }

    #[test]
    fn profile_velocity_and_acceleration_shape_the_move() {
        let mut s = servo();
        s.table_mut().set_at(addr::PROFILE_VELOCITY, 50); // 781 ticks/s
        s.table_mut().set_at(addr::PROFILE_ACCELERATION, 10); // 2441 ticks/s²
        s.table_mut().set_at(addr::GOAL_POSITION, 3048);
        s.update(0.1);
        // Still accelerating: x = a t² / 2 ≈ 12.2 ticks.
        let x = s.position_ticks() - 2048.0;
        assert!((x - 12.2).abs() < 1.5, "x {x}");
        s.update(1.0);
        let v = s.table().get_at(addr::PRESENT_VELOCITY);
        assert_eq!(v, 50, "cruising at the profile velocity");
        s.update(3.0);
        assert_eq!(s.table().get_at(addr::PRESENT_POSITION), 3048);
    }

    #[test]
    fn a_servo_with_a_response_lag_tracks_a_moving_goal_that_much_late() {
        let cfg = SimServoConfig {
            response_lag_s: 0.06,
            ..SimServoConfig::centred(1)
        };
        let mut lagged = SimServo::new(&cfg, 0.0);
        lagged.set_torque(true);
        let mut prompt = servo();
        // A goal ramping at 500 ticks/s, written every 10 ms, for 1 s.
        let goal_at = |t: f64| 2048.0 + 500.0 * t;
        for k in 1..=100 {
            let t = f64::from(k) * 0.01;
            for s in [&mut lagged, &mut prompt] {
                s.table_mut()
                    .set_at(addr::GOAL_POSITION, goal_at(t).round() as i64);
                s.update(t + 0.01);
            }
        }
        // How late each is behind the ramp: the prompt one by the writes' own staircase
        // (≤ 10 ms), the lagged one by 60 ms more.
        let late_s = |s: &SimServo| (goal_at(1.01) - s.position_ticks()) / 500.0;
        let (l, p) = (late_s(&lagged), late_s(&prompt));
        assert!(p.abs() <= 0.0105, "prompt servo {p} s late");
        assert!(
            (l - p - 0.06).abs() < 0.006,
            "lagged servo {l} s late, prompt {p} s"
        );
        // Once the goal stops, both reach it.
        for s in [&mut lagged, &mut prompt] {
            s.update(2.0);
            assert_eq!(s.table().get_at(addr::PRESENT_POSITION), 2548);
        }
    }

    #[test]
    fn pushing_into_an_obstacle_raises_overload_and_drops_torque() {
        let mut s = servo();
        s.set_stall(Some(2200));
        s.table_mut().set_at(addr::GOAL_POSITION, 2600);
        s.update(0.3);
        assert_eq!(s.table().get_at(addr::PRESENT_POSITION), 2200);
        assert_eq!(s.hardware_error(), 0);
        s.update(1.0);
        assert_eq!(s.hardware_error(), hardware_error::OVERLOAD);
        assert!(!s.torque_enabled());
        s.set_torque(true);
        assert!(!s.torque_enabled(), "torque stays off until reboot");
        s.reboot();
        assert_eq!(s.hardware_error(), 0);
        s.set_torque(true);
        assert!(s.torque_enabled());
    }
}
