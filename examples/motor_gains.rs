//! Steady-state error and settling time against motor stiffness, with gravity
//! on, over the same seeded gland targets: the table in the README.
//!
//! `cargo run --release --example motor_gains`

use needle_twin::geometry::{Sampling, sample_in_gland};
use needle_twin::kinematics::Kinematics;
use needle_twin::model::RobotModel;
use needle_twin::scenario::Scenario;
use needle_twin::sim::{ControlConfig, Controller, Outcome, SimConfig, SimWorld};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn main() -> anyhow::Result<()> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenario = Scenario::from_file(root.join("assets/scenario.toml"))?;
    let model = RobotModel::from_file(scenario.urdf_path())?;
    let kin = Kinematics::new(&model);
    let gravity = scenario.gravity_robot();
    let mut rng = StdRng::seed_from_u64(scenario.seed);
    let targets: Vec<_> = (0..20)
        .map(|_| {
            kin.ik_joints(&sample_in_gland(
                &scenario.gland(),
                Sampling::Volume,
                &mut rng,
            ))
        })
        .collect();
    println!(
        "{:>10} {:>9} {:>10} {:>12} {:>11} {:>15} {:>14} {:>8}",
        "stiffness",
        "damping",
        "integral",
        "mean_err_mm",
        "max_err_mm",
        "mean_settle_ms",
        "max_settle_ms",
        "settled"
    );
    for integral_gain in [0.0, ControlConfig::default().integral_gain] {
        for stiffness in [1e4, 1e5, 1e6, 1e7] {
            // critical damping of the acceleration-based spring: c = 2 sqrt(k)
            let config = SimConfig::with_gravity(gravity).with_stiffness(stiffness);
            let mut world = SimWorld::new(&model, config)?;
            let control = ControlConfig {
                integral_gain,
                settle_timeout: 1.0,
                ..ControlConfig::default()
            };
            let controller = Controller::new(&model, control);
            let (mut errs, mut settles) = (Vec::new(), Vec::new());
            for q in &targets {
                let run = controller.execute(&mut world, q, &mut |_, _, _| {});
                if let (Outcome::Settled | Outcome::NotSettled { .. }, Some(t)) =
                    (&run.outcome, run.settle_time)
                {
                    errs.push(run.tip_deviation() * 1e3);
                    if run.outcome == Outcome::Settled {
                        settles.push(t * 1e3);
                    }
                }
            }
            let mean = |v: &[f64]| match v.len() {
                0 => "-".to_string(),
                n => format!("{:.6}", v.iter().sum::<f64>() / n as f64),
            };
            let max = |v: &[f64]| match v.iter().copied().reduce(f64::max) {
                Some(m) => format!("{m:.6}"),
                None => "-".to_string(),
            };
            println!(
                "{stiffness:>10.0e} {:>9.0} {integral_gain:>10.0} {:>12} {:>11} {:>15} {:>14} {:>5}/{}",
                config.damping(),
                mean(&errs),
                max(&errs),
                mean(&settles),
                max(&settles),
                settles.len(),
                targets.len()
            );
        }
    }
    Ok(())
}
