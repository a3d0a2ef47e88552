//! The simulated rig: emulated XL430-W250 servos speaking real Protocol 2.0 bytes.
//!
//! [`device::SimDevice`] is the bus (servos + faults + timing); [`pty`] serves it on a
//! pseudo-terminal so any Dynamixel client can connect, and
//! [`crate::bus::sim_bus::SimBus`] drives it in-process.

pub mod control_table;
pub mod device;
pub mod faults;
pub mod plant;
pub mod pty;
pub mod servo;

pub use device::{DeviceStats, Reply, SimDevice, SimError};
pub use faults::{FaultSpec, FaultSpecError};
pub use plant::{PhysicsSummary, Plant, MAX_PLANT_COLUMNS};
pub use servo::{SimServo, SimServoConfig};

use retarget::rig::{Controller, Drive, FaultPolicy, JointGeometry, Rig, Servo};

/// A rig of `n` XL430-W250 servos, ids 1..=n, named `servo_1`…, ±90° each, 300 °/s and
/// 3000 °/s²: the standard rig of tests, benchmarks and demos without a rig file.
pub fn xl430_rig(n: usize) -> Rig {
    let servos = (1..=n)
        .map(|i| Servo {
            id: i as u8,
            name: format!("servo_{i}"),
            controller: Controller::Dynamixel {
                model: "XL430-W250".into(),
                ticks_per_rev: 4096,
                center_ticks: 2048,
            },
            zero_offset_deg: 0.0,
            direction: 1.0,
            min_deg: -90.0,
            max_deg: 90.0,
            max_vel_deg_s: 300.0,
            max_acc_deg_s2: 3000.0,
            drive: Drive::None,
            geometry: JointGeometry::default(),
        })
        .collect();
    let mut poses = std::collections::BTreeMap::new();
    poses.insert("rest".to_string(), vec![0.0; n]);
    Rig {
        name: format!("xl430x{n}"),
        servos,
        actuator_latency_ms: 0.0,
        on_fault: FaultPolicy::Drop,
        poses,
        source: std::path::PathBuf::from(format!("<built-in xl430x{n}>")),
        urdf: None,
        ..Rig::default()
    }
}

/// A shared handle on a simulated device (the in-process bus, the PTY server and tests
/// inspect it).
pub type SharedDevice = std::sync::Arc<std::sync::Mutex<SimDevice>>;

/// Locks a shared device; a poisoned lock (a panicking test thread) still yields the data.
pub fn lock(d: &SharedDevice) -> std::sync::MutexGuard<'_, SimDevice> {
    d.lock().unwrap_or_else(|p| p.into_inner())
}
