//! DIAGNOSTIC (not committed): ramp humanoid20 to a pose and hold it under physics.
use driver::bus::physics::{PhysicsOptions, PhysicsRig};
use glam::{Mat3, Vec3};
use retarget::rig::Rig;
fn main() {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    // A telemetry CSV: replay its cmd columns.
    let script: Option<Vec<(f64, Vec<f32>)>> =
        argv.first().filter(|a| a.ends_with(".csv")).map(|path| {
            let text = std::fs::read_to_string(path).unwrap();
            let mut lines = text.lines();
            let head: Vec<&str> = lines.next().unwrap().split(',').collect();
            let cols: Vec<usize> = head
                .iter()
                .enumerate()
                .filter(|(_, h)| h.starts_with("cmd:"))
                .map(|(i, _)| i)
                .collect();
            lines
                .map(|l| {
                    let v: Vec<&str> = l.split(',').collect();
                    (
                        v[0].parse().unwrap(),
                        cols.iter().map(|c| v[*c].parse().unwrap()).collect(),
                    )
                })
                .collect()
        });
    let args: Vec<f32> = if script.is_some() {
        vec![0.0; 20]
    } else {
        argv.iter().map(|a| a.parse().unwrap()).collect()
    };
    let legs_from: Option<usize> = std::env::var("FREEZE_LEGS_AT")
        .ok()
        .map(|s| s.parse().unwrap());
    let arms_from: Option<usize> = std::env::var("FREEZE_ARMS_AT")
        .ok()
        .map(|s| s.parse().unwrap());
    let rig = Rig::open("humanoid20").unwrap();
    let gain: f32 = std::env::var("GAIN")
        .ok()
        .map(|s| s.parse().unwrap())
        .unwrap_or(4.0);
    let ramp: f64 = std::env::var("RAMP")
        .ok()
        .map(|s| s.parse().unwrap())
        .unwrap_or(1.0);
    let opts = PhysicsOptions {
        position_p_gain: gain * 640.0,
        ..PhysicsOptions::default()
    };
    let mut p = PhysicsRig::new(&rig, opts).unwrap();
    let rest = rig.rest_pose_deg();
    p.set_torque(true);
    let n = rig.servos.len();
    let links = n + 1;
    let mut t = 0.0;
    let mut q = vec![0.0; n];
    while t < std::env::var("T")
        .ok()
        .map(|s| s.parse().unwrap())
        .unwrap_or(6.0)
    {
        t += 0.01;
        let a = (t / ramp).min(1.0) as f32;
        let goal: Vec<f32> = if let Some(sc) = &script {
            let k = sc
                .iter()
                .position(|(ts, _)| *ts > t)
                .unwrap_or(sc.len())
                .saturating_sub(1);
            let mut g = sc[k].1.clone();
            if let Some(f) = legs_from {
                if k > f {
                    for i in 8..20 {
                        g[i] = sc[f].1[i];
                    }
                }
            }
            if let Some(f) = arms_from {
                if k > f {
                    for i in 0..8 {
                        g[i] = sc[f].1[i];
                    }
                }
            }
            if let Ok(b) = std::env::var("BLEND") {
                let b: f64 = b.parse().unwrap();
                if t < b {
                    let x = t / b;
                    let w = (x * x * (3.0 - 2.0 * x)) as f32;
                    for v in g.iter_mut() {
                        *v *= w;
                    }
                }
            }
            if std::env::var("ZERO_ROLL").is_ok() {
                for i in [9usize, 13, 15, 19] {
                    g[i] = 0.0;
                }
            }
            g
        } else {
            rest.iter()
                .zip(&args)
                .map(|(r, g)| r + (g - r) * a)
                .collect()
        };
        p.set_goals_deg(&goal);
        p.step_to(t);
        if ((t * 100.0).round() as i64)
            % std::env::var("EVERY")
                .ok()
                .map(|s| s.parse::<i64>().unwrap())
                .unwrap_or(20)
            == 0
        {
            let st = p.state();
            let com = p.engine_com();
            let (mut rot, mut pos) = (vec![Mat3::IDENTITY; links], vec![Vec3::ZERO; links]);
            p.link_poses(&mut rot, &mut pos);
            let mut s = String::new();
            for so in &p.body().soles {
                let c: Vec<Vec3> = so
                    .corners()
                    .iter()
                    .map(|c| pos[so.link] + rot[so.link] * *c)
                    .collect();
                let (minx, maxx) = c
                    .iter()
                    .fold((9.0f32, -9.0f32), |m, v| (m.0.min(v.x), m.1.max(v.x)));
                let (minz, maxz) = c
                    .iter()
                    .fold((9.0f32, -9.0f32), |m, v| (m.0.min(v.z), m.1.max(v.z)));
                let ys: Vec<String> = c.iter().map(|v| format!("{:.1}", v.y * 1000.0)).collect();
                s += &format!(
                    " sole x[{:.0},{:.0}] z[{:.0},{:.0}] y[{}]",
                    minx * 1e3,
                    maxx * 1e3,
                    minz * 1e3,
                    maxz * 1e3,
                    ys.join(" ")
                );
            }
            p.joint_angles_deg(&mut q);
            let err: f32 = q
                .iter()
                .zip(&goal)
                .map(|(a, g)| (a - g).abs())
                .fold(0.0, f32::max);
            let legs: Vec<String> = [9usize, 10, 11, 12, 13]
                .iter()
                .map(|&i| format!("{:.1}/{:.1}", goal[i], q[i]))
                .collect();
            s = format!(" legs {}", legs.join(" ")) + &s;
            println!(
                "{:.2} tilt {:5.2} h {:.3} com x {:6.1} z {:6.1} maxerr {:4.1}{}",
                t,
                st.trunk_tilt_deg,
                st.base_height_m,
                com.x * 1e3,
                com.z * 1e3,
                err,
                s
            );
        }
    }
    println!("{:?}", p.physics_summary());
}
