//! Notes the commit the program is built from (`NEEDLE_TWIN_COMMIT`, empty
//! outside a git checkout), for the run manifests.

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    let commit = std::process::Command::new("git")
        .args(["-C", &dir, "rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    println!("cargo:rustc-env=NEEDLE_TWIN_COMMIT={commit}");
    // HEAD moves by a commit or a checkout; its log grows with each.
    for f in [".git/HEAD", ".git/logs/HEAD"] {
        if std::path::Path::new(&dir).join(f).exists() {
            println!("cargo:rerun-if-changed={f}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
