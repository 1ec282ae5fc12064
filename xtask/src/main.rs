//! Project tasks, run as `cargo xtask <task>` (matklad's cargo-xtask pattern).
//!
//! - `reproduce`: the main job. Builds hhra in release and regenerates everything under
//!   `data/generated/` for the paper's parameters: the nine step responses and their
//!   metrics, the first-order sensitivity indices and δφ2 curves of all 23 parameters, the
//!   second-order interactions and ±10%/±20% checks, and every figure in `report/figures/`.
//! - `figures`: every figure of the paper (SVG and PNG) into `report/figures/`.
//! - `ci`: every check, as CI runs it: `cargo fmt --check`, `cargo clippy -D warnings`,
//!   `cargo test`.
//!
//! This crate has no dependencies so that it builds in seconds on a fresh machine.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the root")
        .to_path_buf()
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(project_root());
    c
}

/// Runs a command, echoing it, and fails with its exit status.
fn run(step: &str, mut cmd: Command) -> Result<(), String> {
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

fn hhra(args: &[&str]) -> Command {
    let mut c = cargo();
    c.args(["run", "--quiet", "--release", "--bin", "hhra", "--"])
        .args(args);
    c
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
    let out = project_root().join("data/generated");
    let out_s = out.to_string_lossy().to_string();
    let figs = project_root().join("report/figures");
    let figs_s = figs.to_string_lossy().to_string();
    let all = ["--condition", "all", "--out", &out_s];
    let steps: [(&str, Vec<&str>); 4] = [
        (
            "1/4 step responses of Table 2's nine conditions",
            [&["simulate"][..], &all].concat(),
        ),
        (
            "2/4 first-order sensitivities of the 23 parameters",
            [&["sensitivity"][..], &all].concat(),
        ),
        (
            "3/4 second-order sensitivities of the 276 pairs, ±10% and ±20% checks",
            [&["second-order"][..], &all].concat(),
        ),
        (
            "4/4 figures of the paper and of the second order",
            vec!["figures", "--out", &figs_s],
        ),
    ];
    for (label, mut args) in steps {
        args.extend(params.iter().map(String::as_str));
        run(label, hhra(&args))?;
    }
    eprintln!(
        "\nreproduce: done; tables in {}, figures in {}",
        out.display(),
        figs.display()
    );
    Ok(())
}

fn figures(args: &[String]) -> Result<(), String> {
    let mut fig: Vec<String> = vec!["figures".into()];
    let mut out = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--params" | "--out" | "--measured" => {
                out |= a == "--out";
                fig.push(a.clone());
                fig.push(it.next().ok_or(format!("{a} needs a value"))?.clone());
            }
            "--first-order-only" => fig.push(a.clone()),
            other => return Err(format!("figures: unknown argument `{other}`")),
        }
    }
    if !out {
        fig.push("--out".into());
        fig.push(
            project_root()
                .join("report/figures")
                .to_string_lossy()
                .to_string(),
        );
    }
    let refs: Vec<&str> = fig.iter().map(String::as_str).collect();
    run("figures of the paper", hhra(&refs))
}

fn ci() -> Result<(), String> {
    let mut fmt = cargo();
    fmt.args(["fmt", "--all", "--check"]);
    run("1/3 format", fmt)?;
    let mut clippy = cargo();
    clippy.args([
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ]);
    run("2/3 clippy", clippy)?;
    let mut test = cargo();
    test.args(["test", "--workspace"]);
    run("3/3 tests", test)?;
    eprintln!("\nci: all checks passed");
    Ok(())
}

const USAGE: &str = "usage: cargo xtask <task>

tasks:
  reproduce [--params FILE]   regenerate data/generated/ (step responses, metrics,
                              first- and second-order sensitivities, checks) and
                              report/figures/
  figures [--params FILE] [--out DIR] [--measured N=FILE.csv] [--first-order-only]
                              every figure of the paper, SVG and PNG (default
                              report/figures/)
  ci                          fmt check, clippy -D warnings, all tests";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("reproduce") => reproduce(&args[1..]),
        Some("ci") => ci(),
        Some("figures") => figures(&args[1..]),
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
