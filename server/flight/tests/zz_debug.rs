mod common;

use jc_flight::flight::trimmed_plant;
use jc_flight::jets::JetModel;
use jc_flight::mpc::controller::{Measurement, Mpc, MpcConfig};
use jc_flight::mpc::model::{NS, idx};
use jc_flight::mpc::problem::x_offset;
use jc_flight::mpc::weights::WeightMultipliers;
use jc_flight::plant::{ARM_JOINTS, JetDrive, Plant};
use jc_flight::qp::{ClarabelQp, ClarabelQpSettings};
use nalgebra::SVector;

fn meas(plant: &mut Plant, t: &[f64; 4], home: &[f64]) -> Measurement {
    let m = plant.operating_point(t).unwrap();
    let mut rpy = m.op.rpy;
    if std::env::var("AVG2").is_ok() {
        let mut h = nalgebra::Vector3::zeros();
        for k in 0..plant.model.n_joints {
            let dq = plant.joint_position(k) - home[k];
            for r in 0..3 {
                h[r] += plant.data.centroidal_matrix[(3 + r, jc_dynamics::JOINT_V_OFFSET + k)] * dq;
            }
        }
        let dth_w = plant.data.centroidal_inertia.try_inverse().unwrap() * h;
        let dth_b = m.op.rotation.transpose() * dth_w;
        rpy += jc_flight::mpc::model::rpy_rate_from_body_rate(&rpy) * dth_b;
    }
    Measurement {
        time_s: plant.time_s,
        com_m: m.com_m,
        linear_momentum_body: m.linear_momentum_body,
        rpy,
        angular_momentum_body: m.angular_momentum_body,
        jets: plant.jets,
        arm_joints_rad: m.arm_joints_rad,
        alpha_g: 1.0,
        op: m.op,
    }
}

#[test]
fn debug_hover() {
    let dur: f64 = std::env::var("DUR")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5.0);
    let robot = common::reference_robot();
    let track = common::hover_track(dur);
    let (mut plant, trim) = trimmed_plant(&robot).unwrap();
    let jm = JetModel::lab();
    let thr = trim.map(|t| jm.steady_throttle_pct(t).unwrap());
    plant.drive = JetDrive::Throttle(thr);
    let mut lo = SVector::<f64, NS>::zeros();
    let mut hi = SVector::<f64, NS>::zeros();
    for (c, n) in ARM_JOINTS.iter().enumerate() {
        let l = robot.joints[robot.joint_index(n).unwrap()].limits.unwrap();
        lo[c] = l.lower_rad;
        hi[c] = l.upper_rad;
    }
    let cfg = MpcConfig {
        period_s: 0.005,
        weights: WeightMultipliers::default(),
        arm_lower_rad: lo,
        arm_upper_rad: hi,
    };
    let plant_home: Vec<f64> = (0..plant.model.n_joints)
        .map(|k| plant.joint_position(k))
        .collect();
    let start = meas(&mut plant, &trim, &plant_home);
    let mut mpc = Mpc::new(
        cfg,
        ClarabelQp::new(ClarabelQpSettings::default()),
        &start,
        thr,
    )
    .unwrap();
    let com0 = start.com_m;
    eprintln!("joints {:?}", plant.model.joint_names);
    let ticks = (dur / 0.005) as usize;
    for tick in 0..ticks {
        let th = plant.thrusts_n();
        let m = meas(&mut plant, &th, &plant_home);
        let rep = mpc.tick(&m, &track);
        let cmd = *mpc.commands();
        for (c, &k) in plant.arm_joint_indices().clone().iter().enumerate() {
            plant.joint_targets[k] = cmd.arm_joint_targets_rad[c];
        }
        plant.drive = JetDrive::Throttle(cmd.throttle_pct);
        if std::env::var("OMEGA").is_ok() && tick % 4 == 0 && m.time_s > 2.0 && m.time_s < 2.3 {
            let mut h = nalgebra::Vector3::zeros();
            for k in 0..plant.model.n_joints {
                let dq = plant.v[jc_dynamics::JOINT_V_OFFSET + k];
                for r in 0..3 {
                    h[r] +=
                        plant.data.centroidal_matrix[(3 + r, jc_dynamics::JOINT_V_OFFSET + k)] * dq;
                }
            }
            let rt = m.op.rotation.transpose();
            let chest = plant.model.frame_index("chest").unwrap();
            let mut jf = nalgebra::DMatrix::zeros(6, plant.model.nv);
            jc_dynamics::frame_jacobian(
                &plant.model,
                &plant.data,
                chest,
                jc_dynamics::ReferenceFrame::LocalWorldAligned,
                &mut jf,
            )
            .unwrap();
            let mut wrel = nalgebra::Vector3::zeros();
            for k in 0..plant.model.n_joints {
                for r in 0..3 {
                    wrel[r] += jf[(3 + r, jc_dynamics::JOINT_V_OFFSET + k)]
                        * plant.v[jc_dynamics::JOINT_V_OFFSET + k];
                }
            }
            let internal = -(m.op.inertia_body.try_inverse().unwrap() * (rt * h)) + rt * wrel;
            let avg = m.op.inertia_body.try_inverse().unwrap() * m.angular_momentum_body;
            eprintln!(
                "W t={:.3} omegaB={:+.4?} avg={:+.4?} internal={:+.4?} sum={:+.4?}",
                m.time_s,
                m.op.omega_body.as_slice(),
                avg.as_slice(),
                internal.as_slice(),
                (avg + internal).as_slice()
            );
        }
        let lo_t: f64 = std::env::var("T0")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(99.0);
        if m.time_s >= lo_t && m.time_s < lo_t + 0.4 {
            let tp = plant
                .model
                .joint_names
                .iter()
                .position(|x| x == "torso_pitch")
                .unwrap();
            let z = mpc.solution();
            let ds1 = z[jc_flight::mpc::problem::ds_offset(1)];
            let ds7 = z[jc_flight::mpc::problem::ds_offset(7)];
            eprintln!(
                "F t={:.3} thr_tick={} hip={:+.4} torso={:+.4} sp_cmd={:+.4} sp_meas={:+.4} ds1={:+.4} ds7={:+.4} k_y={:+.3} l_x={:+.3} l_z={:+.3} ex={:+.4} ez={:+.4} pitch_avg={:+.4} thr0={:.2} thr2={:.2} v0pred={:.3}",
                m.time_s,
                rep.throttle_tick as u8,
                plant.joint_position(0) - plant_home[0],
                plant.joint_position(tp) - plant_home[tp],
                cmd.arm_joint_targets_rad[0] - start.arm_joints_rad[0],
                m.arm_joints_rad[0] - start.arm_joints_rad[0],
                ds1,
                ds7,
                m.angular_momentum_body.y,
                m.linear_momentum_body.x,
                m.linear_momentum_body.z,
                (m.com_m - com0).x,
                (m.com_m - com0).z,
                m.rpy.y - start.rpy.y,
                cmd.throttle_pct[0],
                cmd.throttle_pct[2],
                z[jc_flight::mpc::problem::v_offset(0)]
            );
        }
        if tick % 10 == 0 {
            let z = mpc.solution();
            let e = m.com_m - com0;
            eprintln!(
                "t={:.3} torso=[{:+.4} {:+.4}] {:?} e=[{:+.4} {:+.4} {:+.4}] rpy-ref=[{:+.4} {:+.4} {:+.4}] k=[{:+.3} {:+.3} {:+.3}] l=[{:+.3} {:+.3} {:+.3}] sp_cmd-s0={:+.4} sp_meas-s0={:+.4} lsr={:+.4} thr=[{:.2} {:.2} {:.2} {:.2}] T=[{:.1} {:.1} {:.1} {:.1}] predT1={:.1}",
                m.time_s,
                plant.joint_position(0) - plant_home[0],
                plant.joint_position(1) - plant_home[1],
                rep.status,
                e.x,
                e.y,
                e.z,
                m.rpy.x - start.rpy.x,
                m.rpy.y - start.rpy.y,
                m.rpy.z - start.rpy.z,
                m.angular_momentum_body.x,
                m.angular_momentum_body.y,
                m.angular_momentum_body.z,
                m.linear_momentum_body.x,
                m.linear_momentum_body.y,
                m.linear_momentum_body.z,
                cmd.arm_joint_targets_rad[0] - start.arm_joints_rad[0],
                m.arm_joints_rad[0] - start.arm_joints_rad[0],
                cmd.arm_joint_targets_rad[1] - start.arm_joints_rad[1],
                cmd.throttle_pct[0],
                cmd.throttle_pct[1],
                cmd.throttle_pct[2],
                cmd.throttle_pct[3],
                th[0],
                th[1],
                th[2],
                th[3],
                z[x_offset(1) + idx::THRUST]
            );
        }
        for _ in 0..5 {
            plant.step().unwrap();
        }
    }
}

#[test]
fn debug_internal_mode() {
    let robot = common::reference_robot();
    let (mut plant, trim) = trimmed_plant(&robot).unwrap();
    let home: Vec<f64> = (0..plant.model.n_joints)
        .map(|k| plant.joint_position(k))
        .collect();
    let hp = plant
        .model
        .joint_names
        .iter()
        .position(|n| n == "l_hip_pitch")
        .unwrap();
    let hp2 = plant
        .model
        .joint_names
        .iter()
        .position(|n| n == "r_hip_pitch")
        .unwrap();
    plant.v[jc_dynamics::JOINT_V_OFFSET + hp] = 0.5;
    plant.v[jc_dynamics::JOINT_V_OFFSET + hp2] = 0.5;
    let r0 = meas(&mut plant, &trim, &home).rpy;
    for i in 0..300 {
        if i % 10 == 0 {
            let m = plant.operating_point(&trim).unwrap();
            let mut h = nalgebra::Vector3::zeros();
            for k in 0..plant.model.n_joints {
                let dq = plant.joint_position(k) - home[k];
                for r in 0..3 {
                    h[r] +=
                        plant.data.centroidal_matrix[(3 + r, jc_dynamics::JOINT_V_OFFSET + k)] * dq;
                }
            }
            let dth_b = m.op.rotation.transpose()
                * plant.data.centroidal_inertia.try_inverse().unwrap()
                * h;
            let corr = jc_flight::mpc::model::rpy_rate_from_body_rate(&m.op.rpy) * dth_b;
            eprintln!(
                "i={i} hip={:+.4} chest_rpy={:+.5?} corr={:+.5?} k={:+.4?}",
                plant.joint_position(hp) - home[hp],
                (m.op.rpy - r0).as_slice(),
                corr.as_slice(),
                m.angular_momentum_body.as_slice()
            );
        }
        plant.step().unwrap();
    }
}

#[test]
fn debug_open_loop_modes() {
    let robot = common::reference_robot();
    let (mut plant, _trim) = trimmed_plant(&robot).unwrap();
    let home: Vec<f64> = (0..plant.model.n_joints)
        .map(|k| plant.joint_position(k))
        .collect();
    let names = plant.model.joint_names.clone();
    let idx = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (tp, hp, sp, kn) = (
        idx("torso_pitch"),
        idx("l_hip_pitch"),
        idx("l_shoulder_pitch"),
        idx("l_knee"),
    );
    for i in 0..4000 {
        if i % 50 == 0 {
            let mx = (7..plant.v.len())
                .map(|k| plant.v[k].abs())
                .fold(0.0, f64::max);
            eprintln!(
                "OL t={:.3} torso_p={:+.5} hip_p={:+.5} sh_p={:+.5} knee={:+.5} max|qd|={:.4}",
                plant.time_s,
                plant.joint_position(tp) - home[tp],
                plant.joint_position(hp) - home[hp],
                plant.joint_position(sp) - home[sp],
                plant.joint_position(kn) - home[kn],
                mx
            );
        }
        plant.step().unwrap();
    }
}
