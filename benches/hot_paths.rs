//! Criterion benchmarks of every hot path (issue 8). Run with
//! `cargo bench --bench hot_paths`; one group with `cargo bench --bench hot_paths -- ik`.
//! BENCHMARKS.md has the figures and what bounds each.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Point3;
use needle_twin::calibration::robot_points;
use needle_twin::calibration::{Noise, observe, register, s5_poses};
use needle_twin::collision::Scene;
use needle_twin::geometry::{Sampling, sample_in_gland};
use needle_twin::kinematics::{JointValues, Kinematics};
use needle_twin::model::RobotModel;
use needle_twin::reach::{Ranges, ReachConfig, analyse};
use needle_twin::record::Recorder;
use needle_twin::record::SimRecorder;
use needle_twin::rom::range_of_motion;
use needle_twin::scenario::Scenario;
use needle_twin::sim::Sampler;
use needle_twin::sim::{ControlConfig, Controller, Phase, Schedule, SimConfig, SimWorld};
use rand::SeedableRng;
use rand::rngs::StdRng;
use std::hint::black_box;
use std::time::Duration;

fn setup() -> (RobotModel, Scenario) {
    let root = env!("CARGO_MANIFEST_DIR");
    let scenario = Scenario::from_file(format!("{root}/assets/scenario.toml")).unwrap();
    let model = RobotModel::from_file(scenario.urdf_path()).unwrap();
    (model, scenario)
}

fn gland_targets(s: &Scenario, n: usize) -> Vec<Point3<f64>> {
    let mut rng = StdRng::seed_from_u64(7);
    (0..n)
        .map(|_| sample_in_gland(&s.gland(), Sampling::Volume, &mut rng))
        .collect()
}

fn kinematics(c: &mut Criterion) {
    let (m, s) = setup();
    let k = Kinematics::new(&m);
    let p = s.gland().centre;
    let q = k.ik_joints(&p);
    let mut g = c.benchmark_group("kinematics");
    g.bench_function("fk_one", |b| b.iter(|| k.fk(black_box(&q))));
    g.bench_function("ik_one_with_limits", |b| b.iter(|| k.ik(black_box(&p))));
    let points = gland_targets(&s, 1_000_000);
    let mut out = vec![JointValues::default(); points.len()];
    g.throughput(Throughput::Elements(points.len() as u64));
    g.sample_size(20);
    g.bench_function("ik_batch_1m", |b| {
        b.iter(|| k.ik_batch(black_box(&points), &mut out))
    });
    // The batch the Python package's Robot.ik calls: each target assessed
    // (limits and collisions, as `ik` assesses one), on rayon's threads,
    // with the scenario and URDF read once per batch.
    let inputs = needle_twin::app::Inputs {
        scenario: Some(format!("{}/assets/scenario.toml", env!("CARGO_MANIFEST_DIR")).into()),
        ..Default::default()
    };
    let mm: Vec<[f64; 3]> = points
        .iter()
        .map(|p| [p.x * 1e3, p.y * 1e3, p.z * 1e3])
        .collect();
    g.bench_function("ik_batch_assessed_1m", |b| {
        b.iter(|| {
            needle_twin::app::ik_batch(
                &inputs,
                black_box(&mm),
                needle_twin::scenario::GivenFrame::Robot,
                None,
            )
            .unwrap()
        })
    });
    let qs = out.clone();
    let mut tips = vec![Point3::origin(); qs.len()];
    g.bench_function("fk_batch_1m", |b| {
        b.iter(|| {
            for (q, t) in qs.iter().zip(tips.iter_mut()) {
                *t = k.fk(q);
            }
            black_box(&tips);
        })
    });
    g.finish();
}

fn collision(c: &mut Criterion) {
    let (m, s) = setup();
    let scene = Scene::new(&m, s.gland(), s.rectal_wall_gap());
    let q = Kinematics::new(&m).ik(&s.gland().centre);
    let rest = scene.rest();
    let p = s.gland().centre;
    let mut g = c.benchmark_group("collision");
    g.bench_function("parry_check_set", |b| {
        b.iter(|| scene.assess(black_box(&rest), black_box(&q)))
    });
    g.bench_function("closed_form_check_set", |b| {
        b.iter(|| scene.check_exact(black_box(&q.joints)))
    });
    g.bench_function("reach_classify_one", |b| {
        b.iter(|| scene.classify(black_box(0.0), black_box(&p)))
    });
    let rom = range_of_motion(&m, &s.gland()).unwrap();
    let ranges = Ranges {
        translation: rom.translation,
        rotation: rom.rotation,
        insertion: rom.insertion,
    };
    let config = ReachConfig {
        samples: 1_000_000,
        seed: 1,
        sampling: Sampling::Volume,
    };
    g.sample_size(10);
    g.throughput(Throughput::Elements(config.samples as u64));
    g.bench_function("reach_1m_samples", |b| {
        b.iter(|| analyse(&scene, &ranges, black_box(&config)))
    });
    g.finish();
}

fn calibration(c: &mut Criterion) {
    let (m, s) = setup();
    let obs = observe(
        &m,
        &s.mri_from_robot_true(),
        &s5_poses(&m, 0.01),
        Noise::Fixed { radius: 1e-3 },
        [true; 4],
        &mut StdRng::seed_from_u64(3),
    );
    let robot = robot_points(&m, &obs);
    let mri: Vec<Point3<f64>> = obs.iter().map(|o| o.mri).collect();
    let mut g = c.benchmark_group("calibration");
    g.bench_function("register_4_markers_3_poses", |b| {
        b.iter(|| register(black_box(&robot), black_box(&mri)))
    });
    g.finish();
}

fn physics(c: &mut Criterion) {
    let (m, s) = setup();
    let config = s.sim_config();
    let rigid = config.with_tissue_of(None);
    let q = Kinematics::new(&m).ik_joints(&s.gland().centre);
    let mut g = c.benchmark_group("physics");
    // Sleeping is off in SimWorld, so every step does the full work.
    let mut world = SimWorld::new(&m, rigid).unwrap();
    world.set_targets(&q, &JointValues::default());
    g.bench_function("step_awake_robot", |b| b.iter(|| world.step()));
    // The needle out of the gland: the robot alone, no gland colliders.
    let mut alone = SimWorld::new(&m, rigid.with_gland_of(None)).unwrap();
    alone.set_targets(&q, &JointValues::default());
    g.bench_function("step_robot_alone", |b| b.iter(|| alone.step()));
    // Rapier's own floor at the same settings: a fixed base and three
    // motorised links (prismatic, revolute, prismatic) as one multibody,
    // no colliders, nothing of the twin around it.
    let mut bare = bare_rapier_chain(&rigid);
    for _ in 0..1000 {
        bare.step();
    }
    let tip = bare
        .bodies
        .iter()
        .map(|(_, b)| b.translation().z)
        .sum::<f32>();
    assert!(tip > 0.07, "the bare chain follows its motors: {tip} m");
    g.bench_function("step_bare_rapier_3_dof", |b| b.iter(|| bare.step()));
    // Many robots per world (issue 32): four independent chains stepped in
    // one pipeline, against four worlds of one (criterion's time / 4 per robot).
    let mut four = bare_rapier_chains(&rigid, 4);
    g.bench_function("step_bare_rapier_4_robots_one_world", |b| {
        b.iter(|| four.step())
    });
    let mut apart: Vec<_> = (0..4).map(|_| bare_rapier_chain(&rigid)).collect();
    g.bench_function("step_bare_rapier_4_robots_4_worlds", |b| {
        b.iter(|| apart.iter_mut().for_each(|w| w.step()))
    });
    let controller = Controller::new(&m, ControlConfig::default());
    // The same step with the needle in all three layers and the gland held
    // by it: the tissue's forces, the gland body and its suspension.
    let mut inside = SimWorld::new(&m, config).unwrap();
    controller.execute(&mut inside, &q, &mut |_, _, _| {});
    inside.set_targets(&q, &JointValues::default());
    for _ in 0..2000 {
        inside.step();
    }
    g.bench_function("step_with_tissue", |b| b.iter(|| inside.step()));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(10));
    // The default event schedule: the physics where something can happen,
    // and nobody watching the withdrawal step by step, as a study or a run
    // without a recording inserts a target.
    let unrecorded = Controller::new(&m, ControlConfig::default()).unobserved_withdrawal();
    g.bench_function("insertion_of_gland_centre", |b| {
        b.iter_batched(
            || SimWorld::new(&m, config).unwrap(),
            |mut w| unrecorded.execute(&mut w, &q, &mut |_, _, _| {}),
            BatchSize::LargeInput,
        )
    });
    // Every step in the physics, as before issue 32 and as MuJoCo's peer steps.
    let fixed = config.with_schedule(Schedule::Fixed);
    g.bench_function("insertion_of_gland_centre_fixed_schedule", |b| {
        b.iter_batched(
            || SimWorld::new(&m, fixed).unwrap(),
            |mut w| controller.execute(&mut w, &q, &mut |_, _, _| {}),
            BatchSize::LargeInput,
        )
    });
    g.bench_function("world_build", |b| {
        b.iter(|| SimWorld::new(&m, config).unwrap())
    });
    g.finish();
}

/// A plain Rapier world with the twin's step settings: a fixed base and a
/// 3-DoF multibody chain of 10 g to 200 g links, each joint motorised as the
/// twin's drive is (no colliders, no events, no controller).
fn bare_rapier_chain(config: &SimConfig) -> rapier3d::pipeline::PhysicsWorld {
    bare_rapier_chains(config, 1)
}

/// `n` of [`bare_rapier_chain`]'s robots in one world, 0.2 m apart: Rapier's
/// per-step fixed work (island set-up, solver buffers) shared by all.
fn bare_rapier_chains(config: &SimConfig, n: usize) -> rapier3d::pipeline::PhysicsWorld {
    use rapier3d::dynamics::{
        MultibodyJointHandle, PrismaticJointBuilder, RevoluteJointBuilder, RigidBodyBuilder,
    };
    use rapier3d::math::Vector;
    let mut world = rapier3d::pipeline::PhysicsWorld::new();
    world.gravity = Vector::new(-9.476, 0.0, -2.539);
    world.integration_parameters = config.integration_parameters();
    let (k, c) = (config.stiffness() as f32, config.damping() as f32);
    for r in 0..n {
        let base = world.insert_body(RigidBodyBuilder::fixed().translation(Vector::new(
            0.2 * r as f32,
            0.0,
            0.0,
        )));
        let mut parent = base;
        let links: [(f32, bool, f32); 3] =
            [(0.1, false, 0.014), (0.2, true, 0.0), (0.01, false, 0.07)];
        for (mass, angular, target) in links {
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .additional_mass_properties(
                        rapier3d::parry::mass_properties::MassProperties::from_cuboid(
                            mass / 1e-5,
                            Vector::new(0.01, 0.01, 0.01),
                        ),
                    ),
            );
            let handle: Option<MultibodyJointHandle> = if angular {
                let j = RevoluteJointBuilder::new(Vector::Z).motor_position(target, k, c);
                world.multibody_joints.insert(parent, body, j, true)
            } else {
                let j = PrismaticJointBuilder::new(Vector::Z).motor_position(target, k, c);
                world.multibody_joints.insert(parent, body, j, true)
            };
            assert!(handle.is_some(), "the chain is a tree");
            parent = body;
        }
    }
    world
}

fn recording(c: &mut Criterion) {
    let (m, s) = setup();
    let config = s.sim_config();
    let world = SimWorld::new(&m, config).unwrap();
    let sampler = Sampler::new(&m, 10);
    let q = JointValues::default();
    // One simulated second at the default 100 Hz: 100 samples.
    let samples: Vec<_> = (0..100)
        .map(|_| sampler.sample(&world, Phase::Align, &q))
        .collect();
    let dir = std::env::temp_dir().join("needle-twin-bench");
    let mut g = c.benchmark_group("recording");
    g.sample_size(20);
    g.bench_function("one_simulated_second_at_100_hz", |b| {
        b.iter_batched(
            || Recorder::create(&dir.join("bench-columns.rrd"), "bench").unwrap(),
            |mut rec| {
                let mut r = SimRecorder::new(
                    &mut rec,
                    &m,
                    &s.mri_from_robot_true(),
                    &config,
                    &[],
                    0,
                    Vec::new(),
                    100.0,
                );
                r.log_samples(0, &samples);
                r.finish();
                rec.finish().unwrap()
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

/// A Z-frame calibration scan of the real one's size (256 x 256 x 20,
/// 0.70 x 0.70 x 2.4 mm): made (partial volume, Rician noise) and
/// registered (every slice's rods found, the slices fitted).
fn zframe(c: &mut Criterion) {
    use needle_twin::imaging::{T2_CALIBRATION, axial, render};
    use needle_twin::zframe::{Scan, Z003, register_scan};
    let m = axial(0.703125, 2.4, [-85.83, -123.67, -121.28]);
    let size = [256, 256, 20];
    let pose = nalgebra::Isometry3::translation(-6.5, 67.5, -98.5);
    let rods = Z003.shapes(&pose, 2.5);
    let mut g = c.benchmark_group("zframe");
    g.sample_size(10);
    g.bench_function("render_256x256x20", |b| {
        b.iter(|| render(black_box(&rods), &m, size, &T2_CALIBRATION, 7))
    });
    let voxels = render(&rods, &m, size, &T2_CALIBRATION, 7);
    let scan = Scan {
        size,
        ras_from_ijk: &m,
        voxels: &voxels,
    };
    g.bench_function("register_256x256x20", |b| {
        b.iter(|| register_scan(&Z003, black_box(&scan)).unwrap())
    });
    g.finish();
}

/// The markers' three calibration scans of the default `[imaging]` (96 x
/// 96 x 96 voxels of 1 mm each), rendered, and the markers found in them.
fn marker_scans(c: &mut Criterion) {
    use needle_twin::campaign::scans::{find_markers, render_scans};
    let (model, scenario) = setup();
    let mut g = c.benchmark_group("marker_scans");
    g.sample_size(10);
    g.bench_function("render_3x96x96x96", |b| {
        b.iter(|| render_scans(&model, black_box(&scenario), 7).unwrap())
    });
    let scans = render_scans(&model, &scenario, 7).unwrap();
    g.bench_function("find_3x96x96x96", |b| {
        b.iter(|| find_markers(&model, &scenario, black_box(&scans)).unwrap())
    });
    g.finish();
}

criterion_group!(
    benches,
    kinematics,
    collision,
    calibration,
    physics,
    recording,
    zframe,
    marker_scans
);
criterion_main!(benches);
