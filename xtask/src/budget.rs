//! CI's time budget: every step of `cargo xtask ci` has one, in seconds on the reference
//! machine (two cores, where the README's times were measured) for a fresh machine (empty
//! target directory and cargo home, so the tools' installs are in it). A slower machine is
//! not failed for being slow: the budgets are scaled by the machine's own time for a fixed
//! baseline, measured as CI starts ([`baseline_s`]) against the reference machine's
//! ([`REFERENCE_BASELINE_S`]). A step that takes more than [`OVER`] times its scaled budget
//! fails CI once every step has run, named with its time and its budget; a warm machine
//! (the build and the tools cached) simply stays far inside.

use std::time::Instant;

/// The steps of `cargo xtask ci`, in order, with their budgets (s) on the reference
/// machine, fresh: the measured times (README, "What a fresh machine costs": a2865a9,
/// baseline 0.79 s, so ×0.93) with some room. The report's includes installing typst's
/// Python binding (seconds; the CLI's `cargo install` took 13.1 min there); the notebooks'
/// includes waiting for evcxr_jupyter's install (8.1 min in the foreground there, now begun
/// in the background as CI starts) and building hhra's dependencies in evcxr (the first
/// notebook, 5.3 min). The Slurm check's includes installing Slurm and munge from Debian
/// (10 s) and linking the tests' hhra binary. The library's is a check build of its
/// dependencies with its own features (not the tests', so clippy's do not serve), rustdoc
/// on hhra and clippy on hhra without the `plot` feature: 85 s fresh at baseline 0.54 s
/// (2026-12-24), so some 135 s at the reference's speed.
pub const BUDGETS: [(&str, f64); 8] = [
    ("1/8 format", 30.0),
    ("2/8 clippy", 240.0),
    ("3/8 library", 180.0),
    ("4/8 tests", 840.0),
    ("5/8 slurm", 120.0),
    ("6/8 report", 180.0),
    ("7/8 salib", 180.0),
    ("8/8 notebooks", 1560.0),
];

/// A step fails the budget beyond this multiple of its scaled budget.
pub const OVER: f64 = 1.5;

/// [`baseline_s`] on the reference machine (`cargo xtask baseline`, built in the xtask
/// profile: 0.77-0.91 s over five runs, 2026-12-21; 1.50-1.62 s in the dev profile before).
pub const REFERENCE_BASELINE_S: f64 = 0.85;

/// The machine's time for a fixed workload (s): the step response of Table 2's condition 9
/// solved 200 times with DOP853 at rtol 1e-10, on one thread, the best of three runs. It is
/// the library's own hot loop, compiled as every CI step compiles it, so it scales with
/// what the steps spend their time in: the compiler and the solver.
pub fn baseline_s() -> f64 {
    use hhra::prelude::*;
    let condition = Condition::table2(9).expect("Table 2 has condition 9");
    let model = Model::new(&Params::paper(), &condition, OrificeLaw::SignedRoot)
        .expect("the paper's parameters are valid");
    let t = condition.output_times();
    let options = SolveOptions::with_rtol(1e-10);
    (0..3)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..200 {
                let sol = solve(&model, &model.initial_state(), &t, Method::Dop853, &options)
                    .expect("condition 9 solves");
                std::hint::black_box(sol);
            }
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The steps' clock: their times against their budgets at this machine's speed.
pub struct Clock {
    scale: f64,
    rows: Vec<(&'static str, f64, f64)>,
}

impl Clock {
    /// Measures the baseline and starts the clock.
    pub fn start() -> Self {
        let b = baseline_s();
        let scale = b / REFERENCE_BASELINE_S;
        eprintln!(
            "ci: baseline {b:.2} s against the reference machine's {REFERENCE_BASELINE_S:.2} s: \
             budgets ×{scale:.2}"
        );
        Self {
            scale,
            rows: Vec::new(),
        }
    }

    /// Runs step `name` (one of [`BUDGETS`]; `f` is given the name to show) and records
    /// its time.
    pub fn step(
        &mut self,
        name: &'static str,
        f: impl FnOnce(&str) -> Result<(), String>,
    ) -> Result<(), String> {
        let budget = BUDGETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, b)| *b)
            .ok_or_else(|| format!("ci: the step `{name}` has no budget in xtask/src/budget.rs"))?;
        let start = Instant::now();
        f(name)?;
        self.rows
            .push((name, start.elapsed().as_secs_f64(), budget * self.scale));
        Ok(())
    }

    /// Prints every step's time and budget; fails naming the steps beyond [`OVER`] times
    /// their budget.
    pub fn finish(&self) -> Result<(), String> {
        eprintln!("\nci: step times (budget at this machine's speed; fails beyond ×{OVER})");
        let mut over = Vec::new();
        for &(name, took, budget) in &self.rows {
            let verdict = if took > OVER * budget {
                over.push(format!("{name} took {took:.0} s, budget {budget:.0} s"));
                "OVER"
            } else {
                ""
            };
            eprintln!("  {name:<14} {took:>7.1} s   budget {budget:>6.0} s  {verdict}");
        }
        let total: f64 = self.rows.iter().map(|r| r.1).sum();
        eprintln!("  {:<14} {total:>7.1} s", "total");
        if over.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "ci: over budget by more than ×{OVER}: {}",
                over.join("; ")
            ))
        }
    }
}
