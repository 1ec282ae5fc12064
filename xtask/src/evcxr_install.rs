//! evcxr_jupyter, the notebooks' Rust kernel: found in cargo's bin directory, else installed
//! there with `cargo install --locked` at the pinned [`VERSION`] (six to ten minutes on two
//! cores, once).
//!
//! CI starts that install in the background as it begins ([`Background::start`]), at the
//! lowest CPU priority (`nice -n 19`): the build then takes the time the cores would leave
//! idle in CI's first steps (single-threaded compiles and links, the Slurm check's waits,
//! pip's downloads) and yields them to the steps otherwise, and the notebooks' step waits
//! only for what is left of it ([`Background::finish`]). The install builds in a target
//! directory of its own, never the project's, whose lock the steps' builds hold.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use crate::{cargo, cargo_bin, run, target_dir};

/// The evcxr_jupyter installed when none is in cargo's bin directory.
pub const VERSION: &str = "0.22.0";

/// Where evcxr_jupyter is (or will be): cargo's bin directory.
pub fn path() -> Result<PathBuf, String> {
    Ok(cargo_bin()?.join("evcxr_jupyter"))
}

/// Whether `evcxr` starts.
pub fn runs(evcxr: &Path) -> bool {
    Command::new(evcxr)
        .arg("--help")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// `cargo install` of the pinned version, building in `target/evcxr-install/`.
fn install_command() -> Command {
    let mut c = cargo();
    c.args([
        "install",
        "--locked",
        "evcxr_jupyter",
        "--version",
        VERSION,
        "--target-dir",
    ])
    .arg(target_dir().join("evcxr-install"));
    c
}

/// evcxr_jupyter, installed in the foreground if missing.
pub fn ensure() -> Result<PathBuf, String> {
    let evcxr = path()?;
    if !runs(&evcxr) {
        eprintln!(
            "notebooks: installing evcxr_jupyter {VERSION} with cargo (about 10 minutes, once)"
        );
        run("install evcxr_jupyter", install_command())?;
    }
    Ok(evcxr)
}

/// An install running in the background, its output in a log file.
pub struct Background {
    child: Child,
    log: PathBuf,
    start: Instant,
}

impl Background {
    /// Starts the install at `nice -n 19` unless evcxr_jupyter runs already (`None`, as
    /// when `nice` cannot start: [`ensure`] then installs in the foreground).
    pub fn start() -> Option<Background> {
        let evcxr = path().ok()?;
        if runs(&evcxr) {
            return None;
        }
        let log = target_dir().join("evcxr-install.log");
        std::fs::create_dir_all(target_dir()).ok()?;
        let out = std::fs::File::create(&log).ok()?;
        let err = out.try_clone().ok()?;
        let install = install_command();
        let mut c = Command::new("nice");
        c.args(["-n", "19"])
            .arg(install.get_program())
            .args(install.get_args())
            .current_dir(crate::project_root())
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err);
        // its own process group, so that stopping it stops the compilers it started
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        let child = c.spawn().ok()?;
        eprintln!(
            "evcxr_jupyter {VERSION}: installing in the background at the lowest priority (log: {})",
            log.display()
        );
        Some(Background {
            child,
            log,
            start: Instant::now(),
        })
    }

    /// Waits for the install to end; fails with the log's last lines if it failed.
    pub fn finish(mut self) -> Result<(), String> {
        let waiting = Instant::now();
        let status = self.child.wait().map_err(|e| e.to_string())?;
        eprintln!(
            "evcxr_jupyter: the background install ended {:.0} s after it began, {:.0} s of it waited for here",
            self.start.elapsed().as_secs_f64(),
            waiting.elapsed().as_secs_f64()
        );
        if status.success() {
            return Ok(());
        }
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(20).collect();
        Err(format!(
            "the background install of evcxr_jupyter failed ({status}); the end of {}:\n{}",
            self.log.display(),
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        ))
    }
}

impl Drop for Background {
    /// A CI that fails before the notebooks stops the install with it.
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = Command::new("kill")
                .arg("--")
                .arg(format!("-{}", self.child.id()))
                .stderr(Stdio::null())
                .status();
            let _ = self.child.wait();
        }
    }
}
