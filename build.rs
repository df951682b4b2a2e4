//! Notes the commit the program is built from (`NEEDLE_TWIN_COMMIT`, empty
//! outside a git checkout), for the run manifests.

use std::process::Command;

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    let git = |args: &[&str]| {
        Command::new("git")
            .arg("-C")
            .arg(&dir)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_default();
    println!("cargo:rustc-env=NEEDLE_TWIN_COMMIT={commit}");
    // HEAD moves by a commit or a checkout; its log grows with each. Both
    // are in the repository's git folder, which for a worktree is not the
    // checkout's `.git` (a file there).
    if let Some(git_dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        for f in ["HEAD", "logs/HEAD"] {
            let path = std::path::Path::new(&git_dir).join(f);
            if path.exists() {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
