//! The viewer layout (a Rerun blueprint) sent with every recording, so that
//! it opens readable: the 3D scene large on the left, the joints, the errors
//! and the tissue as one time-series view each, and the events as a log, on
//! the right. The 3D view shows the last [`TRAIL_S`] seconds of `sim_time`
//! up to the time cursor, so the tip's samples draw a trail that grows as
//! the cursor moves.
//!
//! Built by hand from Rerun's blueprint archetypes (what its Rust
//! `blueprint::Blueprint` logs, with two differences: ids derived from the
//! recording's, so that the same run lays out the same, and a visible time
//! range on the 3D view, which that API does not offer).

use super::{APPLICATION_ID, fnv1a};
use rerun::blueprint::components::{
    ColumnShare, ContainerKind, IncludedContent, PanelState, QueryExpression, RootContainer,
    ViewClass,
};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, EyeControls3D, PanelBlueprint, TimePanelBlueprint, ViewBlueprint,
    ViewContents, ViewportBlueprint, VisibleTimeRanges,
};

/// How far back the 3D view shows timed data: the tip's trail, and each
/// target's needle and landing for this long after they happen, s.
pub const TRAIL_S: f64 = 12.0;

/// Where the 3D view's camera sits relative to what it looks at, MRI frame
/// (RAS), mm: right, in front and above.
const EYE_MM: [f32; 3] = [230.0, 170.0, 110.0];

/// The layout of one kind of recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// `run` and `simulate`: scene, joints, errors and tissue, events.
    Simulation,
    /// `calibrate`: scene and the study's series.
    Calibration,
    /// `serve`: scene and the session's messages.
    Session,
}

/// One view: its class, name, origin and contents.
struct ViewSpec {
    class: &'static str,
    name: &'static str,
    origin: &'static str,
    contents: &'static [&'static str],
}

fn uuid(seed: &str, what: &str) -> [u8; 16] {
    let a = fnv1a(&[seed.as_bytes(), what.as_bytes()]).to_be_bytes();
    let b = fnv1a(&[what.as_bytes(), seed.as_bytes()]).to_be_bytes();
    let mut out = [0u8; 16];
    out[..8].copy_from_slice(&a);
    out[8..].copy_from_slice(&b);
    // A version 4, variant 1 UUID in form.
    out[6] = (out[6] & 0x0f) | 0x40;
    out[8] = (out[8] & 0x3f) | 0x80;
    out
}

fn hyphenated(b: &[u8; 16]) -> String {
    let h: Vec<String> = b.iter().map(|x| format!("{x:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        h[0..4].concat(),
        h[4..6].concat(),
        h[6..8].concat(),
        h[8..10].concat(),
        h[10..16].concat()
    )
}

impl Layout {
    fn views(self) -> (Vec<ViewSpec>, Vec<ViewSpec>) {
        let scene = ViewSpec {
            class: "3D",
            name: "scene (MRI frame, mm)",
            origin: "world",
            contents: &["$origin/**"],
        };
        let right = match self {
            Layout::Simulation => vec![
                ViewSpec {
                    class: "TimeSeries",
                    name: "joints: commanded and achieved",
                    origin: "plots/joints",
                    contents: &["$origin/**"],
                },
                ViewSpec {
                    class: "TimeSeries",
                    name: "errors (mm)",
                    origin: "plots",
                    contents: &[
                        "/plots/error/**",
                        "/plots/clinical/**",
                        "/plots/tip_error_mm",
                    ],
                },
                ViewSpec {
                    class: "TimeSeries",
                    name: "tissue",
                    origin: "plots/tissue",
                    contents: &["$origin/**"],
                },
                ViewSpec {
                    class: "TextLog",
                    name: "events",
                    origin: "events",
                    contents: &["$origin/**"],
                },
            ],
            Layout::Calibration => vec![ViewSpec {
                class: "TimeSeries",
                name: "calibration study",
                origin: "plots",
                contents: &["$origin/**"],
            }],
            Layout::Session => vec![ViewSpec {
                class: "TextLog",
                name: "messages",
                origin: "session",
                contents: &["$origin/**"],
            }],
        };
        (vec![scene], right)
    }

    /// The blueprint's messages for recording `recording_id`; the 3D view's
    /// camera looks at `focus` (MRI frame, mm: the gland) from the patient's
    /// right, front and above, near enough to see the needle in it.
    pub fn messages(
        self,
        recording_id: &str,
        focus: Option<[f32; 3]>,
    ) -> Result<Vec<rerun::log::LogMsg>, String> {
        let (bp, storage) = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_id(format!("{recording_id}-layout"))
            .send_properties(false)
            .blueprint()
            .memory()
            .map_err(|e| e.to_string())?;
        // What the viewer keys blueprint data on; no wall clock.
        bp.set_log_time_enabled(false);
        bp.set_log_tick_enabled(false);
        bp.set_time_sequence("blueprint", 0);
        let (left, right) = self.views();
        let mut scene = Vec::new();
        for v in &left {
            scene.push(log_view(&bp, recording_id, v, (true, focus))?);
        }
        let mut side = Vec::new();
        for v in &right {
            side.push(log_view(&bp, recording_id, v, (false, None))?);
        }
        log_containers(&bp, recording_id, &scene, &side)?;
        self.log_panels(&bp)?;
        bp.flush_blocking().map_err(|e| e.to_string())?;
        Ok(storage.take())
    }

    /// The panels around the views: the entity tree and selection folded
    /// away, so the scene gets the room, and the time panel folded too.
    fn log_panels(self, bp: &rerun::RecordingStream) -> Result<(), String> {
        bp.log(
            "blueprint_panel",
            &PanelBlueprint::new().with_state(PanelState::Collapsed),
        )
        .map_err(err)?;
        bp.log(
            "selection_panel",
            &PanelBlueprint::new().with_state(PanelState::Collapsed),
        )
        .map_err(err)?;
        // Opened at the end, where every target's outcome shows; the
        // cursor can go back from there.
        let mut time = TimePanelBlueprint::new()
            .with_state(PanelState::Collapsed)
            .with_play_state(rerun::blueprint::components::PlayState::Following);
        if self == Layout::Simulation {
            time = time.with_timeline("sim_time");
        }
        bp.log("time_panel", &time).map_err(err)?;
        Ok(())
    }
}

/// A logging error as the blueprint's messages report it.
fn err(e: rerun::RecordingStreamError) -> String {
    e.to_string()
}

/// Logs view `v` (its contents and its blueprint) and returns its path; a
/// 3D view also gets its trail and, with a `focus`, its camera.
fn log_view(
    bp: &rerun::RecordingStream,
    recording_id: &str,
    v: &ViewSpec,
    (three_d, focus): (bool, Option<[f32; 3]>),
) -> Result<String, String> {
    let path = format!("view/{}", hyphenated(&uuid(recording_id, v.name)));
    bp.log(
        format!("{path}/ViewContents"),
        &ViewContents::new(v.contents.iter().map(|q| QueryExpression((*q).into()))),
    )
    .map_err(err)?;
    bp.log(
        path.as_str(),
        &ViewBlueprint::new(ViewClass(v.class.into()))
            .with_display_name(v.name)
            .with_space_origin(v.origin),
    )
    .map_err(err)?;
    if three_d {
        log_trail(bp, &path)?;
        if let Some(focus) = focus {
            log_eye(bp, &path, focus)?;
        }
    }
    Ok(path)
}

/// The 3D view at `path` shows the last [`TRAIL_S`] before the cursor.
fn log_trail(bp: &rerun::RecordingStream, path: &str) -> Result<(), String> {
    let back = (TRAIL_S * 1e9) as i64;
    let range = rerun::datatypes::VisibleTimeRange {
        timeline: "sim_time".into(),
        range: rerun::datatypes::TimeRange {
            start: rerun::datatypes::TimeRangeBoundary::CursorRelative(rerun::datatypes::TimeInt(
                -back,
            )),
            end: rerun::datatypes::TimeRangeBoundary::CursorRelative(rerun::datatypes::TimeInt(0)),
        },
    };
    bp.log(
        format!("{path}/VisibleTimeRanges"),
        &VisibleTimeRanges::new([range]),
    )
    .map_err(err)
}

/// The 3D view's camera at `path` looks at `[x, y, z]` from [`EYE_MM`] off.
fn log_eye(bp: &rerun::RecordingStream, path: &str, [x, y, z]: [f32; 3]) -> Result<(), String> {
    bp.log(
        format!("{path}/EyeControls3D"),
        &EyeControls3D::new()
            .with_look_target([x, y, z])
            .with_position([x + EYE_MM[0], y + EYE_MM[1], z + EYE_MM[2]])
            .with_eye_up([0.0, 0.0, 1.0]),
    )
    .map_err(err)
}

/// The containers: the scene's views beside a column of the `side` ones
/// (3 to 2), as the viewport's root.
fn log_containers(
    bp: &rerun::RecordingStream,
    recording_id: &str,
    scene: &[String],
    side: &[String],
) -> Result<(), String> {
    let column = format!("container/{}", hyphenated(&uuid(recording_id, "column")));
    bp.log(
        column.as_str(),
        &ContainerBlueprint::new(ContainerKind::Vertical)
            .with_contents(side.iter().map(|p| IncludedContent(p.as_str().into()))),
    )
    .map_err(err)?;
    let root_id = uuid(recording_id, "root");
    let root = format!("container/{}", hyphenated(&root_id));
    bp.log(
        root.as_str(),
        &ContainerBlueprint::new(ContainerKind::Horizontal)
            .with_contents(
                scene
                    .iter()
                    .chain([&column])
                    .map(|p| IncludedContent(p.as_str().into())),
            )
            .with_col_shares([ColumnShare(3.0.into()), ColumnShare(2.0.into())]),
    )
    .map_err(err)?;
    bp.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(rerun::datatypes::Uuid { bytes: root_id }))
            .with_auto_layout(false)
            .with_auto_views(false),
    )
    .map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_uuids_derived_from_the_recording() {
        let a = hyphenated(&uuid("needle-twin-run-1", "root"));
        assert_eq!(a, hyphenated(&uuid("needle-twin-run-1", "root")));
        assert_ne!(a, hyphenated(&uuid("needle-twin-run-2", "root")));
        // 8-4-4-4-12 hex digits, version 4, variant 1.
        let parts: Vec<usize> = a.split('-').map(str::len).collect();
        assert_eq!(parts, [8, 4, 4, 4, 12]);
        assert_eq!(&a[14..15], "4");
        assert!("89ab".contains(&a[19..20]), "{a}");
    }
}
