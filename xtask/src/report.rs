//! `cargo xtask report`: the design-review PDF, from the library's results.
//!
//! 1. [`analyse`] runs the whole study once through the library ([`Study::run_with`]: step
//!    responses, first- and second-order sensitivities, re-simulations) and writes its CSV
//!    files with the library's own writers ([`hhra::io::write_study`], the same columns as
//!    the `hhra` CLI writes).
//! 2. The figures are drawn from the same study ([`hhra::plot::render_all`]).
//! 3. polars builds the report's tables from the study's result types
//!    ([`crate::tables::Frames`]): the long tables as Parquet (the data product), and each
//!    table of the report as Parquet (numbers) and CSV (formatted, for typst).
//! 4. typst renders `report/hhra-report.typ` from those CSV files and the SVG figures, with
//!    the repository's fonts only; the date comes from `SOURCE_DATE_EPOCH` when set.

use std::path::{Path, PathBuf};
use std::time::Instant;

use hhra::condition::Condition;
use hhra::params::Params;
use hhra::sensitivity::SensitivityOptions;
use hhra::sensitivity::second_order::SecondOrderOptions;
use hhra::study::Study;

use hhra::ReviewFile;

use crate::calibration_tables::CalibrationFrames;
use crate::frequency_tables::FrequencyFrames;
use crate::global_tables::GlobalFrames;
use crate::review_tables::ReviewFrames;
use crate::tables::{Frames, parquet, sci, write_frames, write_table};
use crate::{project_root, run};

/// The typst compiler the report is rendered with.
const TYPST_VERSION: &str = "0.15.1";
/// typst's Python binding that carries [`TYPST_VERSION`], used when no typst CLI of that
/// version is on PATH.
const TYPST_BINDING: &str = "typst==0.15.2";

type R<T> = Result<T, String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The parameter set of `--params` (the paper's without), refused with the library's error.
pub fn load_params(path: Option<&Path>) -> R<Params> {
    match path {
        Some(p) => Params::load(p).map_err(|e| format!("the parameter file was refused: {e}")),
        None => Ok(Params::paper()),
    }
}

/// The paper's study of `params` over Table 2, with second order when asked: computed once,
/// for the files, the figures and the tables alike.
pub fn analyse(params: &Params, second_order: bool) -> R<Study> {
    let start = Instant::now();
    let second = SecondOrderOptions::default();
    let conditions = Condition::all();
    let study = Study::run_with(
        params,
        &conditions,
        &SensitivityOptions::default(),
        second_order.then_some(&second),
        |i, c| eprintln!("  [{}/{}] {} …", i + 1, conditions.len(), c.label()),
    )
    .map_err(err)?;
    eprintln!(
        "  study of {} conditions in {:.1} s",
        study.runs.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(study)
}

/// Draws every figure of `study` into `dir`.
pub fn figures(study: &Study, dir: &Path, measured: &[hhra::plot::MeasuredResponse]) -> R<()> {
    let start = Instant::now();
    let stems = hhra::plot::render_all(study, dir, measured).map_err(err)?;
    eprintln!(
        "  {} figures (SVG and PNG) in {} in {:.1} s",
        stems.len(),
        dir.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Builds every table of the report from `study` into `tables`; returns whether the
/// parameters are the paper's.
pub fn build_tables(study: &Study, tables: &Path) -> R<bool> {
    std::fs::create_dir_all(tables).map_err(err)?;
    let frames = Frames::new(study)?;
    write_frames(&frames, tables)?;
    for mut t in frames.report_tables()? {
        write_table(tables, &mut t)?;
    }
    frames.is_paper()
}

/// The typst compiler the report renders with, of the pinned version [`TYPST_VERSION`]:
/// the CLI when `typst --version` on PATH (or in cargo's bin) says so; otherwise the same
/// compiler from PyPI ([`TYPST_BINDING`], a prebuilt wheel: seconds to install where the
/// CLI's `cargo install` takes eight minutes), run by `xtask/typst_compile.py`, which takes
/// the CLI's arguments. The same inputs give the same bytes either way.
enum Typst {
    Cli(PathBuf),
    Binding(PathBuf),
}

impl Typst {
    /// `typst` as a command, ready for the CLI's arguments (`compile …`).
    fn command(&self) -> std::process::Command {
        match self {
            Typst::Cli(typst) => std::process::Command::new(typst),
            Typst::Binding(python) => {
                let mut c = std::process::Command::new(python);
                c.arg(project_root().join("xtask/typst_compile.py"));
                c
            }
        }
    }

    /// What `--version` prints, when it runs.
    fn version(&self) -> Option<String> {
        let o = self.command().arg("--version").output().ok()?;
        o.status
            .success()
            .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
    }

    /// Whether `--version` names the pinned compiler (`typst 0.15.1 …`).
    fn is_pinned(version: &str) -> bool {
        version
            .strip_prefix("typst ")
            .and_then(|v| v.split_whitespace().next())
            == Some(TYPST_VERSION)
    }
}

/// The pinned typst ([`Typst`]): a CLI of that version if there is one, else the binding,
/// installed into the project's Python environment where missing.
fn typst() -> R<Typst> {
    let in_cargo_bin = crate::cargo_bin().ok().map(|b| b.join("typst"));
    let clis = std::iter::once(PathBuf::from("typst")).chain(in_cargo_bin);
    let mut others = Vec::new();
    for cli in clis.map(Typst::Cli) {
        match cli.version() {
            Some(v) if Typst::is_pinned(&v) => return Ok(cli),
            Some(v) => others.push(v),
            None => {}
        }
    }
    if let Some(v) = others.first() {
        eprintln!(
            "typst: {v} is not the pinned {TYPST_VERSION}; rendering with {TYPST_BINDING} from PyPI"
        );
    }
    let python = crate::python_env("typst", &[TYPST_BINDING]).map_err(|e| {
        format!(
            "no typst {TYPST_VERSION} CLI was found and its Python binding could not be installed ({e}): \
             install Python 3 with pip and venv, or the CLI (`cargo install --locked typst-cli --version {TYPST_VERSION}`)"
        )
    })?;
    let binding = Typst::Binding(python);
    match binding.version() {
        Some(v) if Typst::is_pinned(&v) => Ok(binding),
        v => Err(format!(
            "{TYPST_BINDING} should carry typst {TYPST_VERSION}, but `xtask/typst_compile.py --version` gave {v:?}"
        )),
    }
}

/// FNV-1a 64-bit content hash of a file, as hex.
fn content_hash(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// The date for the title page: SOURCE_DATE_EPOCH when set, else today (UTC).
fn report_date() -> String {
    let secs = report_epoch();
    // civil date from days since 1970-01-01 (Howard Hinnant's algorithm)
    let z = secs.div_euclid(86400) + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

/// The report's time (s since 1970): `SOURCE_DATE_EPOCH` if set, else now.
fn report_epoch() -> i64 {
    std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.parse::<i64>().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs() as i64)
        })
}

/// Runs the analysis, builds the tables and renders the PDF; returns the typst inputs used.
pub fn report(args: &[String]) -> R<Inputs> {
    let root = project_root();
    let (mut params, mut out): (Option<PathBuf>, Option<PathBuf>) = (None, None);
    let (mut review, mut baseline, mut samples) = (None, None, None);
    let (mut global, mut global_samples) = (false, None);
    let mut calibration = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().ok_or(format!("{a} needs a value")).cloned();
        match a.as_str() {
            "--params" => params = Some(PathBuf::from(value()?)),
            "--out" => out = Some(PathBuf::from(value()?)),
            "--review" => review = Some(std::path::absolute(value()?).map_err(err)?),
            "--baseline" => baseline = Some(std::path::absolute(value()?).map_err(err)?),
            "--samples" => {
                let v = value()?;
                let n = v
                    .parse::<usize>()
                    .map_err(|_| format!("--samples `{v}`: a whole number of samples"))?;
                samples = Some(n);
            }
            "--global" => global = true,
            "--calibration" => {
                calibration = Some(std::path::absolute(value()?).map_err(err)?);
            }
            "--global-samples" => {
                let v = value()?;
                let n = v
                    .parse::<usize>()
                    .map_err(|_| format!("--global-samples `{v}`: a whole number of samples"))?;
                global_samples = Some(n);
            }
            other => return Err(format!("report: unknown argument `{other}`")),
        }
    }
    if review.is_none() && (baseline.is_some() || samples.is_some() || global) {
        return Err("report: --baseline, --samples and --global need --review FILE".into());
    }
    if global_samples.is_some() && !global {
        return Err("report: --global-samples needs --global".into());
    }
    let params_path = params
        .map(|p| std::path::absolute(p).map_err(err))
        .transpose()?;
    let pdf = std::path::absolute(out.unwrap_or_else(|| root.join("report/hhra-report.pdf")))
        .map_err(err)?;
    // tables beside the PDF, except for the default report, whose tables go to data/generated
    let default = pdf == root.join("report/hhra-report.pdf");
    let data = if default {
        root.join("data/generated")
    } else {
        pdf.with_extension("data")
    };
    let figures_dir = if default {
        root.join("report/figures")
    } else {
        data.join("figures")
    };
    // a malformed parameter or review file fails here, before anything is computed or written
    let params = load_params(params_path.as_deref())?;
    let calibration_file = calibration
        .as_deref()
        .map(|path| {
            hhra::calibration::CalibrationFile::load(path, &params)
                .map(|f| (file_name(path), f))
                .map_err(|e| e.to_string())
        })
        .transpose()?;
    let review_plan = review
        .as_deref()
        .map(|r| ReviewPlan::load(r, &params, baseline.as_deref(), samples))
        .transpose()?;
    let global_review = match (&review_plan, global) {
        (Some(plan), true) => {
            let mut r = plan.review.clone();
            if let Some(n) = global_samples {
                r.global
                    .set_samples(n)
                    .map_err(|e| format!("--global-samples: {e}"))?;
            }
            Some(r)
        }
        _ => None,
    };
    // find (or install) typst before the analysis, so that a missing tool fails early
    let typst = typst()?;
    eprintln!("\n==> [report 1/4] the study (library): responses, sensitivities, second order");
    let study = analyse(&params, true)?;
    std::fs::create_dir_all(&data).map_err(err)?;
    hhra::io::write_study(&study, &data).map_err(err)?;
    eprintln!("\n==> [report 2/4] figures");
    figures(&study, &figures_dir, &[])?;
    eprintln!("\n==> [report 3/4] tables (polars)");
    let tables = data.join("report");
    let is_paper = build_tables(&study, &tables)?;
    if let Some((name, file)) = &calibration_file {
        eprintln!("\n==> [report 3/4] the calibration (library), its figures and tables");
        calibration_section(
            &params,
            name,
            file,
            &data.join("calibration"),
            &figures_dir,
            &tables,
        )?;
    }
    if let Some(plan) = &review_plan {
        eprintln!("\n==> [report 3/4] the design review (library), its figures and tables");
        plan.run(&params, &data.join("review"), &figures_dir, &tables)?;
    }
    if let Some(r) = &global_review {
        eprintln!("\n==> [report 3/4] global sensitivity (library), its figures and tables");
        global_section(&params, r, &data.join("global"), &figures_dir, &tables)?;
    }
    // the frequency response, where the review file has a [frequency] section
    let frequency = review_plan
        .as_ref()
        .filter(|p| p.review.frequency.is_some());
    if let Some(plan) = frequency {
        eprintln!("\n==> [report 3/4] frequency response (library), its figures and tables");
        frequency_section(
            &params,
            &plan.review,
            &data.join("frequency"),
            &figures_dir,
            &tables,
        )?;
    }
    let (name, hash) = match &params_path {
        Some(p) => (
            p.file_name()
                .map_or("?".into(), |n| n.to_string_lossy().to_string()),
            content_hash(&std::fs::read(p).map_err(err)?),
        ),
        None => (
            "data/params/paper.toml (the paper's set)".to_string(),
            content_hash(&std::fs::read(root.join("data/params/paper.toml")).map_err(err)?),
        ),
    };
    let inputs: Inputs = vec![
        ("tables".into(), tables.to_string_lossy().into()),
        ("figures".into(), figures_dir.to_string_lossy().into()),
        ("params".into(), name),
        ("hash".into(), hash),
        ("version".into(), hhra::VERSION.into()),
        ("date".into(), report_date()),
        ("paper".into(), is_paper.to_string()),
        ("review".into(), review_plan.is_some().to_string()),
        ("global".into(), global_review.is_some().to_string()),
        ("frequency".into(), frequency.is_some().to_string()),
        ("calibration".into(), calibration_file.is_some().to_string()),
        (
            "calibration_file".into(),
            calibration_file
                .as_ref()
                .map_or(String::new(), |(n, _)| n.clone()),
        ),
        (
            "review_file".into(),
            review_plan
                .as_ref()
                .map_or(String::new(), |p| p.name.clone()),
        ),
        (
            "baseline".into(),
            review_plan
                .as_ref()
                .and_then(|p| p.baseline.as_ref())
                .map_or(String::new(), |b| b.name.clone()),
        ),
    ];
    eprintln!("\n==> [report 4/4] PDF (typst)");
    render(&typst, &inputs, &pdf, "typst compile")?;
    println!("report: {}", pdf.display());
    Ok(inputs)
}

/// The design review of a report: the review file, and the baseline design's parameters
/// and review (the same file, read against the baseline's nominal values).
struct ReviewPlan {
    name: String,
    review: ReviewFile,
    baseline: Option<Baseline>,
}

struct Baseline {
    name: String,
    params: Params,
    review: ReviewFile,
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map_or("?".into(), |n| n.to_string_lossy().to_string())
}

impl ReviewPlan {
    /// Reads the review file (and the baseline's parameter file), refusing either with the
    /// library's error before anything is computed.
    fn load(
        path: &Path,
        params: &Params,
        baseline: Option<&Path>,
        samples: Option<usize>,
    ) -> R<Self> {
        let refused = |e: hhra::error::Error| format!("the review file was refused: {e}");
        let mut review = ReviewFile::load(path, params).map_err(refused)?;
        if let Some(n) = samples {
            review
                .spread
                .set_samples(n)
                .map_err(|e| format!("--samples: {e}"))?;
        }
        let baseline = baseline
            .map(|b| {
                let p = Params::load(b)
                    .map_err(|e| format!("the baseline parameter file was refused: {e}"))?;
                let r = review.load_for(path, &p).map_err(refused)?;
                Ok::<_, String>(Baseline {
                    name: file_name(b),
                    params: p,
                    review: r,
                })
            })
            .transpose()?;
        Ok(Self {
            name: file_name(path),
            review,
            baseline,
        })
    }

    /// Reviews the design (and the baseline) under Table 2's nine conditions through the
    /// library, writes the review's CSV files into `dir` (the `hhra review` files), its
    /// figures into `figures` and its tables (polars) into `tables`.
    fn run(&self, params: &Params, dir: &Path, figures: &Path, tables: &Path) -> R<()> {
        let numbers: Vec<usize> = (1..=9).collect();
        let options = SensitivityOptions::default();
        let law = hhra::model::OrificeLaw::SignedRoot;
        let review = |name: &str, p: &Params, r: &ReviewFile| {
            let start = Instant::now();
            let on_condition = |n: usize| eprintln!("  {name}: condition {n} …");
            let reviews = r
                .step_review(p, law, &options)
                .conditions(&numbers, &on_condition, &|| {})
                .map_err(|e| format!("{name}: {e}"))?;
            eprintln!(
                "  {name}: {} conditions, {} Monte Carlo samples each, in {:.1} s",
                reviews.len(),
                r.spread.monte_carlo.samples,
                start.elapsed().as_secs_f64()
            );
            Ok::<_, String>(reviews)
        };
        let reviews = review("review", params, &self.review)?;
        let base = match &self.baseline {
            Some(b) => Some(review("baseline", &b.params, &b.review)?),
            None => None,
        };
        std::fs::create_dir_all(dir).map_err(err)?;
        hhra::review::csv::write_review(dir, &reviews).map_err(err)?;
        if let Some(base) = &base {
            hhra::review::csv::write_review(&dir.join("baseline"), base).map_err(err)?;
            hhra::review::csv::write_comparison(&dir.join("comparison.csv"), &reviews, base)
                .map_err(err)?;
        }
        let stems = hhra::plot::render_review(&reviews, figures).map_err(err)?;
        eprintln!("  review figures: {}", stems.join(", "));
        let frames = ReviewFrames::new(&reviews, base.as_deref(), &self.review)?;
        for (stem, mut df) in frames.long_tables() {
            parquet(&tables.join(format!("{stem}.parquet")), &mut df)?;
        }
        for mut t in frames.tables()? {
            write_table(tables, &mut t)?;
        }
        Ok(())
    }
}

/// The conditions of the report's global section: the largest step at each load.
pub const GLOBAL_CONDITIONS: [usize; 3] = [3, 6, 9];

/// The global sensitivity of `params` over `review`'s tolerance box at
/// [`GLOBAL_CONDITIONS`] through the library: its CSV files into `dir` (the `hhra global`
/// files), its figures into `figures` and its tables (polars) into `tables`.
fn global_section(
    params: &Params,
    review: &ReviewFile,
    dir: &Path,
    figures: &Path,
    tables: &Path,
) -> R<()> {
    let options = SensitivityOptions::default();
    let start = Instant::now();
    let results = GLOBAL_CONDITIONS
        .iter()
        .map(|&n| {
            eprintln!("  global: condition {n} …");
            let plan = review.global_plan(params, n, hhra::model::OrificeLaw::SignedRoot, &options);
            hhra::global::global_condition(&plan, &|| {}).map_err(|e| format!("global {n}: {e}"))
        })
        .collect::<R<Vec<_>>>()?;
    eprintln!(
        "  global: {} conditions at N = {} in {:.1} s",
        results.len(),
        review.global.samples,
        start.elapsed().as_secs_f64()
    );
    std::fs::create_dir_all(dir).map_err(err)?;
    hhra::global::csv::write_global(dir, &results).map_err(err)?;
    let stems = hhra::plot::render_global(&results, figures).map_err(err)?;
    eprintln!("  global figures: {}", stems.join(", "));
    let frames = GlobalFrames::new(&results)?;
    write_section(tables, frames.long_tables(), frames.tables()?)
}

/// A section's long tables as Parquet and its report tables (CSV and Parquet) into `dir`.
fn write_section(
    dir: &Path,
    long: Vec<(&'static str, polars::prelude::DataFrame)>,
    report_tables: Vec<crate::tables::Table>,
) -> R<()> {
    for (stem, mut df) in long {
        parquet(&dir.join(format!("{stem}.parquet")), &mut df)?;
    }
    for mut t in report_tables {
        write_table(dir, &mut t)?;
    }
    Ok(())
}

/// The frequency review of `params` under `review`'s `[frequency]` section through the
/// library: its CSV files into `dir` (the `hhra frequency --review` files), its figures
/// into `figures` and its tables (polars) into `tables`.
fn frequency_section(
    params: &Params,
    review: &ReviewFile,
    dir: &Path,
    figures: &Path,
    tables: &Path,
) -> R<()> {
    let start = Instant::now();
    let law = hhra::model::OrificeLaw::SignedRoot;
    let r = hhra::frequency::review::review_frequency(
        params,
        &review.spread,
        &review.frequency_or_default(),
        law,
        1e-9,
        &|| {},
    )
    .map_err(|e| format!("frequency: {e}"))?;
    eprintln!(
        "  frequency: {} frequencies, {} Monte Carlo samples in {:.1} s",
        r.response.points.len(),
        r.samples,
        start.elapsed().as_secs_f64()
    );
    std::fs::create_dir_all(dir).map_err(err)?;
    hhra::io::with_file(&dir.join("frequency.csv"), |w| {
        hhra::frequency::csv::write_frequency(w, &r.response)
    })
    .map_err(err)?;
    hhra::io::with_file(&dir.join("bandwidth.csv"), |w| {
        hhra::frequency::csv::write_bandwidth(w, &r.response)
    })
    .map_err(err)?;
    hhra::frequency::csv::write_frequency_review(dir, &r).map_err(err)?;
    let sigma = review.spread.sigma_si();
    let stems = hhra::plot::render_frequency(
        &r.response,
        &r.settings,
        &review.spread.nominal(params).alpha_si(),
        Some(hhra::plot::FrequencyUncertainty {
            sigma_si: &sigma,
            band: &r.band,
        }),
        figures,
    )
    .map_err(err)?;
    eprintln!("  frequency figures: {}", stems.join(", "));
    let frames = FrequencyFrames::new(&r)?;
    write_section(tables, frames.long_tables(), frames.tables()?)
}

/// The calibration of `file` from `params` through the library (with the profiles): its
/// `hhra calibrate` files into `dir`, its figures into `figures` and its tables (polars)
/// into `tables`.
fn calibration_section(
    params: &Params,
    name: &str,
    file: &hhra::calibration::CalibrationFile,
    dir: &Path,
    figures: &Path,
    tables: &Path,
) -> R<()> {
    use hhra::calibration::{Calibration, RunOptions, profile::ProfileOptions};
    let start = Instant::now();
    let options = RunOptions {
        profiles: Some(ProfileOptions::default()),
        ..RunOptions::default()
    };
    let c = Calibration::run(params, file, &options).map_err(|e| format!("calibration: {e}"))?;
    eprintln!(
        "  calibration: {} parameters, χ²/dof = {:.3}, with profiles in {:.1} s",
        c.fit().params.len(),
        c.fit().reduced_chi2(),
        start.elapsed().as_secs_f64()
    );
    std::fs::create_dir_all(dir).map_err(err)?;
    c.write(dir).map_err(err)?;
    let stems = hhra::plot::render_calibration(
        c.fit(),
        &c.validations,
        &c.whiteness,
        &c.identifiability,
        &c.profiles,
        figures,
    )
    .map_err(err)?;
    eprintln!("  calibration figures: {}", stems.join(", "));
    let frames = CalibrationFrames::new(&c, name)?;
    write_section(tables, frames.long_tables(), frames.tables()?)
}

/// The `--input key=value` pairs of one rendering.
type Inputs = Vec<(String, String)>;

/// Renders `report/hhra-report.typ` to `pdf` with the repository's fonts only.
fn render(typst: &Typst, inputs: &Inputs, pdf: &Path, step: &str) -> R<()> {
    let root = project_root();
    let mut c = typst.command();
    c.current_dir(&root)
        .args([
            "compile",
            "--root",
            "/",
            "--ignore-system-fonts",
            "--font-path",
        ])
        .arg(root.join("assets/fonts"))
        // the PDF's creation date is the report's day, so the same inputs on the same day
        // give the same bytes (typst would stamp the second)
        .arg("--creation-timestamp")
        .arg(
            report_epoch()
                .div_euclid(86400)
                .saturating_mul(86400)
                .to_string(),
        );
    for (k, v) in inputs {
        c.args(["--input", &format!("{k}={v}")]);
    }
    c.arg(root.join("report/hhra-report.typ")).arg(pdf);
    run(step, c)
}

/// CI's checks of the report: a malformed parameter file fails with the library's error
/// before anything is computed; the report's tables hold the numbers the library computes
/// (checked against a solve and a review of one condition done here, and against the
/// paper's printed ratio); the same inputs render to a byte-identical PDF, review pages
/// included.
pub fn check() -> R<()> {
    let root = project_root();
    let dir = root.join("target/ci-report");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(err)?;
    // 1. a malformed file is refused first
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "S1 = 0.12\nd1 = -0.068\n").map_err(err)?;
    let bad_pdf = dir.join("bad.pdf");
    let e = match report(&[
        "--params".into(),
        bad.to_string_lossy().into(),
        "--out".into(),
        bad_pdf.to_string_lossy().into(),
    ]) {
        Ok(_) => return Err("report-check: a negative pitch diameter was not refused".into()),
        Err(e) => e,
    };
    if !(e.contains("line 2") && e.contains("`d1`") && e.contains("(0, ∞) m")) {
        return Err(format!("report-check: unexpected refusal message: {e}"));
    }
    if bad_pdf.exists() || bad_pdf.with_extension("data").exists() {
        return Err("report-check: something was computed or rendered for a refused file".into());
    }
    eprintln!("report-check: a malformed parameter file is refused first: {e}");
    // 2. the report of the paper's parameters
    let pdf = dir.join("hhra-report.pdf");
    // SAFETY of the environment: single-threaded here; fixes the date for reproducibility
    unsafe { std::env::set_var("SOURCE_DATE_EPOCH", "1765584000") };
    let review_file = root.join("data/reviews/paper.toml");
    const CHECK_SAMPLES: usize = 400;
    const CHECK_GLOBAL_SAMPLES: usize = 64;
    let inputs = report(&[
        "--out".into(),
        pdf.to_string_lossy().into(),
        "--review".into(),
        review_file.to_string_lossy().into(),
        "--samples".into(),
        CHECK_SAMPLES.to_string(),
        "--global".into(),
        "--global-samples".into(),
        CHECK_GLOBAL_SAMPLES.to_string(),
        "--calibration".into(),
        root.join("data/calibration/example.toml")
            .to_string_lossy()
            .into(),
    ])?;
    let tables = pdf.with_extension("data").join("report");
    // the calibration's estimates table against a fit of the example done here
    let example = hhra::calibration::CalibrationFile::load(
        root.join("data/calibration/example.toml"),
        &Params::paper(),
    )
    .map_err(err)?;
    let fit = hhra::calibration::fit(
        &Params::paper(),
        &example,
        &hhra::calibration::FitOptions::default(),
    )
    .map_err(err)?;
    let want = format!("beta_e,Pa,{:.4e},{:.5e},", fit.initial[0], fit.estimate[0]);
    let estimates =
        std::fs::read_to_string(tables.join("calibration_estimates.csv")).map_err(err)?;
    if !estimates.lines().any(|l| l.starts_with(&want)) {
        return Err(format!(
            "report-check: the example's fit of beta_e starts `{want}`, the estimates table says `{}`",
            estimates.lines().nth(1).unwrap_or("")
        ));
    }
    eprintln!("report-check: the calibration table holds the library's estimate of beta_e");
    // the review's verdict table against the library's review of condition 7, done here
    let mut rv = ReviewFile::load(&review_file, &Params::paper()).map_err(err)?;
    rv.spread.monte_carlo.samples = CHECK_SAMPLES;
    let law = hhra::model::OrificeLaw::SignedRoot;
    let paper = Params::paper();
    let options = SensitivityOptions::default();
    let c7 = rv
        .step_review(&paper, law, &options)
        .condition(7, &|| {})
        .map_err(err)?;
    let rise = c7.metric(hhra::review::Metric::RiseTime);
    let want_cell = crate::review_tables::verdict_cell(
        rise.verdict.name(),
        rise.yield_mc.map_or(f64::NAN, |y| y.0),
        rise.samples_to_decide.map(|n| n as i64),
    );
    let verdicts = std::fs::read_to_string(tables.join("review_verdicts.csv")).map_err(err)?;
    let row = verdicts
        .lines()
        .find(|l| l.starts_with("rise time"))
        .ok_or("no rise-time row in review_verdicts.csv")?;
    // the header is requirement,cond. 1,…,cond. 9
    let cell = row.split(',').nth(7).unwrap_or("");
    if cell != want_cell {
        return Err(format!(
            "report-check: the review's rise time at condition 7 is `{want_cell}`, the verdict table says `{cell}` (row `{row}`)"
        ));
    }
    eprintln!(
        "report-check: the verdict table holds the library's review of condition 7: {want_cell}"
    );
    // the global table's Σ S1 of φ2 at 300 ms, condition 9, against a separate run here
    rv.global.set_samples(CHECK_GLOBAL_SAMPLES).map_err(err)?;
    let g9 = hhra::global::global_condition(&rv.global_plan(&paper, 9, law, &options), &|| {})
        .map_err(err)?;
    let last = g9.phi2.len().checked_sub(1).ok_or("no output time")?;
    let want_sum = format!("{:.3}", g9.phi2_s1_sum(last));
    let phi2 = std::fs::read_to_string(tables.join("global_phi2.csv")).map_err(err)?;
    let row = phi2
        .lines()
        .find(|l| l.starts_with("9,300,"))
        .ok_or("no row of condition 9 at 300 ms in global_phi2.csv")?;
    if row.split(',').nth(2) != Some(want_sum.as_str()) {
        return Err(format!(
            "report-check: Σ S1 of φ2 at 300 ms, condition 9, is {want_sum}, the global table says `{row}`"
        ));
    }
    eprintln!("report-check: the global table holds the library's Σ S1 at condition 9: {want_sum}");
    // the frequency table's bandwidth against a separate measurement here
    let f = rv
        .frequency
        .clone()
        .ok_or("the example review has no [frequency] section")?;
    let plant = hhra::frequency::Plant::new(
        &Params::paper(),
        hhra::frequency::review::settings_of(&f, law),
    )
    .map_err(err)?;
    let points = hhra::frequency::response(&plant, &f.freqs, false, &|| {}).map_err(err)?;
    let bw = hhra::frequency::bandwidth_values(&plant, &points).map_err(err)?[0].value;
    let want_bw = format!("bandwidth_hz,{bw:.4},");
    let verdicts = std::fs::read_to_string(tables.join("frequency_verdicts.csv")).map_err(err)?;
    if !verdicts.lines().any(|l| l.starts_with(&want_bw)) {
        return Err(format!(
            "report-check: the bandwidth is {bw:.4} Hz, the frequency table says `{}`",
            verdicts.lines().nth(1).unwrap_or("")
        ));
    }
    eprintln!("report-check: the frequency table holds the library's bandwidth: {bw:.4} Hz");
    // the library's own I_E of K_d at condition 9, computed here by a separate solve
    let c = Condition::table2(9).map_err(err)?;
    let m = hhra::model::Model::new(&Params::paper(), &c, hhra::model::OrificeLaw::SignedRoot)
        .map_err(err)?;
    let s = hhra::sensitivity::first_order(
        &m,
        &hhra::params::ParamId::ALL,
        &c.output_times(),
        &SensitivityOptions::default(),
    )
    .map_err(err)?;
    let kd = s
        .index_of(hhra::params::ParamId::Kd)
        .ok_or("K_d missing from the solve of all 23 parameters")?;
    let wide = std::fs::read_to_string(tables.join("indices_wide.csv")).map_err(err)?;
    let want = sci(kd);
    let row = wide
        .lines()
        .find(|l| l.starts_with("α17"))
        .ok_or("no α17 row in indices_wide.csv")?;
    if !row.contains(&want) {
        return Err(format!(
            "report-check: I_E of K_d at condition 9 is {want}, the report's table says `{row}`"
        ));
    }
    // the ratio of A_p at condition 8 against the paper's eq. (29), from src/paper.rs
    let printed = hhra::paper::printed_ratio(8, hhra::params::ParamId::Ap)
        .ok_or("src/paper.rs has no ratio of A_p at condition 8")?;
    let ratios = std::fs::read_to_string(tables.join("ratios.csv")).map_err(err)?;
    let ap8 = ratios
        .lines()
        .find(|l| l.starts_with("8,(29),A_p"))
        .ok_or("no ratio of A_p at condition 8")?;
    let ours: f64 = ap8
        .split(',')
        .nth(4)
        .and_then(|v| v.parse().ok())
        .ok_or("bad ratio row")?;
    if (ours - printed).abs() / printed > hhra::paper::RATIO_TOLERANCE {
        return Err(format!(
            "report-check: ratio of A_p at condition 8 is {ours}, the paper's eq. (29) says {printed}"
        ));
    }
    if let Ok(o) = std::process::Command::new("pdftotext")
        .arg(&pdf)
        .arg("-")
        .output()
        && o.status.success()
    {
        let text = String::from_utf8_lossy(&o.stdout);
        if !text.contains(&want) {
            return Err(format!(
                "report-check: the PDF's text lacks I_E(K_d) = {want}"
            ));
        }
        eprintln!("report-check: the PDF's text holds I_E(K_d, condition 9) = {want}");
    }
    // 3. byte-identical: render the same tables again
    let again = dir.join("again.pdf");
    render(&typst()?, &inputs, &again, "typst compile (again)")?;
    if std::fs::read(&pdf).map_err(err)? != std::fs::read(&again).map_err(err)? {
        return Err("report-check: the same inputs gave different PDFs".into());
    }
    eprintln!("report-check: the same inputs give a byte-identical PDF");
    Ok(())
}
