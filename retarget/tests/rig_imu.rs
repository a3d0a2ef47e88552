//! The rig's gyro (`[imu]`): what the file says, how raw rates become the trunk's angular
//! velocity and back, and the mistakes a rig file can make.

use glam::Vec3;
use retarget::rig::Rig;
use std::path::Path;

fn humanoid_text() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs/humanoid20.toml"),
    )
    .unwrap()
}

fn parse(text: &str) -> Result<Rig, String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/rigs");
    Rig::from_toml_str(text, &dir, Path::new("h.toml")).map_err(|e| e.to_string())
}

#[test]
fn humanoid20_has_a_gyro_at_id_200_along_its_trunk_axes() {
    let rig = Rig::open("humanoid20").unwrap();
    let imu = rig.imu.unwrap();
    assert_eq!((imu.id, imu.gyro_address), (200, 32));
    assert_eq!(imu.axes, [Vec3::X, Vec3::Y, Vec3::Z]);
    assert!((imu.damping_s - 0.05).abs() < 1e-6);
    // The puppet hangs on a stand: no gyro.
    assert!(Rig::open("puppet").unwrap().imu.is_none());
}

#[test]
fn raw_rates_and_the_trunk_rate_convert_both_ways_through_the_mounting() {
    // A board mounted turned: its x along the trunk's z, its y along −x, its z along −y.
    let text = humanoid_text().replacen(
        "axes = [\"x\", \"y\", \"z\"]",
        "axes = [\"z\", \"-x\", \"-y\"]",
        1,
    );
    let imu = parse(&text).unwrap().imu.unwrap();
    let w = Vec3::new(0.5, -1.0, 2.0);
    let raw = imu.raw_from_rate(w);
    // Sensor x reads the trunk's z rate, in units of 0.061 °/s.
    let unit = 0.061f32.to_radians();
    assert_eq!(raw[0], (2.0 / unit).round() as i16);
    assert_eq!(raw[1], (-0.5 / unit).round() as i16);
    assert_eq!(raw[2], (1.0 / unit).round() as i16);
    let back = imu.rate_from_raw(raw);
    assert!((back - w).length() < unit, "{back} vs {w}");
    // Saturates at the registers' range, never wraps.
    let raw = imu.raw_from_rate(Vec3::new(0.0, 0.0, 1e6));
    assert_eq!(raw[0], i16::MAX);
}

#[test]
fn a_bad_imu_table_is_one_error_naming_the_field() {
    let text = humanoid_text();
    let cases = [
        ("id = 200", "id = 0", "imu.id: 0 is outside 1..=252"),
        ("id = 200", "id = 3", "id 3 is the imu's too"),
        (
            "gyro_dps_per_unit = 0.061",
            "gyro_dps_per_unit = -1",
            "imu.gyro_dps_per_unit: -1 must be a positive number",
        ),
        (
            "axes = [\"x\", \"y\", \"z\"]",
            "axes = [\"x\", \"x\", \"z\"]",
            "imu.axes: the three sensor axes must point along three different base axes",
        ),
        (
            "axes = [\"x\", \"y\", \"z\"]",
            "axes = [\"x\", \"up\", \"z\"]",
            "imu.axes: `up` is not an axis",
        ),
        (
            "damping_s = 0.05",
            "damping_s = 2",
            "imu.damping_s: 2 is outside 0..=0.5",
        ),
    ];
    for (from, to, want) in cases {
        assert!(text.contains(from), "{from}");
        let e = parse(&text.replacen(from, to, 1)).unwrap_err();
        assert!(e.contains(want), "{to}: {e}");
        assert!(e.starts_with("h.toml"), "{e}");
    }
    // Damping 0 is allowed: a gyro read but not used.
    let rig = parse(&text.replacen("damping_s = 0.05", "damping_s = 0", 1)).unwrap();
    assert!(retarget::stabilizer::GyroDamping::for_rig(&rig).is_none());
}
