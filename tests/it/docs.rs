//! The docs cannot drift: every `console` block of README.md and docs/*.md
//! is run by trycmd, command by command in the order written, and what each
//! command prints (stdout and stderr together) is compared with the lines
//! pasted under it; `? N` under a command is its expected exit code. Each
//! document runs in a folder of its own that sees the repository's inputs
//! (assets/, urdf/, examples/), so that a later command may read what an
//! earlier one of the same document wrote and nothing lands in the work
//! tree. `[..]` in a pasted line stands for what truly varies (a wall
//! time), and a line `...` for lines a document leaves out.
//!
//! After an intended change of output, one command pastes every block
//! again from a real run (CONTRIBUTING.md):
//! `TRYCMD=overwrite cargo test --release --test it docs::`

use crate::common;

/// The documents whose console blocks are run.
fn documents() -> Vec<String> {
    let mut docs = vec!["README.md".to_string()];
    let mut more: Vec<String> = std::fs::read_dir(common::root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".md"))
        .map(|n| format!("docs/{n}"))
        .collect();
    more.sort();
    docs.extend(more);
    docs
}

#[test]
fn every_console_block_of_the_docs_prints_what_they_show() {
    let root = common::root();
    let dir = tempfile::tempdir().unwrap();
    let cases = trycmd::TestCases::new();
    cases
        .register_bin(
            "needle-twin",
            std::path::Path::new(env!("CARGO_BIN_EXE_needle-twin")),
        )
        .env("NO_COLOR", "1");
    for tool in ["ls", "cp", "head", "cat"] {
        cases.register_bin(tool, which(tool));
    }
    let mut blocks = 0;
    for doc in documents() {
        let text = std::fs::read_to_string(root.join(&doc)).unwrap();
        blocks += text.matches("```console").count();
        // The case is a link to the document (trycmd writes through it when
        // overwriting); its `.in` folder, beside it, is where it runs.
        let case = dir.path().join(doc.replace('/', "-"));
        std::os::unix::fs::symlink(root.join(&doc), &case).unwrap();
        let folder = case.with_extension("in");
        std::fs::create_dir(&folder).unwrap();
        for input in ["assets", "urdf", "examples"] {
            std::os::unix::fs::symlink(root.join(input), folder.join(input)).unwrap();
        }
        cases.case(&case);
    }
    assert!(blocks >= 30, "only {blocks} console blocks in the docs");
    cases.run();
}

/// A system tool's path, for the few commands the docs run beside the twin.
fn which(tool: &str) -> std::path::PathBuf {
    ["/usr/bin", "/bin"]
        .iter()
        .map(|d| std::path::Path::new(d).join(tool))
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("{tool} is not in /usr/bin or /bin"))
}

#[test]
fn docs_limits_md_holds_the_range_table_as_needle_twin_limits_prints_it() {
    let text = std::fs::read_to_string(common::root().join("docs/limits.md")).unwrap();
    let (begin, end) = (
        "<!-- needle-twin limits: begin -->\n",
        "<!-- needle-twin limits: end -->",
    );
    let a = text.find(begin).expect("the table's begin marker") + begin.len();
    let b = text.find(end).expect("the table's end marker");
    let printed = common::run_ok(&["limits"]).stdout;
    assert_eq!(
        &text[a..b],
        String::from_utf8(printed).unwrap(),
        "docs/limits.md is stale: paste `needle-twin limits` between its markers"
    );
    assert_eq!(&text[a..b], needle_twin::limits::markdown());
}

#[test]
fn docs_tissue_md_holds_the_parameter_table_as_needle_twin_params_prints_it() {
    let text = std::fs::read_to_string(common::root().join("docs/tissue.md")).unwrap();
    let (begin, end) = (
        "<!-- needle-twin params: begin -->\n",
        "<!-- needle-twin params: end -->",
    );
    let a = text.find(begin).expect("the table's begin marker") + begin.len();
    let b = text.find(end).expect("the table's end marker");
    let printed = common::run_ok(&["params"]).stdout;
    assert_eq!(
        &text[a..b],
        String::from_utf8(printed).unwrap(),
        "docs/tissue.md is stale: paste `needle-twin params` between its markers"
    );
}

/// Every tissue parameter of the presets has its row, with the presets' own
/// values (read here from the presets, a second path to the same numbers):
/// a field added to the presets without a source fails here.
/// A value of assets/validation/fitted.toml, read here as plain TOML.
fn fitted(preset: &str, key: &str) -> f64 {
    let text =
        std::fs::read_to_string(common::root().join("assets/validation/fitted.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    v[preset][key].as_float().unwrap()
}

#[test]
fn every_tissue_parameter_has_its_class_and_source() {
    use needle_twin::tissue::{TissueModel, provenance::PARAMETERS};
    let v: serde_json::Value =
        serde_json::from_slice(&common::run_ok(&["params", "--json"]).stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), PARAMETERS.len());
    let clinical = TissueModel::clinical();
    let by_field = |f: &str| {
        rows.iter()
            .find(|r| r["field"] == f)
            .unwrap_or_else(|| panic!("no row {f}"))
    };
    // Values by hand from the preset's definition.
    for (field, value) in [
        ("tissue.gland.puncture_n", clinical.layers[2].puncture),
        (
            "tissue.gland.friction_n_per_mm",
            clinical.layers[2].friction / 1e3,
        ),
        ("tissue.suspension.translation_n_per_mm", 0.3),
        ("tissue.bending.random_curvature_per_m", 0.0),
        // The fitted values, as the fit wrote them.
        (
            "tissue.bending.wander_per_m_sqrt_m",
            fitted("clinical", "wander_per_m_sqrt_m"),
        ),
        ("tissue.motion.rms_mm", fitted("clinical", "motion_rms_mm")),
    ] {
        common::assert_close(
            field,
            by_field(field)["clinical"]["value"].as_f64().unwrap(),
            value,
            1e-12,
        );
    }
    for r in rows {
        for preset in ["clinical", "phantom"] {
            let class = r[preset]["source"]["class"].as_str().unwrap();
            assert!(["measured", "derived", "free"].contains(&class), "{r}");
        }
    }
    // The misattribution is gone: the clinical suspension is free.
    assert_eq!(
        by_field("tissue.suspension.translation_n_per_mm")["clinical"]["source"]["class"],
        "free"
    );
    // Every scenario field of [tissue] the scenario file sets has a row.
    let scenario = std::fs::read_to_string(common::root().join("assets/scenario.toml")).unwrap();
    let mut section = String::new();
    for line in scenario.lines() {
        let line = line.trim();
        if let Some(s) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = s.to_string();
        } else if section.starts_with("tissue") && !line.starts_with('#') && line.contains(" = ") {
            let key = line.split(" = ").next().unwrap();
            let field = format!("{section}.{key}");
            if field == "tissue.model" {
                continue;
            }
            assert!(
                rows.iter().any(|r| r["field"] == field.as_str()),
                "{field} has no row in `needle-twin params`"
            );
        }
    }
}
