//! The default campaign of 100 gland targets (issue 8), without the
//! recording, and recorded at the scenario's 100 Hz to a file, the
//! recording written after the physics (as before issue 32) or while it
//! runs (as the main job does): `cargo bench --bench campaign`. Each
//! sample is a whole campaign (1 to 2 s on 2 cores), so this bench takes a
//! few minutes.

use criterion::{Criterion, criterion_group, criterion_main};
use needle_twin::campaign::{self, TargetOutcome};
use needle_twin::model::RobotModel;
use needle_twin::record::Recorder;
use needle_twin::record::campaign::CampaignLog;
use needle_twin::scenario::Scenario;
use needle_twin::sim::Sampler;
use std::time::Duration;

fn default_campaign(c: &mut Criterion) {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut scenario = Scenario::from_file(format!("{root}/assets/scenario.toml")).unwrap();
    scenario.targets.notes_cases = false;
    let model = RobotModel::from_file(scenario.urdf_path()).unwrap();
    let seed = scenario.seed;
    let targets = campaign::targets(&model, &scenario, Some(100), seed).unwrap();
    let calibration = campaign::calibrate(&model, &scenario, seed).unwrap();
    let config = scenario.sim_config();
    let mut g = c.benchmark_group("campaign");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(100));
    let job = campaign::Job {
        model: &model,
        scenario: &scenario,
        calibration: &calibration,
        config,
        control: needle_twin::sim::ControlConfig::default(),
        seed,
    };
    g.bench_function("default_100_targets_no_recording", |b| {
        b.iter(|| job.run(&targets, None, &|| {}).unwrap())
    });
    let hz = scenario.output.record_hz;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bench.rrd");
    let record =
        |outcomes: &mut dyn FnMut(&mut CampaignLog, &[TargetOutcome]) -> Vec<TargetOutcome>| {
            let planned = job.plan(&targets);
            let mut rec = Recorder::open(Some(&file), "bench", None).unwrap();
            let truth = scenario.mri_from_robot_true();
            let mut log = CampaignLog::start(
                &mut rec,
                &model,
                &truth,
                &config,
                &calibration,
                &planned,
                hz,
                "bench",
            );
            let done = outcomes(&mut log, &planned);
            log.finish();
            rec.finish_staged().unwrap();
            done
        };
    let sampler = Sampler::new(&model, Sampler::every_for(hz, config.dt()));
    g.bench_function("default_100_targets_recorded_after", |b| {
        b.iter(|| {
            record(&mut |log, _| {
                let outcomes = job.run(&targets, Some(&sampler), &|| {}).unwrap();
                outcomes.iter().for_each(|o| log.target(o));
                outcomes
            })
        })
    });
    g.bench_function("default_100_targets_recorded_while_running", |b| {
        b.iter(|| {
            record(&mut |log, planned| {
                job.run_in_order(planned, Some(&sampler), &|| {}, &mut |o| {
                    log.target(o);
                    o.samples = Vec::new();
                })
                .unwrap()
            })
        })
    });
    g.finish();
}

criterion_group!(benches, default_campaign);
criterion_main!(benches);
