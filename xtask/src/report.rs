//! `cargo xtask report`: the design-review PDF.
//!
//! 1. The `hhra` binary (release) runs the analysis: step responses, first- and
//!    second-order sensitivities, re-simulations, figures. Its CSV files are the
//!    library's numbers.
//! 2. polars reads them and builds the report's tables (Table 1 with deviations, Table 2,
//!    step metrics, I_E with ranks, the ratios of eqs. 25/27/29 beside the paper's,
//!    strongest interactions, first- vs second-order errors, and the summary page), written
//!    as CSV and Parquet.
//! 3. typst renders `report/hhra-report.typ` from those CSV files and the SVG figures, with
//!    the repository's fonts only; the date comes from `SOURCE_DATE_EPOCH` when set.

use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{cargo, hhra, project_root, run};

/// typst version installed when none is on PATH.
const TYPST_VERSION: &str = "0.15.1";

type R<T> = Result<T, String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn read(dir: &Path, name: &str) -> R<DataFrame> {
    let path = dir.join(name);
    CsvReadOptions::default()
        .with_has_header(true)
        .with_infer_schema_length(None)
        .try_into_reader_with_file_path(Some(path.clone()))
        .and_then(|r| r.finish())
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn f64s(df: &DataFrame, name: &str) -> R<Vec<f64>> {
    let c = df
        .column(name)
        .map_err(err)?
        .cast(&DataType::Float64)
        .map_err(err)?;
    Ok(c.f64()
        .map_err(err)?
        .iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}

fn strs(df: &DataFrame, name: &str) -> R<Vec<String>> {
    let c = df
        .column(name)
        .map_err(err)?
        .cast(&DataType::String)
        .map_err(err)?;
    Ok(c.str()
        .map_err(err)?
        .iter()
        .map(|v| v.unwrap_or("").to_string())
        .collect())
}

/// Writes a table as CSV (for typst) and Parquet (for everyone else).
fn write(dir: &Path, stem: &str, df: &mut DataFrame) -> R<()> {
    let csv = dir.join(format!("{stem}.csv"));
    let mut f = File::create(&csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    CsvWriter::new(&mut f)
        .include_header(true)
        .finish(df)
        .map_err(err)?;
    let pq = dir.join(format!("{stem}.parquet"));
    let f = File::create(&pq).map_err(|e| format!("{}: {e}", pq.display()))?;
    ParquetWriter::new(f).finish(df).map_err(err)?;
    Ok(())
}

fn sci(v: f64) -> String {
    format!("{v:.3e}")
}

/// Builds every table of the report from the CSV files in `data` into `tables`.
pub fn build_tables(data: &Path, tables: &Path) -> R<bool> {
    std::fs::create_dir_all(tables).map_err(err)?;
    // Table 1 and the auxiliary parameters, with deviations from the paper
    let params = read(data, "params.csv")?;
    let kind = strs(&params, "kind")?;
    let (value, paper) = (f64s(&params, "value")?, f64s(&params, "paper_value")?);
    let is_paper = value.iter().zip(&paper).all(|(a, b)| a == b);
    let rows: Vec<usize> = (0..kind.len()).filter(|&i| kind[i] == "alpha").collect();
    let aux: Vec<usize> = (0..kind.len()).filter(|&i| kind[i] == "aux").collect();
    let pick = |v: &[String], idx: &[usize]| idx.iter().map(|&i| v[i].clone()).collect::<Vec<_>>();
    let dev = |i: usize| {
        if value[i] == paper[i] {
            "—".to_string()
        } else if paper[i] != 0.0 {
            format!("{:+.2}%", 100.0 * (value[i] - paper[i]) / paper[i])
        } else {
            "changed".to_string()
        }
    };
    let fmt_num = |v: f64| {
        if v != 0.0 && !(1e-3..1e5).contains(&v.abs()) {
            format!("{v:.4e}")
        } else {
            format!("{v}")
        }
    };
    let mut t1 = df!(
        "α" => rows.iter().map(|i| format!("α{}", i + 1)).collect::<Vec<_>>(),
        "symbol" => pick(&strs(&params, "symbol")?, &rows),
        "description" => pick(&strs(&params, "description")?, &rows),
        "unit" => pick(&strs(&params, "unit")?, &rows),
        "group" => pick(&strs(&params, "group")?, &rows),
        "value" => rows.iter().map(|&i| fmt_num(value[i])).collect::<Vec<_>>(),
        "paper" => rows.iter().map(|&i| fmt_num(paper[i])).collect::<Vec<_>>(),
        "deviation" => rows.iter().map(|&i| dev(i)).collect::<Vec<_>>(),
    )
    .map_err(err)?;
    write(tables, "parameters", &mut t1)?;
    let mut ta = df!(
        "symbol" => pick(&strs(&params, "symbol")?, &aux),
        "description" => pick(&strs(&params, "description")?, &aux),
        "unit" => pick(&strs(&params, "unit")?, &aux),
        "value" => aux.iter().map(|&i| fmt_num(value[i])).collect::<Vec<_>>(),
        "paper (MODEL.md)" => aux.iter().map(|&i| fmt_num(paper[i])).collect::<Vec<_>>(),
    )
    .map_err(err)?;
    write(tables, "auxiliary", &mut ta)?;

    // Table 2 and the step metrics
    let m = read(data, "metrics.csv")?;
    let cond = strs(&m, "condition")?;
    let (amp, load) = (f64s(&m, "amplitude_deg")?, f64s(&m, "load_nm")?);
    let mut t2 = df!("condition" => cond.clone(), "amplitude [°]" => amp.clone(), "load torque [N·m]" => load.clone())
        .map_err(err)?;
    write(tables, "conditions", &mut t2)?;
    let scale = |name: &str, k: f64| -> R<Vec<String>> {
        Ok(f64s(&m, name)?
            .iter()
            .map(|v| format!("{:.3}", v * k))
            .collect())
    };
    let mut tm = df!(
        "condition" => cond.clone(),
        "rise time [ms]" => scale("rise_time_s", 1e3)?,
        "overshoot [%]" => scale("overshoot_pct", 1.0)?,
        "settling 2% [ms]" => scale("settling_time_s", 1e3)?,
        "final error [mrad]" => scale("final_error_rad", 1e3)?,
        "peak p1 [MPa]" => scale("peak_p1_pa", 1e-6)?,
        "peak p2 [MPa]" => scale("peak_p2_pa", 1e-6)?,
    )
    .map_err(err)?;
    write(tables, "step_metrics", &mut tm)?;

    // I_E per parameter and condition, with ranks
    let ix = read(data, "indices.csv")?;
    let (ic, iname, ie, rank) = (
        strs(&ix, "condition")?,
        strs(&ix, "name")?,
        f64s(&ix, "ie_rad_s")?,
        strs(&ix, "rank")?,
    );
    let isym = strs(&ix, "symbol")?;
    let index_no = strs(&ix, "index")?;
    let mut wide: Vec<Column> = Vec::new();
    let pnames: Vec<String> = (0..ic.len())
        .filter(|&k| ic[k] == cond[0])
        .map(|k| format!("α{} {}", index_no[k], isym[k]))
        .collect();
    wide.push(Column::new("parameter".into(), pnames.clone()));
    for c in &cond {
        let cells: Vec<String> = (0..ic.len())
            .filter(|&k| &ic[k] == c)
            .map(|k| format!("{} ({})", sci(ie[k]), rank[k]))
            .collect();
        wide.push(Column::new(format!("cond. {c}").into(), cells));
    }
    let mut tw = DataFrame::new_infer_height(wide).map_err(err)?;
    write(tables, "indices_wide", &mut tw)?;
    let mut tl = ix.clone();
    write(tables, "indices", &mut tl)?;

    // the paper's ratios
    let ie_of = |c: usize, name: &str| -> Option<f64> {
        (0..ic.len())
            .find(|&k| ic[k] == c.to_string() && iname[k] == name)
            .map(|k| ie[k])
    };
    let (mut rc, mut req, mut rp, mut rpaper, mut rh, mut rdev) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for r in hhra::paper::RATIOS {
        let (c, eq) = (r.condition, r.equation);
        let Some(top) = ie_of(c, "K_d") else { continue };
        for &(param, paper_ratio) in r.ratios {
            let name = param.info().key;
            let Some(v) = ie_of(c, name) else { continue };
            let ours = top / v;
            rc.push(c as i64);
            req.push(eq.to_string());
            rp.push(name.to_string());
            rh.push(format!("{ours:.3}"));
            if is_paper {
                rpaper.push(format!("{paper_ratio}"));
                rdev.push(format!(
                    "{:+.2}%",
                    100.0 * (ours - paper_ratio) / paper_ratio
                ));
            } else {
                rpaper.push("(other parameters)".to_string());
                rdev.push("—".to_string());
            }
        }
    }
    let mut tr = df!("condition" => rc, "eq." => req, "parameter" => rp, "paper" => rpaper, "hhra" => rh, "deviation" => rdev)
        .map_err(err)?;
    write(tables, "ratios", &mut tr)?;

    // first-order rise-time changes for a +10% tolerance
    let rt = read(data, "rise_time_sensitivity.csv")?;
    let (rtc, rtn, rtv) = (
        strs(&rt, "condition")?,
        strs(&rt, "name")?,
        f64s(&rt, "delta_rise_time_ms")?,
    );

    // summary: the five most sensitive parameters per load at 90°, with Δt_r
    let (mut sl, mut sr, mut sp, mut si, mut sd) = (vec![], vec![], vec![], vec![], vec![]);
    for (c, l) in [(2usize, "0"), (5, "100"), (8, "200")] {
        let mut ks: Vec<usize> = (0..ic.len()).filter(|&k| ic[k] == c.to_string()).collect();
        ks.sort_by(|a, b| ie[*b].total_cmp(&ie[*a]));
        for (r, &k) in ks.iter().take(6).enumerate() {
            sl.push(format!("{l} N·m"));
            sr.push((r + 1) as i64);
            sp.push(format!("α{} {}", index_no[k], isym[k]));
            si.push(sci(ie[k]));
            let d = (0..rtc.len())
                .find(|&q| rtc[q] == c.to_string() && rtn[q] == iname[k])
                .map(|q| rtv[q]);
            sd.push(d.map_or("—".to_string(), |d| format!("{d:+.2}")));
        }
    }
    let mut ts = df!("load" => sl, "rank" => sr, "parameter" => sp, "I_E [rad·s]" => si, "Δt_r for +10% [ms]" => sd)
        .map_err(err)?;
    write(tables, "summary_sensitive", &mut ts)?;

    // strongest interactions at the 90° conditions
    let (mut xc, mut xp, mut xv) = (vec![], vec![], vec![]);
    for c in [2usize, 5, 8] {
        let inter = read(data, &format!("interactions_{c}.csv"))?;
        let inter = inter
            .sort(
                ["ie2_rad_s"],
                SortMultipleOptions::default().with_order_descending(true),
            )
            .map_err(err)?
            .head(Some(8));
        let (a, b, v) = (
            strs(&inter, "name_i")?,
            strs(&inter, "name_j")?,
            f64s(&inter, "ie2_rad_s")?,
        );
        for k in 0..v.len() {
            xc.push(c as i64);
            xp.push(format!("{} × {}", a[k], b[k]));
            xv.push(sci(v[k]));
        }
    }
    let mut tx = df!("condition" => xc, "pair" => xp, "I_ij [rad·s]" => xv).map_err(err)?;
    write(tables, "interactions", &mut tx)?;

    // whether each condition's Hessian is to be trusted (the two estimates of μ agree)
    let hc = read(data, "hessian_check.csv")?;
    let status: Vec<&str> = strs(&hc, "trusted")?
        .iter()
        .map(|t| {
            if t == "true" {
                "agree"
            } else {
                "disagree: not twice differentiable here, treat with care"
            }
        })
        .collect();
    let mut th = df!(
        "condition" => strs(&hc, "condition")?,
        "columns" => strs(&hc, "columns")?,
        "steps" => strs(&hc, "steps")?,
        "estimates of μ agree to" => f64s(&hc, "asymmetry")?.into_iter().map(sci).collect::<Vec<_>>(),
        "status" => status
    )
    .map_err(err)?;
    write(tables, "hessian_check", &mut th)?;

    // first- vs second-order verification errors, and where first order is not enough
    let vs = read(data, "verify_summary.csv")?;
    let (vc, vp, vf) = (
        strs(&vs, "condition")?,
        strs(&vs, "param")?,
        f64s(&vs, "fraction")?,
    );
    let (e1, e2, mag) = (
        f64s(&vs, "int_error_first_rad_s")?,
        f64s(&vs, "int_error_second_rad_s")?,
        f64s(&vs, "int_abs_direct_rad_s")?,
    );
    let (mx1, mx2) = (
        f64s(&vs, "max_error_first_rad")?,
        f64s(&vs, "max_error_second_rad")?,
    );
    let mut tv = df!(
        "condition" => vc.clone(),
        "parameter" => vp.clone(),
        "change" => vf.iter().map(|f| format!("{:+.0}%", 100.0 * f)).collect::<Vec<_>>(),
        "max err 1st [mrad]" => mx1.iter().map(|v| format!("{:.3}", v * 1e3)).collect::<Vec<_>>(),
        "max err 2nd [mrad]" => mx2.iter().map(|v| format!("{:.3}", v * 1e3)).collect::<Vec<_>>(),
        "∫err 1st [% of ∫|δφ2|]" => e1.iter().zip(&mag).map(|(e, m)| format!("{:.1}", 100.0 * e / m)).collect::<Vec<_>>(),
        "∫err 2nd [% of ∫|δφ2|]" => e2.iter().zip(&mag).map(|(e, m)| format!("{:.1}", 100.0 * e / m)).collect::<Vec<_>>(),
    )
    .map_err(err)?;
    write(tables, "verification", &mut tv)?;
    // worst relative integrated error over conditions and signs, per parameter and size
    let mut order: Vec<String> = Vec::new();
    for p in &vp {
        if !order.contains(p) {
            order.push(p.clone());
        }
    }
    let worst = |p: &str, size: f64, e: &[f64]| {
        (0..vc.len())
            .filter(|&k| vp[k] == p && (vf[k].abs() - size).abs() < 1e-9)
            .map(|k| 100.0 * e[k] / mag[k])
            .fold(0.0, f64::max)
    };
    let col = |size: f64, e: &[f64]| {
        order
            .iter()
            .map(|p| format!("{:.1}", worst(p, size, e)))
            .collect::<Vec<_>>()
    };
    let mut tb = df!(
        "parameter" => order.clone(),
        "±10%: 1st order [%]" => col(0.1, &e1),
        "±10%: 2nd order [%]" => col(0.1, &e2),
        "±20%: 1st order [%]" => col(0.2, &e1),
        "±20%: 2nd order [%]" => col(0.2, &e2),
    )
    .map_err(err)?;
    write(tables, "summary_first_order_limits", &mut tb)?;
    Ok(is_paper)
}

/// The typst CLI on PATH, else installs the pinned version with cargo.
fn typst() -> R<PathBuf> {
    let works = |p: &Path| {
        std::process::Command::new(p)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if works(Path::new("typst")) {
        return Ok(PathBuf::from("typst"));
    }
    let cargo_home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))
        .ok_or("neither CARGO_HOME nor HOME is set")?;
    let installed = cargo_home.join("bin/typst");
    if works(&installed) {
        return Ok(installed);
    }
    eprintln!(
        "typst not found on PATH: installing typst-cli {TYPST_VERSION} with `cargo install --locked` (about 8 minutes, once)"
    );
    let mut c = cargo();
    c.args([
        "install",
        "--locked",
        "typst-cli",
        "--version",
        TYPST_VERSION,
    ]);
    run("install typst", c)?;
    if works(&installed) {
        Ok(installed)
    } else {
        Err(format!(
            "typst was installed but {} does not run",
            installed.display()
        ))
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
    let secs = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.parse::<i64>().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs() as i64)
        });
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

/// Runs the analysis, builds the tables and renders the PDF; returns the typst inputs used.
pub fn report(args: &[String]) -> R<Inputs> {
    let root = project_root();
    let (mut params, mut out): (Option<PathBuf>, Option<PathBuf>) = (None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--params" => params = Some(PathBuf::from(it.next().ok_or("--params needs a file")?)),
            "--out" => out = Some(PathBuf::from(it.next().ok_or("--out needs a PDF path")?)),
            other => return Err(format!("report: unknown argument `{other}`")),
        }
    }
    let params = params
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
    let figures = if default {
        root.join("report/figures")
    } else {
        data.join("figures")
    };
    std::fs::create_dir_all(&data).map_err(err)?;
    let data_s = data.to_string_lossy().to_string();
    let figures_s = figures.to_string_lossy().to_string();
    let p_args: Vec<String> = params
        .iter()
        .flat_map(|p| ["--params".to_string(), p.to_string_lossy().to_string()])
        .collect();
    let with = |v: Vec<&str>| -> Vec<String> {
        v.iter()
            .map(|s| s.to_string())
            .chain(p_args.iter().cloned())
            .collect()
    };
    let hhra = |v: Vec<String>| hhra(&v.iter().map(String::as_str).collect::<Vec<_>>());
    // 1. the analysis; a malformed parameter file fails here, before anything is rendered
    let mut check = hhra(with(vec!["params", "--csv"]));
    let out_params = check.output().map_err(err)?;
    if !out_params.status.success() {
        return Err(format!(
            "the parameter file was refused: {}",
            String::from_utf8_lossy(&out_params.stderr).trim()
        ));
    }
    std::fs::write(data.join("params.csv"), &out_params.stdout).map_err(err)?;
    let all = ["--condition", "all", "--out", data_s.as_str()];
    run(
        "report 1/5 step responses",
        hhra(with([&["simulate"][..], &all].concat())),
    )?;
    run(
        "report 2/5 first-order sensitivities",
        hhra(with([&["sensitivity"][..], &all].concat())),
    )?;
    run(
        "report 3/5 second-order sensitivities and checks",
        hhra(with([&["second-order"][..], &all].concat())),
    )?;
    run(
        "report 4/5 figures",
        hhra(with(vec!["figures", "--out", figures_s.as_str()])),
    )?;
    // 2. the tables
    eprintln!("\n==> [report 5/5] tables (polars) and PDF (typst)");
    let tables = data.join("report");
    let is_paper = build_tables(&data, &tables)?;
    // 3. the PDF
    let (name, hash) = match &params {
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
        ("figures".into(), figures_s.clone()),
        ("params".into(), name),
        ("hash".into(), hash),
        ("version".into(), hhra::VERSION.into()),
        ("date".into(), report_date()),
        ("paper".into(), is_paper.to_string()),
    ];
    render(&inputs, &pdf, "typst compile")?;
    println!("report: {}", pdf.display());
    Ok(inputs)
}

/// The `--input key=value` pairs of one rendering.
type Inputs = Vec<(String, String)>;

/// Renders `report/hhra-report.typ` to `pdf` with the repository's fonts only.
fn render(inputs: &Inputs, pdf: &Path, step: &str) -> R<()> {
    let root = project_root();
    let mut c = std::process::Command::new(typst()?);
    c.current_dir(&root)
        .args([
            "compile",
            "--root",
            "/",
            "--ignore-system-fonts",
            "--font-path",
        ])
        .arg(root.join("assets/fonts"));
    for (k, v) in inputs {
        c.args(["--input", &format!("{k}={v}")]);
    }
    c.arg(root.join("report/hhra-report.typ")).arg(pdf);
    run(step, c)
}

/// CI's checks of the report: a malformed parameter file fails with the library's error
/// before anything is rendered; the report's tables hold the numbers the library computes
/// (checked against a solve done here, through the library); the same inputs render to a
/// byte-identical PDF.
pub fn check() -> R<()> {
    let root = project_root();
    let dir = root.join("target/ci-report");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(err)?;
    // 1. a malformed file is refused first
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "S1 = 0.12\nd1 = -0.068\n").map_err(err)?;
    let bad_pdf = dir.join("bad.pdf");
    let e = report(&[
        "--params".into(),
        bad.to_string_lossy().into(),
        "--out".into(),
        bad_pdf.to_string_lossy().into(),
    ])
    .expect_err("a negative pitch diameter must be refused");
    if !(e.contains("line 2") && e.contains("`d1`") && e.contains("(0, ∞) m")) {
        return Err(format!("report-check: unexpected refusal message: {e}"));
    }
    if bad_pdf.exists() || bad_pdf.with_extension("data").join("metrics.csv").exists() {
        return Err("report-check: something was computed or rendered for a refused file".into());
    }
    eprintln!("report-check: a malformed parameter file is refused first: {e}");
    // 2. the report of the paper's parameters
    let pdf = dir.join("hhra-report.pdf");
    // SAFETY of the environment: single-threaded here; fixes the date for reproducibility
    unsafe { std::env::set_var("SOURCE_DATE_EPOCH", "1765584000") };
    let inputs = report(&["--out".into(), pdf.to_string_lossy().into()])?;
    let tables = pdf.with_extension("data").join("report");
    // the library's own I_E of K_d at condition 9, computed here
    let c = hhra::condition::Condition::table2(9).map_err(err)?;
    let m = hhra::model::Model::new(
        &hhra::params::Params::paper(),
        &c,
        hhra::model::OrificeLaw::SignedRoot,
    )
    .map_err(err)?;
    let s = hhra::sensitivity::first_order(
        &m,
        &hhra::params::ParamId::ALL,
        &c.output_times(),
        &hhra::sensitivity::SensitivityOptions::default(),
    )
    .map_err(err)?;
    let kd = s.index_of(hhra::params::ParamId::Kd).expect("all 23");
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
    if (ours - 1.37).abs() / 1.37 > 0.02 {
        return Err(format!(
            "report-check: ratio of A_p at condition 8 is {ours}, the paper's eq. (29) says 1.37"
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
    render(&inputs, &again, "typst compile (again)")?;
    if std::fs::read(&pdf).map_err(err)? != std::fs::read(&again).map_err(err)? {
        return Err("report-check: the same inputs gave different PDFs".into());
    }
    eprintln!("report-check: the same inputs give a byte-identical PDF");
    Ok(())
}
