//! Project tasks, run as `cargo xtask <task>` (matklad's cargo-xtask pattern).
//!
//! - `reproduce`: the main job, [`report::report`] for the paper's parameters: the nine step
//!   responses and their metrics, the first-order sensitivity indices and δφ2 curves of all
//!   23 parameters, the second-order interactions and ±10%/±20% checks, the design review of
//!   `data/reviews/paper.toml` (all in `data/generated/`), every figure (`report/figures/`)
//!   and the design-review PDF (`report/hhra-report.pdf`).
//! - `report`: the same for any parameter file (and review file, baseline design), to any
//!   PDF path.
//! - `figures`: every figure of the paper (SVG and PNG) into `report/figures/`.
//! - `ci`: every check, as CI runs it: `cargo fmt --check`, `cargo clippy -D warnings`,
//!   `cargo test -p hhra`, the Slurm check ([`slurm_check`]), the report's checks ([`report::check`]) and the notebooks
//!   (executed headless; stale stored outputs fail).
//! - `notebooks [--write] [--kernel-each]`: execute the evcxr notebooks, installing what is
//!   missing.
//! - `lab`: open the notebooks in JupyterLab with the Rust kernel, installing what is missing.
//! - `slurm-check`: the sharded runs as job arrays on a real (one-node) Slurm cluster,
//!   merged and compared bitwise with single runs ([`slurm_check`]).
//!
//! The xtask reaches the library as a crate (`hhra` is a dependency): it computes the study
//! once and presents it; it never runs the `hhra` binary but in `slurm-check`, whose
//! subject is the command line under a scheduler. polars lives here (for the
//! report's tables), never in the library.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

mod budget;
mod calibration_tables;
mod evcxr_install;
mod frequency_tables;
mod global_tables;
mod report;
mod review_tables;
mod salib_check;
mod slurm_check;
mod tables;

pub(crate) fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the root")
        .to_path_buf()
}

/// The target directory cargo builds into (`CARGO_TARGET_DIR`, else `target/`), absolute.
pub(crate) fn target_dir() -> PathBuf {
    let root = project_root();
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), |d| root.join(d))
}

/// cargo's bin directory (`$CARGO_HOME/bin`, else `~/.cargo/bin`), where the tools it
/// installs go.
pub(crate) fn cargo_bin() -> Result<PathBuf, String> {
    std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))
        .map(|h| h.join("bin"))
        .ok_or_else(|| "neither CARGO_HOME nor HOME is set".to_string())
}

pub(crate) fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(project_root());
    c
}

/// Runs a command, echoing it, and fails with its exit status.
pub(crate) fn run(step: &str, mut cmd: Command) -> Result<(), String> {
    let shown = format!(
        "{} {}",
        cmd.get_program().to_string_lossy(),
        cmd.get_args()
            .map(|a| a.to_string_lossy())
            .collect::<Vec<_>>()
            .join(" ")
    );
    eprintln!("\n==> [{step}] {shown}");
    let start = Instant::now();
    let status = cmd
        .status()
        .map_err(|e| format!("{step}: cannot start `{shown}`: {e}"))?;
    eprintln!("<== [{step}] {:.1} s", start.elapsed().as_secs_f64());
    if status.success() {
        Ok(())
    } else {
        Err(format!("{step} failed ({status}): `{shown}`"))
    }
}

fn reproduce(args: &[String]) -> Result<(), String> {
    let mut params: Vec<String> = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--params" => {
                params = vec![
                    "--params".into(),
                    it.next().ok_or("--params needs a file")?.clone(),
                ]
            }
            other => return Err(format!("reproduce: unknown argument `{other}`")),
        }
    }
    // the example calibration, the example review file's tolerances and requirements, and
    // its global sensitivity
    params.extend([
        "--calibration".into(),
        project_root()
            .join("data/calibration/example.toml")
            .to_string_lossy()
            .into_owned(),
        "--review".into(),
        project_root()
            .join("data/reviews/paper.toml")
            .to_string_lossy()
            .into_owned(),
        "--global".into(),
    ]);
    // the whole analysis, the review, the tables, the figures and the PDF
    report::report(&params)?;
    eprintln!(
        "\nreproduce: done; tables in data/generated/, figures in report/figures/, PDF in report/hhra-report.pdf"
    );
    Ok(())
}

/// `cargo xtask figures`: every figure of the paper (and the second-order ones unless
/// `--first-order-only`), drawn by the library from one study.
fn figures(args: &[String]) -> Result<(), String> {
    let (mut params, mut out, mut measured) = (None, None, Vec::new());
    let mut second_order = true;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or(format!("{a} needs a value")).cloned();
        match a.as_str() {
            "--params" => params = Some(PathBuf::from(value()?)),
            "--out" => out = Some(PathBuf::from(value()?)),
            "--measured" => {
                measured.push(hhra::plot::MeasuredResponse::from_spec(&value()?)?);
            }
            "--first-order-only" => second_order = false,
            other => return Err(format!("figures: unknown argument `{other}`")),
        }
    }
    let params = report::load_params(params.as_deref())?;
    let out = out.unwrap_or_else(|| project_root().join("report/figures"));
    let study = report::analyse(&params, second_order)?;
    report::figures(&study, &out, &measured)
}

fn ci() -> Result<(), String> {
    let mut clock = budget::Clock::start();
    clock.step("1/8 format", |step| {
        let mut fmt = cargo();
        fmt.args(["fmt", "--all", "--check"]);
        run(step, fmt)
    })?;
    // the notebooks' kernel builds while the steps before them leave a core idle
    let evcxr = evcxr_install::Background::start();
    clock.step("2/8 clippy", |step| {
        let mut clippy = cargo();
        clippy.args([
            "clippy",
            "--workspace",
            "--all-targets",
            "--",
            "-D",
            "warnings",
        ]);
        run(step, clippy)
    })?;
    // the library as its users build it: its documentation, every intra-doc link resolved,
    // and without the figures (`default-features = false`)
    clock.step("3/8 library", |step| {
        let mut doc = cargo();
        doc.args(["doc", "--no-deps", "-p", "hhra"])
            .env("RUSTDOCFLAGS", "-D warnings");
        run(step, doc)?;
        // (clippy, so that warnings fail without a RUSTFLAGS that would rebuild everything)
        let mut bare = cargo();
        bare.args([
            "clippy",
            "-p",
            "hhra",
            "--lib",
            "--no-default-features",
            "--",
            "-D",
            "warnings",
        ]);
        run(step, bare)
    })?;
    // the library's tests (xtask's own checks are the report's, below)
    clock.step("4/8 tests", |step| {
        let mut test = cargo();
        test.args(["test", "-p", "hhra"]);
        run(step, test)
    })?;
    // the command line under a real scheduler, with the binary the tests just built
    clock.step("5/8 slurm", |step| {
        eprintln!("\n==> [{step}] hhra's shards as Slurm job arrays, merged bitwise");
        // (a no-op after the tests; `cargo build --profile test` would rebuild faer and
        // hhra, 2 min, for the features the dev-dependencies do not unify)
        let mut build = cargo();
        build.args(["test", "-p", "hhra", "--no-run"]);
        run(step, build)?;
        let hhra = target_dir().join("debug/hhra");
        slurm_check::check(&["--hhra".into(), hhra.to_string_lossy().into_owned()])
    })?;
    clock.step("6/8 report", |step| {
        eprintln!("\n==> [{step}] the report's checks, through the library");
        report::check()
    })?;
    clock.step("7/8 salib", |step| {
        eprintln!("\n==> [{step}] the global indices against SALib");
        salib_check::check()
    })?;
    clock.step("8/8 notebooks", |step| {
        eprintln!("\n==> [{step}] executed headless, outputs compared with the stored ones");
        run_notebooks(false, false, evcxr)
    })?;
    clock.finish()?;
    eprintln!("\nci: all checks passed");
    Ok(())
}

const USAGE: &str = "usage: cargo xtask <task>

tasks:
  reproduce [--params FILE]   everything: data/generated/ (step responses, metrics,
                              first- and second-order sensitivities, checks, the review
                              of data/reviews/paper.toml, report tables), report/figures/
                              and report/hhra-report.pdf
  figures [--params FILE] [--out DIR] [--measured N=FILE.csv] [--first-order-only]
                              every figure of the paper, SVG and PNG (default
                              report/figures/)
  report [--params FILE] [--calibration FILE] [--review FILE [--baseline FILE]
         [--samples N] [--global [--global-samples N]]] [--out PDF]
                              the design-review PDF (default report/hhra-report.pdf);
                              --calibration puts the calibration to the rig (fit,
                              intervals, profiles, identifiability, validation) first;
                              with a review file, the review's verdicts, bands,
                              tornado charts, worst cases and validity come first;
                              --global adds the Sobol indices over the tolerance box
                              (conditions 3, 6, 9)
  notebooks [--write] [--kernel-each]
                              execute the notebooks headless (installs nbclient and
                              evcxr_jupyter if missing), one after another on one kept
                              build of hhra (target/evcxr/), in one kernel emptied
                              (`:clear`) between them, or each in its own; fails on
                              errors or stale outputs, or if an edited hhra is not
                              rebuilt
  lab [ARGS...]               open the notebooks in JupyterLab with the Rust kernel
                              (installs JupyterLab and evcxr_jupyter if missing); each
                              open notebook keeps a build of its own in target/evcxr/
  baseline                    this machine's time for CI's fixed baseline (s), which
                              scales the steps' budgets (xtask/src/budget.rs)
  salib-check                 hhra's Sobol indices of condition 9 (N = 1024) against
                              SALib's sobol.analyze on the same outputs (installs the
                              pinned SALib into .venv-notebooks/), and an independent
                              scramble against the first run's intervals
  slurm-check [--hhra PATH]   hhra review and hhra global as job arrays on a one-node
                              Slurm cluster of its own (installs Debian's slurm and
                              munge if missing), merged and compared bitwise with single
                              runs; the cluster is stopped after
  ci                          fmt check, clippy -D warnings, all tests";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("reproduce") => reproduce(&args[1..]),
        Some("ci") => ci(),
        Some("figures") => figures(&args[1..]),
        Some("report") => report::report(&args[1..]).map(|_| ()),
        Some("report-check") => report::check(),
        Some("salib-check") => salib_check::check(),
        Some("notebooks") => notebooks(&args[1..]),
        Some("lab") => lab(&args[1..]),
        Some("slurm-check") => slurm_check::check(&args[1..]),
        Some("baseline") => {
            println!("{:.3}", budget::baseline_s());
            Ok(())
        }
        Some("help" | "--help" | "-h") | None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown task `{other}`\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The notebooks' environment, installed where missing: nbclient (and, for `lab`,
/// JupyterLab) in the project-local virtual environment `.venv-notebooks/`, evcxr_jupyter
/// with cargo, and the Rust kernel's registration. Returns the environment's python and a
/// PATH with cargo's bin directory first.
struct NotebookEnv {
    python: PathBuf,
    path: std::ffi::OsString,
    /// Where the project's Rust kernelspec is ([`write_kernelspec`]): `JUPYTER_PATH`.
    jupyter_path: PathBuf,
}

/// The project's Python environment `.venv-notebooks/` (created if missing) with
/// `packages` (pip specifications, pinned) installed unless `modules` import already.
pub(crate) fn python_env(modules: &str, packages: &[&str]) -> Result<PathBuf, String> {
    let venv = project_root().join(".venv-notebooks");
    let python = venv.join("bin/python");
    if !python.exists() {
        eprintln!("python: creating {}", venv.display());
        let mut c = Command::new("python3");
        c.args(["-m", "venv"]).arg(&venv);
        run("python venv", c)?;
    }
    let imports = Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !imports {
        let mut c = Command::new(&python);
        c.args(["-m", "pip", "install", "--quiet"]).args(packages);
        run(&format!("pip install {}", packages.join(" ")), c)?;
    }
    Ok(python)
}

fn notebook_env(
    with_lab: bool,
    background: Option<evcxr_install::Background>,
) -> Result<NotebookEnv, String> {
    const JUPYTERLAB_VERSION: &str = "4.6.6";
    let root = project_root();
    let venv = root.join(".venv-notebooks");
    let python = python_env(
        "nbclient, nbformat",
        &["nbclient==0.11.0", "nbformat==5.11.1"],
    )?;
    if with_lab {
        python_env(
            "jupyterlab",
            &[&format!("jupyterlab=={JUPYTERLAB_VERSION}")],
        )?;
    }
    if let Some(install) = background {
        install.finish()?;
    }
    let evcxr = evcxr_install::ensure()?;
    let cargo_bin = cargo_bin()?;
    let mut reg = Command::new(&evcxr);
    reg.arg("--install");
    run("register the Rust kernel", reg)?;
    let jupyter_path = write_kernelspec(&python, &evcxr)?;
    let mut path = std::ffi::OsString::from(cargo_bin.as_os_str());
    path.push(":");
    path.push(venv.join("bin").as_os_str());
    path.push(":");
    path.push(std::env::var_os("PATH").unwrap_or_default());
    Ok(NotebookEnv {
        python,
        path,
        jupyter_path,
    })
}

/// The notebooks' work directories, one per running kernel (`xtask/evcxr_kernel.py`), under
/// the target directory so that `cargo clean` clears them.
fn evcxr_pool() -> PathBuf {
    target_dir().join("evcxr")
}

/// Writes the kernelspec `rust` that `cargo xtask notebooks` and `cargo xtask lab` run the
/// notebooks with (found first through `JUPYTER_PATH`, the directory returned): evcxr_jupyter
/// started by `xtask/evcxr_kernel.py` on a persistent work directory of [`evcxr_pool`], so
/// that hhra is built once for every notebook and every restart, not once per kernel.
fn write_kernelspec(python: &Path, evcxr: &Path) -> Result<PathBuf, String> {
    let jupyter = evcxr_pool().join("jupyter");
    let dir = jupyter.join("kernels/rust");
    // evcxr's own files (its logo, its version.txt: a kernel that finds another version
    // there installs itself over the spec), then the spec that starts it our way
    let mut install = Command::new(evcxr);
    install.arg("--install").env("JUPYTER_PATH", &jupyter);
    run("the Rust kernel for the notebooks' kept builds", install)?;
    let quote = |p: &Path| {
        let s = p.to_string_lossy();
        format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
    };
    let spec = format!(
        "{{\n  \"argv\": [{}, {}, {}, \"{{connection_file}}\"],\n  \"display_name\": \"Rust\",\n  \
         \"interrupt_mode\": \"message\",\n  \"language\": \"rust\",\n  \"env\": {{\"HHRA_EVCXR_POOL\": {}}}\n}}\n",
        quote(python),
        quote(&project_root().join("xtask/evcxr_kernel.py")),
        quote(evcxr),
        quote(&evcxr_pool()),
    );
    let path = dir.join("kernel.json");
    std::fs::write(&path, spec).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(jupyter)
}

/// `cargo xtask lab`: opens the notebooks in JupyterLab with the Rust kernel, both installed
/// into the project's environment (`.venv-notebooks/`, evcxr_jupyter) if missing. Extra
/// arguments go to `jupyter lab` (e.g. `--no-browser --port 8890`).
fn lab(args: &[String]) -> Result<(), String> {
    let env = notebook_env(true, None)?;
    let mut c = Command::new(&env.python);
    c.args(["-m", "jupyter", "lab", "--notebook-dir"])
        .arg(project_root().join("notebooks"))
        .args(args)
        .env("PATH", &env.path)
        .env("JUPYTER_PATH", &env.jupyter_path);
    run("jupyter lab", c)
}

/// `cargo xtask notebooks [--write] [--kernel-each]`: installs what is missing ([`notebook_env`]), executes
/// every notebook headless, and fails with the notebook, cell and error if one fails, or
/// (without `--write`) if a notebook's stored outputs are stale.
fn notebooks(args: &[String]) -> Result<(), String> {
    let (mut write, mut kernel_each) = (false, false);
    for a in args {
        match a.as_str() {
            "--write" => write = true,
            "--kernel-each" => kernel_each = true,
            other => {
                return Err(format!(
                    "notebooks: unknown argument `{other}` (it takes --write and --kernel-each)"
                ));
            }
        }
    }
    run_notebooks(write, kernel_each, None)
}

/// The notebooks executed (stored outputs written or checked, then the stale-build check),
/// one after another in one kernel emptied between them (`xtask/run_notebooks.py`), or each
/// in its own if `kernel_each`, after `background`'s install of evcxr_jupyter if one runs.
fn run_notebooks(
    write: bool,
    kernel_each: bool,
    background: Option<evcxr_install::Background>,
) -> Result<(), String> {
    let root = project_root();
    let env = notebook_env(false, background)?;
    let mut books: Vec<PathBuf> = std::fs::read_dir(root.join("notebooks"))
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ipynb"))
        .collect();
    books.sort();
    let mut c = Command::new(&env.python);
    c.arg(root.join("xtask/run_notebooks.py"))
        .arg(if write { "write" } else { "check" })
        .args(kernel_each.then_some("--kernel-each"))
        .args(&books)
        .env("PATH", &env.path)
        .env("JUPYTER_PATH", &env.jupyter_path);
    run("execute the notebooks", c)?;
    if write {
        return Ok(());
    }
    // the persistent build must never serve an edited hhra
    let mut c = Command::new(&env.python);
    c.arg(root.join("xtask/run_notebooks.py"))
        .arg("stale-check")
        .arg(&root)
        .arg(evcxr_pool().join("stale-check"))
        .env("PATH", &env.path)
        .env("JUPYTER_PATH", &env.jupyter_path);
    run("an edited hhra is rebuilt for the notebooks", c)
}
