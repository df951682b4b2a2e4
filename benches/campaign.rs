//! The default campaign of 100 gland targets (issue 8), without the
//! recording: `cargo bench --bench campaign`. Each sample is a whole
//! campaign (about 10 s on 2 cores), so this bench takes a few minutes.

use criterion::{Criterion, criterion_group, criterion_main};
use needle_twin::campaign;
use needle_twin::model::RobotModel;
use needle_twin::scenario::Scenario;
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
    g.bench_function("default_100_targets_no_recording", |b| {
        b.iter(|| {
            let job = campaign::Job {
                model: &model,
                scenario: &scenario,
                calibration: &calibration,
                config,
                control: needle_twin::sim::ControlConfig::default(),
                seed,
            };
            job.run(&targets, None, &|| {}).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, default_campaign);
criterion_main!(benches);
