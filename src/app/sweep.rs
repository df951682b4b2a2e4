//! `sweep` and `merge`: a design study. A base scenario, axes over any of
//! its fields (lists or ranges), a grid or a seeded random design; every
//! point runs the main job without a recording and adds one row per target
//! to a results table and one summary row per point, written as Apache
//! Parquet (CSV beside on request). `--shard I/N` runs the I-th of N
//! deterministic slices of the points; `merge` joins the shards into the
//! very file the unsharded study writes. Both draw the study's plot (PNG):
//! the mean error against each axis.
//!
//! Each finished point goes to the study's journal at once, so a sweep
//! stopped part-way (preempted, SIGTERM, SIGKILL) run again computes only
//! the points it had not finished; `merge` names the points a stopped
//! shard lacks.
//!
//! The study file, its designs, its tables and its journal are
//! `crate::study`'s; the reports and the plot, `crate::report`'s. This
//! module holds the requests, the shard slicing and the loop that runs the
//! points.

use super::{AppError, Inputs, argument};
use crate::report::{MergeReport, PointRow, SweepReport};
use crate::study::{
    Entries, Format, Journal, Meta, Run, Shards, Study, Table, TableFiles, TableRead, Tables,
};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What `sweep` is asked.
#[derive(Clone, Debug, clap::Args)]
pub struct SweepRequest {
    /// The study file (TOML: a base scenario, axes, a design).
    pub study: PathBuf,
    /// Run only the I-th of N deterministic slices of the points (1-based): `--shard 2/8`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Folder for the tables (default `studies`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write CSV copies of the tables beside the Parquet files.
    #[arg(long)]
    pub csv: bool,
    /// Stream each point to a viewer as it ends (its measures on the `point` sequence).
    #[command(flatten)]
    pub live: super::LiveViewer,
}

/// What `merge` is asked.
#[derive(Clone, Debug, clap::Args)]
pub struct MergeRequest {
    /// The shards' target tables (`*.targets.parquet`); their point tables are read beside them.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Folder for the merged tables (default: the first shard's).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `I/N` to (I, N), 1 <= I <= N.
fn parse_shard(s: &str) -> Result<(usize, usize), AppError> {
    let bad = || {
        argument(
            "--shard",
            format!("must be I/N with 1 <= I <= N, got {s:?}"),
        )
    };
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The points of `count` that shard `(i, n)` runs: those `p` with
/// `p mod n = i - 1` (every point without a shard).
fn shard_points(count: usize, shard: Option<(usize, usize)>) -> Vec<usize> {
    (0..count)
        .filter(|p| shard.is_none_or(|(i, n)| p % n == i - 1))
        .collect()
}

/// The stem of the files of `study` (its file's stem), or of its shard:
/// `STEM.shard-I-of-N`.
fn shard_stem(study: &Path, shard: Option<(usize, usize)>) -> String {
    let stem = study
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "study".into());
    shard_name(&stem, shard)
}

/// The files' stem of shard `(i, n)` of the study whose stem is `stem`.
fn shard_name(stem: &str, shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((i, n)) => format!("{stem}.shard-{i}-of-{n}"),
        None => stem.to_string(),
    }
}

/// What the points of `study` depend on beyond its identity: the
/// program's commit, and the files its scenarios read, by digest: the
/// robot description (`--urdf` or the base scenario's) and the targets'
/// CSV, if any. A journal's points are taken only when it is the same.
fn build_of(inputs: &Inputs, study: &Study) -> Result<String, AppError> {
    use crate::manifest::sha256_hex;
    let (urdf, targets) = match study.point_count() {
        0 => (String::new(), None),
        _ => {
            let scenario = study.scenario(0)?;
            let csv = scenario.targets.csv_mri.as_ref().map(|c| {
                std::fs::read(scenario.resolve(c))
                    .map_or_else(|e| e.to_string(), |b| sha256_hex(&b))
            });
            (inputs.model_for(&scenario)?.urdf_text, csv)
        }
    };
    Ok(format!(
        "commit {} urdf sha256 {} targets csv sha256 {}",
        super::provenance::commit().unwrap_or_else(|| "unknown".into()),
        sha256_hex(urdf.as_bytes()),
        targets.as_deref().unwrap_or("none")
    ))
}

/// Runs `sweep`.
pub fn sweep(
    inputs: &Inputs,
    req: &SweepRequest,
    bar: &indicatif::ProgressBar,
) -> Result<SweepReport, AppError> {
    let started = std::time::Instant::now();
    if inputs.scenario.is_some() {
        return Err(argument(
            "--scenario",
            "a study names its base scenario (its field 'scenario'); --scenario does not apply to sweep",
        ));
    }
    let shard = req.shard.as_deref().map(parse_shard).transpose()?;
    let study = Study::read(&req.study)?;
    let dir = req.out.clone().unwrap_or_else(|| PathBuf::from("studies"));
    let files = TableFiles::new(&dir, &shard_stem(&req.study, shard), req.csv);
    // A shard holds part of the picture: the merge draws it.
    let picture = shard.is_none().then(|| files.picture());
    check_writable(&files, picture.as_deref())?;
    let mine = shard_points(study.point_count(), shard);
    // The build goes into the tables too, so that `merge` joins only
    // shards computed from the same robot, targets and program.
    let meta = Meta {
        study: Some(study.provenance(&super::program())),
        shard: shard.map(|(i, n)| format!("{i}/{n}")),
        build: Some(build_of(inputs, &study)?),
    };
    let journal = Journal::open(&files, &meta)?;
    let todo: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|p| !journal.done().contains(p))
        .collect();
    let live = match req.live.viewer()? {
        Some(v) => Some(crate::record::study::LiveStudy::open(
            &v,
            &shard_stem(&req.study, shard),
        )?),
        None => None,
    };
    bar.set_length((todo.len() * study.trials()) as u64);
    // The points run side by side as well as each point's targets, so that
    // no core waits at the end of a point or on the journal's fsync; each
    // is journaled as it ends, and streamed in point order.
    let journaled = Mutex::new(journal);
    let stream = Mutex::new((live, BTreeMap::new(), 0usize));
    todo.par_iter().try_for_each(|&p| -> Result<(), AppError> {
        let runs = run_point(inputs, &study, p, bar)?;
        let tables = Tables::of(&study, &runs)?;
        locked(&journaled).record(p, &tables)?;
        let mut guard = locked(&stream);
        let (live, waiting, next) = &mut *guard;
        if let Some(l) = live.as_mut() {
            waiting.insert(p, runs);
            while let Some(runs) = todo.get(*next).and_then(|q| waiting.remove(q)) {
                for run in &runs {
                    stream_point(l, &study, run);
                }
                *next += 1;
            }
        }
        Ok(())
    })?;
    let journal = journaled.into_inner().unwrap_or_else(|e| e.into_inner());
    let (live, _, _) = stream.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(l) = live {
        l.close()?;
    }
    bar.finish_and_clear();
    let tables = journal.tables(&mine, Tables::of(&study, &[])?)?;
    let png = match &picture {
        Some(path) => Some(draw(&tables, &study.axis_names(), path)?),
        None => None,
    };
    let written = tables.write(&files, &meta, picture.as_deref().zip(png.as_deref()))?;
    journal.remove();
    let summary = tables
        .summaries()?
        .into_iter()
        .map(|(p, t, row)| (p, t, study.point_text(p as usize), row))
        .collect();
    Ok(SweepReport {
        study: req.study.display().to_string(),
        shard: req.shard.clone(),
        points: study.point_count(),
        computed: todo.len(),
        resumed: mine.len() - todo.len(),
        trials: study.trials(),
        files: written,
        summary,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The value behind `m`, whatever a thread that panicked holding it left.
fn locked<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Every file a study writes probed before any point runs: the tables,
/// then the picture.
fn check_writable(files: &TableFiles, picture: Option<&Path>) -> Result<(), AppError> {
    for (_, _, path) in files.tables() {
        crate::files::check_writable(&path)?;
    }
    if let Some(path) = picture {
        crate::files::check_writable(path)?;
    }
    Ok(())
}

/// Every trial of point `p` of `study`: the main job on the point's
/// scenario without a recording, trial `t` with the study's seed + `t`.
fn run_point(
    inputs: &Inputs,
    study: &Study,
    p: usize,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<Run>, AppError> {
    let scenario = study.scenario(p)?;
    let model = inputs.model_for(&scenario)?;
    let (config, control) = (scenario.sim_config(), scenario.control_config());
    let mut runs = Vec::new();
    for trial in 0..study.trials() {
        let seed = study.seed().wrapping_add(trial as u64);
        let targets = crate::campaign::targets(&model, &scenario, study.targets(), seed)?;
        let calibration = match crate::campaign::calibrate(&model, &scenario, seed) {
            Ok(c) => c,
            Err(crate::campaign::CampaignError::Scan(crate::campaign::scans::ScanError::Find(
                why,
            ))) => {
                runs.push(Run {
                    point: p as u64,
                    trial: trial as u64,
                    seed,
                    rows: Vec::new(),
                    summary: PointRow::unregistered(targets.len() as u64, why.to_string()),
                });
                bar.inc(1);
                continue;
            }
            Err(e) => {
                let e = AppError::input(scenario.path.display(), e);
                return Err(at_point(study, p, trial, e));
            }
        };
        let job = crate::campaign::Job {
            model: &model,
            scenario: &scenario,
            calibration: &calibration,
            config,
            control,
            seed,
        };
        let outcomes = job.run(&targets, None, &|| {})?;
        let (rows, simulated_s) = super::campaign::rows_of(&outcomes);
        runs.push(Run {
            point: p as u64,
            trial: trial as u64,
            seed,
            summary: PointRow::of(&rows, simulated_s, &calibration),
            rows,
        });
        bar.inc(1);
    }
    Ok(runs)
}

/// A point's bad input named with the point, its axes and the trial (a
/// design whose scans show too few markers, say).
fn at_point(study: &Study, p: usize, trial: usize, e: AppError) -> AppError {
    match e {
        AppError::Input(mut located) => {
            located.problem = format!(
                "point {p} ({}), trial {trial}: {}",
                study.point_text(p).join(" "),
                located.problem
            );
            AppError::Input(located)
        }
        other => other,
    }
}

/// Sends one finished point and trial to the live viewer: the reach
/// fraction beside the error's mean, p95 and parts.
fn stream_point(live: &mut crate::record::study::LiveStudy, study: &Study, run: &Run) {
    let s = &run.summary;
    let reached = (s.targets > 0).then(|| s.reached as f64 / s.targets as f64);
    live.point(
        run.point,
        run.trial,
        &study.point_text(run.point as usize),
        &[
            ("reached_fraction", reached),
            ("error_total_mean_mm", s.error_total_mean_mm),
            ("error_total_p95_mm", s.error_total_p95_mm),
            ("error_registration_mean_mm", s.error_registration_mean_mm),
            ("error_control_mean_mm", s.error_control_mean_mm),
            ("error_deflection_mean_mm", s.error_deflection_mean_mm),
            ("error_gland_motion_mean_mm", s.error_gland_motion_mean_mm),
        ],
    );
}

/// The study plot of `tables`, one panel for each of `axes`, for `path`.
fn draw(tables: &Tables, axes: &[String], path: &Path) -> Result<Vec<u8>, AppError> {
    let fail = |e: String| {
        AppError::Output(crate::problem::Unwritten::new(
            path.display(),
            format!("cannot draw the plot: {e}"),
        ))
    };
    let (axes, series) = tables.plot_columns(axes).map_err(fail)?;
    crate::report::plot(&axes, &series).map_err(fail)
}

/// The shards of one study, read and checked as they come.
#[derive(Default)]
struct Gathered {
    /// The identity of the study of the first shard.
    study: Option<String>,
    /// What else the first shard's points depended on (`Meta::build`).
    build: Option<String>,
    /// The shard count of the first shard.
    total: Option<usize>,
    /// Each shard's number and its target table.
    seen: BTreeMap<usize, PathBuf>,
    /// The unsharded study's stem.
    stem: String,
    /// Their tables.
    shards: Shards,
}

impl Gathered {
    /// Shard `i` of `n`, as table `p`'s metadata says, if it belongs with
    /// the shards before it: the same study, split as many ways.
    fn check(&mut self, p: &Path, meta: &Meta) -> Result<(usize, usize), AppError> {
        let this = meta
            .study
            .clone()
            .ok_or_else(|| AppError::input(p.display(), "not a needle-twin study table"))?;
        let shard = meta.shard.clone().ok_or_else(|| {
            AppError::input(p.display(), "not a shard (no shard in its metadata)")
        })?;
        match &self.study {
            None => {
                self.study = Some(this);
                self.build = meta.build.clone();
            }
            Some(s) if *s != this => {
                return Err(AppError::input(
                    p.display(),
                    "comes from another study (or another base scenario or program) than the first shard",
                ));
            }
            Some(_) if self.build != meta.build => {
                let said = |b: &Option<String>| b.clone().unwrap_or_else(|| "none".into());
                return Err(AppError::input(
                    p.display(),
                    format!(
                        "was computed from another robot description, targets CSV or build of the program than the first shard (its metadata's {}: {}; the first shard's: {})",
                        crate::study::BUILD_KEY,
                        said(&meta.build),
                        said(&self.build)
                    ),
                ));
            }
            _ => {}
        }
        let (i, n) = parse_shard(&shard).map_err(|_| {
            AppError::input(p.display(), format!("shard {shard:?} in its metadata"))
        })?;
        if *self.total.get_or_insert(n) != n {
            return Err(AppError::input(
                p.display(),
                format!(
                    "shard {i}/{n} of a study split in {} shards",
                    self.total.unwrap_or(n)
                ),
            ));
        }
        Ok((i, n))
    }

    /// Shard `i` of `n`, whose target table is `path` (`PREFIX.targets.parquet`),
    /// not given before.
    fn add(&mut self, path: &Path, prefix: &str, (i, n): (usize, usize)) -> Result<(), AppError> {
        if self.seen.insert(i, path.to_path_buf()).is_some() {
            return Err(AppError::input(
                path.display(),
                format!("shard {i}/{n} given twice"),
            ));
        }
        self.stem = prefix
            .rsplit_once(".shard-")
            .map(|(s, _)| s.to_string())
            .unwrap_or_else(|| prefix.to_string());
        Ok(())
    }

    /// Why shard `(i, n)`, not given, is missing: never run, or stopped
    /// before its end, its journal beside the `first` shard's tables then
    /// naming the points it has not done.
    fn missing(&self, first: &Path, (i, n): (usize, usize)) -> String {
        let stem = shard_name(&self.stem, Some((i, n)));
        match unfinished(first, &stem) {
            Some((study, why)) if study == self.study => format!("missing shard {i}/{n}: {why}"),
            _ => format!("missing shard {i}/{n}"),
        }
    }

    /// Every shard's tables read and checked: each target table, then the
    /// point table beside it.
    fn read(paths: &[PathBuf]) -> Result<Self, AppError> {
        let mut g = Gathered::default();
        let suffix = Table::Targets.file_name("", Format::Parquet);
        for path in paths {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            let prefix = name.strip_suffix(&suffix).ok_or_else(|| {
                AppError::input(
                    path.display(),
                    "a shard's target table is named NAME.shard-I-of-N.targets.parquet",
                )
            })?;
            let points = path.with_file_name(Table::Points.file_name(prefix, Format::Parquet));
            if (!path.exists() || !points.exists())
                && let Some((_, why)) = unfinished(path, prefix)
            {
                return Err(AppError::input(path.display(), why));
            }
            for (table, p) in [(Table::Targets, path), (Table::Points, &points)] {
                let read = TableRead::read(p)?;
                let shard = g.check(p, &read.meta)?;
                if table == Table::Targets {
                    g.add(path, prefix, shard)?;
                }
                g.shards.push(table, read);
            }
        }
        Ok(g)
    }
}

/// What the journal of the study or shard `stem`, beside the table
/// `beside`, says when it holds any point: the study's identity, and which
/// of its points the stopped run did not finish.
fn unfinished(beside: &Path, stem: &str) -> Option<(Option<String>, String)> {
    /// Points named in a message, at most.
    const NAMED: usize = 10;
    let dir = beside.parent().unwrap_or(Path::new(""));
    let journal = Journal::dir_of(&TableFiles::new(dir, stem, false));
    let entries = Entries::read(&journal);
    let meta = entries.meta?;
    let count = meta
        .study
        .as_deref()
        .and_then(Study::point_count_of)
        .filter(|&c| c <= crate::study::MAX_POINTS)?;
    let shard = meta.shard.as_deref().and_then(|s| parse_shard(s).ok());
    let lacking: Vec<usize> = shard_points(count, shard)
        .into_iter()
        .filter(|p| !entries.done.contains(p))
        .collect();
    let mut todo: Vec<String> = lacking.iter().take(NAMED).map(|p| p.to_string()).collect();
    if lacking.len() > NAMED {
        todo.push(format!("and {} more", lacking.len() - NAMED));
    }
    let again = match &meta.shard {
        Some(s) => format!("run the same `sweep --shard {s}` again"),
        None => "run the same `sweep` again".into(),
    };
    let why = if todo.is_empty() {
        format!(
            "its journal {} holds every point, but it stopped before writing its tables ({again}: it computes nothing)",
            journal.display()
        )
    } else {
        format!(
            "it stopped before its end: its journal {} lacks point(s) {} ({again} to finish them)",
            journal.display(),
            todo.join(", ")
        )
    };
    Some((meta.study, why))
}

/// Runs `merge`: the shards' tables joined, in point order, into the tables
/// the unsharded study writes.
pub fn merge(req: &MergeRequest) -> Result<MergeReport, AppError> {
    let first = req
        .shards
        .first()
        .ok_or_else(|| argument("SHARDS", "give the shards' target tables"))?;
    let g = Gathered::read(&req.shards)?;
    let n = g.total.unwrap_or(0);
    let missing: Vec<String> = (1..=n)
        .filter(|i| !g.seen.contains_key(i))
        .map(|i| g.missing(first, (i, n)))
        .collect();
    if !missing.is_empty() {
        return Err(argument("SHARDS", missing.join("; ")));
    }
    let dir = req
        .out
        .clone()
        .unwrap_or_else(|| first.parent().map(Path::to_path_buf).unwrap_or_default());
    let files = TableFiles::new(&dir, &g.stem, false);
    let picture = files.picture();
    check_writable(&files, Some(&picture))?;
    let tables = g.shards.join(first)?;
    let (study, build) = (g.study.unwrap_or_default(), g.build);
    let axes = Study::axis_names_of(&study).ok_or_else(|| {
        AppError::input(first.display(), "the study in its metadata cannot be read")
    })?;
    let png = draw(&tables, &axes, &picture)?;
    let meta = Meta {
        study: Some(study),
        shard: None,
        build,
    };
    let written = tables.write(&files, &meta, Some((&picture, &png)))?;
    Ok(MergeReport {
        shards: n,
        rows: tables.rows(Table::Targets),
        files: written,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_i_of_n_runs_the_points_p_with_p_mod_n_equal_to_i_minus_1() {
        assert_eq!(shard_points(7, Some((1, 3))), [0, 3, 6]);
        assert_eq!(shard_points(7, Some((3, 3))), [2, 5]);
        assert_eq!(shard_points(3, None), [0, 1, 2]);
        assert_eq!(parse_shard(" 2/8").unwrap(), (2, 8));
        for bad in ["0/3", "4/3", "1", "a/b", "1/0"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
        assert_eq!(
            shard_stem(Path::new("x/study.toml"), Some((2, 3))),
            "study.shard-2-of-3"
        );
    }
}
