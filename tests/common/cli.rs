//! Helpers of the tests that run the `hhra` binary on scratch directories.

use std::path::{Path, PathBuf};

/// An empty scratch directory of this test process, named `name`.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hhra-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The `hhra` binary run with `args` then the paths `extra`.
pub fn hhra(args: &[&str], extra: &[&Path]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_hhra"))
        .args(args)
        .args(extra)
        .output()
        .unwrap()
}

/// Fails with the command's stderr unless it succeeded.
pub fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
