//! `--connect [URL]` and `--spawn`: a command's recording streamed to a
//! running Rerun viewer as it is made, beside its file or instead of it.

use super::{AppError, argument};
use crate::record::Viewer;

/// Where a command streams its recording live (none: only its file).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct LiveViewer {
    /// Stream the recording to a running Rerun viewer as it is made, beside its file (or, with no file asked, instead of it); without a URL, Rerun's default rerun+http://127.0.0.1:9876/proxy.
    #[arg(
        long,
        value_name = "URL",
        num_args = 0..=1,
        default_missing_value = crate::record::DEFAULT_CONNECT_URL,
        conflicts_with = "spawn"
    )]
    pub connect: Option<String>,
    /// Start the Rerun viewer (`rerun` on the PATH, or use the one on Rerun's default port) and stream to it as --connect does.
    #[arg(long)]
    pub spawn: bool,
}

impl LiveViewer {
    /// The viewer asked for, checked listening (or started) before any
    /// work, so that a wrong address costs nothing.
    pub(crate) fn viewer(&self) -> Result<Option<Viewer>, AppError> {
        if self.spawn {
            return Viewer::spawn()
                .map(Some)
                .map_err(|e| argument("--spawn", e));
        }
        self.connect
            .as_deref()
            .map(|url| Viewer::connect(Some(url)).map_err(|e| argument("--connect", e)))
            .transpose()
    }
}
