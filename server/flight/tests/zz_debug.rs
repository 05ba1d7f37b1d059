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

fn meas(plant: &mut Plant, t: &[f64; 4]) -> Measurement {
    let m = plant.operating_point(t).unwrap();
    Measurement {
        time_s: plant.time_s, com_m: m.com_m, linear_momentum_body: m.linear_momentum_body, rpy: m.op.rpy,
        angular_momentum_body: m.angular_momentum_body, jets: plant.jets, arm_joints_rad: m.arm_joints_rad,
        alpha_g: 1.0, op: m.op,
    }
}

#[test]
fn debug_hover() {
    let dur: f64 = std::env::var("DUR").ok().and_then(|s| s.parse().ok()).unwrap_or(5.0);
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
        lo[c] = l.lower_rad; hi[c] = l.upper_rad;
    }
    let cfg = MpcConfig { period_s: 0.005, weights: WeightMultipliers::default(), arm_lower_rad: lo, arm_upper_rad: hi };
    let start = meas(&mut plant, &trim);
    let mut mpc = Mpc::new(cfg, ClarabelQp::new(ClarabelQpSettings::default()), &start, thr).unwrap();
    let com0 = start.com_m;
    let plant_home: Vec<f64> = (0..plant.model.n_joints).map(|k| plant.joint_position(k)).collect();
    eprintln!("joints {:?}", plant.model.joint_names);
    let ticks = (dur / 0.005) as usize;
    for tick in 0..ticks {
        let th = plant.thrusts_n();
        let m = meas(&mut plant, &th);
        let rep = mpc.tick(&m, &track);
        let cmd = *mpc.commands();
        for (c, &k) in plant.arm_joint_indices().clone().iter().enumerate() {
            plant.joint_targets[k] = cmd.arm_joint_targets_rad[c];
        }
        plant.drive = JetDrive::Throttle(cmd.throttle_pct);
        if tick % 10 == 0 || (m.time_s > 2.0 && m.time_s < 2.4) {
            let z = mpc.solution();
            let e = m.com_m - com0;
            eprintln!("t={:.3} torso=[{:+.4} {:+.4}] {:?} e=[{:+.4} {:+.4} {:+.4}] rpy-ref=[{:+.4} {:+.4} {:+.4}] k=[{:+.3} {:+.3} {:+.3}] l=[{:+.3} {:+.3} {:+.3}] sp_cmd-s0={:+.4} sp_meas-s0={:+.4} lsr={:+.4} thr=[{:.2} {:.2} {:.2} {:.2}] T=[{:.1} {:.1} {:.1} {:.1}] predT1={:.1}",
                m.time_s, plant.joint_position(0)-plant_home[0], plant.joint_position(1)-plant_home[1], rep.status, e.x, e.y, e.z,
                m.rpy.x - start.rpy.x, m.rpy.y - start.rpy.y, m.rpy.z - start.rpy.z,
                m.angular_momentum_body.x, m.angular_momentum_body.y, m.angular_momentum_body.z,
                m.linear_momentum_body.x, m.linear_momentum_body.y, m.linear_momentum_body.z,
                cmd.arm_joint_targets_rad[0] - start.arm_joints_rad[0], m.arm_joints_rad[0] - start.arm_joints_rad[0],
                cmd.arm_joint_targets_rad[1] - start.arm_joints_rad[1],
                cmd.throttle_pct[0], cmd.throttle_pct[1], cmd.throttle_pct[2], cmd.throttle_pct[3],
                th[0], th[1], th[2], th[3], z[x_offset(1) + idx::THRUST]);
        }
        for _ in 0..5 { plant.step().unwrap(); }
    }
}
