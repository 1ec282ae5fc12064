//! The calibrated block of a review: the parameters a `hhra calibrate` run estimated, with
//! the joint normal uncertainty of their logarithms, read from its output directory
//! (`[calibration] from = "DIR"` in a review file) and carried into every propagation.
//!
//! ```toml
//! [calibration]
//! from = "../calibration/out"   # a `hhra calibrate --out` directory, relative to this file
//! ```
//!
//! **The model of the uncertainty.** The fit estimates θ = ln α of its B parameters with
//! covariance C (`covariance.csv`, the one its Wald intervals use). A built unit then has
//! $$α_b = \hat α_b \exp\bigl((L z)_b\bigr) + x_b,\qquad z \sim N(0, I_B),\quad C = L L^{\mathsf T}$$
//! (L the Cholesky factor), x_b the unit-to-unit offset of a tolerance given on the same
//! parameter, drawn independently of z: "this oil, now known to 0.3%" and "every valve
//! within ±10%" at once. The estimates α̂ are the design's nominal values, so the review's
//! relative tolerances are of them. The z are the *whitened coordinates*: independent
//! standard normals, so every formula for independent inputs holds in (x, z).
//!
//! *First order*, with ∂m/∂z_k = Σ_b L_bk α̂_b ∂m/∂α_b:
//! $$σ_m^2 = \sum_i \Bigl(\frac{\partial m}{\partial α_i}\Bigr)^2 σ_i^2 +
//!   \bigl\lVert L^{\mathsf T} D_{\hat α}\, g_B \bigr\rVert^2 =
//!   g^{\mathsf T} (Σ_{tol} + D_{\hat α} C D_{\hat α})\, g,$$
//! the G Σ Gᵀ of Σ_cal + Σ_tol, with Σ_cal = D C D the delta method's covariance of α.
//!
//! *Second order*: the moments of a quadratic form in independent inputs ([`crate::review`]'s
//! formulas) with the Hessian in (x, z), whose z block carries the exponential map's
//! curvature:
//! $$\frac{\partial^2 m}{\partial z_k \partial z_l} =
//!   \sum_{b,c} L_{bk} \hat α_b H_{bc} \hat α_c L_{cl} +
//!   \sum_b L_{bk} L_{bl} \hat α_b g_b.$$
//!
//! *Monte Carlo*: z_k by Box–Muller on the streams past the tolerances' (a sample is still a
//! function of the seed and its index only).
//!
//! *Worst case*: the tolerance box's vertex with the block at the point of its 3σ ellipsoid
//! that moves the metric most, z = ±3 g_z/‖g_z‖ ([`Block::extreme`]).
//!
//! **What is refused.** A directory whose fit claims no covariance (a fitted set the data
//! cannot tell apart: `null_directions.csv` names the combination to fit instead), a
//! covariance that is not symmetric positive definite, a parameter of `covariance.csv`
//! that `fit.csv` does not estimate, an estimate outside its physical range: each a
//! [`crate::error::ReviewError::Calibration`] naming the directory, the file and the line.

use std::path::{Path, PathBuf};

use crate::params::{ParamId, Params};

/// The calibrated block: the fitted parameters, their estimates and the covariance of
/// their logarithms.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrated {
    /// The `hhra calibrate` directory it was read from.
    pub from: PathBuf,
    /// The fitted parameters, in `fit.csv`'s order.
    pub params: Vec<ParamId>,
    /// Their estimates (Table 1's units).
    pub estimate: Vec<f64>,
    /// The covariance C of ln α (dimensionless).
    pub covariance: Vec<Vec<f64>>,
    /// Its lower Cholesky factor L, C = L Lᵀ.
    pub cholesky: Vec<Vec<f64>>,
}

/// Why a calibration directory is refused: the file (inside the directory) and its line,
/// where one is at fault, and what is wrong and what to do.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// The file of the directory at fault (`fit.csv`, `covariance.csv`, …).
    pub file: Option<&'static str>,
    /// Its line (the header is line 1).
    pub line: Option<usize>,
    /// What is wrong and what to do.
    pub reason: String,
}

fn refuse(file: &'static str, line: Option<usize>, reason: impl Into<String>) -> Refusal {
    Refusal {
        file: Some(file),
        line,
        reason: reason.into(),
    }
}

/// The rows of a CSV file of `dir` with its header's column positions of `columns`
/// (line numbers 2..), the last column taken whole (it may hold commas in quotes).
fn read_csv(
    dir: &Path,
    file: &'static str,
    columns: &[&str],
) -> Result<Vec<(usize, Vec<String>)>, Refusal> {
    let path = dir.join(file);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        refuse(
            file,
            None,
            format!("cannot be read ({e}): give the --out directory of a `hhra calibrate` run"),
        )
    })?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let pos: Vec<usize> = columns
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h.trim() == *c)
                .ok_or_else(|| refuse(file, Some(1), format!("has no `{c}` column")))
        })
        .collect::<Result<_, _>>()?;
    Ok(lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| {
            let cells: Vec<&str> = l.splitn(header.len(), ',').collect();
            let row = pos
                .iter()
                .map(|&p| {
                    cells
                        .get(p)
                        .map_or("", |c| c.trim().trim_matches('"'))
                        .to_string()
                })
                .collect();
            (k + 2, row)
        })
        .collect())
}

fn param_of(file: &'static str, line: usize, key: &str) -> Result<ParamId, Refusal> {
    ParamId::from_key(key).ok_or_else(|| {
        refuse(
            file,
            Some(line),
            format!("`{key}` is not a parameter of data/params/paper.toml"),
        )
    })
}

fn number_of(file: &'static str, line: usize, what: &str, cell: &str) -> Result<f64, Refusal> {
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(refuse(
            file,
            Some(line),
            format!("{what} `{cell}` is not a finite number"),
        )),
    }
}

impl Calibrated {
    /// Reads the output directory `dir` of `hhra calibrate`: `fit.csv` (the estimates),
    /// `covariance.csv` (the covariance of ln α) and, where the fit claims none,
    /// `null_directions.csv` (the combination the data determine, for the refusal).
    pub fn load(dir: &Path) -> Result<Self, Refusal> {
        if !dir.is_dir() {
            return Err(Refusal {
                file: None,
                line: None,
                reason: "is not a directory: give the --out directory of a `hhra calibrate` run"
                    .into(),
            });
        }
        let mut params = Vec::new();
        let mut estimate = Vec::new();
        for (line, row) in read_csv(dir, "fit.csv", &["param", "estimate"])? {
            let id = param_of("fit.csv", line, &row[0])?;
            if params.contains(&id) {
                return Err(refuse(
                    "fit.csv",
                    Some(line),
                    format!("`{}` is estimated twice", row[0]),
                ));
            }
            params.push(id);
            estimate.push(number_of("fit.csv", line, "the estimate", &row[1])?);
        }
        if params.is_empty() {
            return Err(refuse("fit.csv", None, "estimates no parameter"));
        }
        let b = params.len();
        let mut covariance = vec![vec![f64::NAN; b]; b];
        let rows = read_csv(dir, "covariance.csv", &["param_i", "param_j", "covariance"])?;
        if rows.is_empty() {
            return Err(Self::no_covariance(dir, &params));
        }
        for (line, row) in rows {
            let at = |key: &str| {
                let id = param_of("covariance.csv", line, key)?;
                params.iter().position(|p| *p == id).ok_or_else(|| {
                    refuse(
                        "covariance.csv",
                        Some(line),
                        format!("`{key}` is not a parameter fit.csv estimates"),
                    )
                })
            };
            let (i, j) = (at(&row[0])?, at(&row[1])?);
            covariance[i][j] = number_of("covariance.csv", line, "the covariance", &row[2])?;
        }
        Self::new(dir.to_path_buf(), params, estimate, covariance)
            .map_err(|reason| refuse("covariance.csv", None, reason))
    }

    /// The refusal of a fit without a covariance: the combinations of `null_directions.csv`.
    fn no_covariance(dir: &Path, params: &[ParamId]) -> Refusal {
        let keys: Vec<&str> = params.iter().map(|p| p.info().key).collect();
        let mut words: Vec<String> = read_csv(dir, "null_directions.csv", &["determined"])
            .map(|rows| rows.into_iter().map(|(_, r)| r[0].clone()).collect())
            .unwrap_or_default();
        words.dedup();
        let what = if words.is_empty() {
            "JᵀWJ is singular".to_string()
        } else {
            words.join("; ")
        };
        refuse(
            "covariance.csv",
            None,
            format!(
                "the fit of {} claims no covariance: the data cannot tell the fitted set \
                 apart ({what}). Calibrate again with the combination fitted instead (fix all \
                 but one of the parameters that trade), or with data that separates them",
                keys.join(", ")
            ),
        )
    }

    /// The block from its parts: checks that the covariance is complete, symmetric (to
    /// 1e-9 of its diagonal) and positive definite, and factors it.
    pub fn new(
        from: PathBuf,
        params: Vec<ParamId>,
        estimate: Vec<f64>,
        covariance: Vec<Vec<f64>>,
    ) -> Result<Self, String> {
        let b = params.len();
        if estimate.len() != b || covariance.len() != b || covariance.iter().any(|r| r.len() != b) {
            return Err(format!(
                "the covariance must be {b} × {b}, one entry per pair"
            ));
        }
        for i in 0..b {
            for j in 0..b {
                let (a, c) = (covariance[i][j], covariance[j][i]);
                let key = |k: usize| params[k].info().key;
                if !a.is_finite() {
                    return Err(format!(
                        "the covariance of {} and {} is missing or not finite",
                        key(i),
                        key(j)
                    ));
                }
                let scale = (covariance[i][i] * covariance[j][j]).abs().sqrt();
                if (a - c).abs() > 1e-9 * scale {
                    return Err(format!(
                        "the covariance is not symmetric: ({0}, {1}) = {a:e} but ({1}, {0}) = {c:e}",
                        key(i),
                        key(j)
                    ));
                }
            }
        }
        let m =
            nalgebra::DMatrix::from_fn(b, b, |i, j| 0.5 * (covariance[i][j] + covariance[j][i]));
        let l = m
            .cholesky()
            .ok_or("the covariance is not positive definite")?
            .l();
        let cholesky = (0..b)
            .map(|i| (0..b).map(|j| l[(i, j)]).collect())
            .collect();
        Ok(Self {
            from,
            params,
            estimate,
            covariance,
            cholesky,
        })
    }

    /// The number of whitened coordinates, B.
    pub fn dim(&self) -> usize {
        self.params.len()
    }

    /// `params` with the estimates as the nominal values, checked physical.
    pub fn apply(&self, params: &Params) -> Result<Params, crate::error::ParamError> {
        let mut p = params.clone();
        for (id, v) in self.params.iter().zip(&self.estimate) {
            p.set(*id, *v)?;
        }
        Ok(p)
    }

    /// Sets the block's parameters of `p` to α̂_b exp((L z)_b) for the whitened point `z`.
    pub(crate) fn set_at(&self, p: &mut Params, z: &[f64]) {
        for (b, id) in self.params.iter().enumerate() {
            let w: f64 = (0..=b).map(|k| self.cholesky[b][k] * z[k]).sum();
            p.set_unchecked(*id, self.estimate[b] * w.exp());
        }
    }

    /// The block read against derivatives over the parameter list `over` (which holds
    /// every calibrated parameter) at the design whose SI values are `alpha_si`.
    pub fn block(&self, over: &[ParamId], alpha_si: &[f64; crate::params::N_PARAMS]) -> Block {
        let pos = self
            .params
            .iter()
            .map(|id| {
                over.iter()
                    .position(|p| p == id)
                    .expect("the derivatives are over every calibrated parameter")
            })
            .collect();
        let b = self.dim();
        let scale: Vec<f64> = self.params.iter().map(|id| alpha_si[id.index()]).collect();
        // a[b][k] = α̂_b L_bk: ∂α_b/∂z_k at z = 0
        let a = (0..b)
            .map(|r| (0..b).map(|k| scale[r] * self.cholesky[r][k]).collect())
            .collect();
        Block { pos, a, scale }
    }
}

/// The map from the whitened coordinates z to the parameters, at z = 0, against
/// derivatives over a parameter list: ∂α_b/∂z_k = α̂_b L_bk and
/// ∂²α_b/∂z_k∂z_l = α̂_b L_bk L_bl.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// The position of each calibrated parameter in the list.
    pos: Vec<usize>,
    /// a[b][k] = α̂_b L_bk (SI).
    a: Vec<Vec<f64>>,
    /// α̂_b (SI).
    scale: Vec<f64>,
}

impl Block {
    /// The number of whitened coordinates.
    pub fn dim(&self) -> usize {
        self.pos.len()
    }

    /// ∂m/∂z_k = Σ_b α̂_b L_bk g_b from the gradient `g` over the list.
    pub fn gradient(&self, g: impl Fn(usize) -> f64) -> Vec<f64> {
        let gb: Vec<f64> = self.pos.iter().map(|&p| g(p)).collect();
        (0..self.dim())
            .map(|k| (0..self.dim()).map(|b| self.a[b][k] * gb[b]).sum())
            .collect()
    }

    /// The Hessian in the list's parameters followed by z, from the gradient `g` and the
    /// Hessian `h` over the list (module docs): the (x, x) block is `h`'s, the (x, z) block
    /// Σ_b h(i, b) α̂_b L_bk, the (z, z) block Aᵀ H A plus the exp map's curvature.
    pub fn hessian(
        &self,
        p: usize,
        g: impl Fn(usize) -> f64,
        h: impl Fn(usize, usize) -> f64,
    ) -> Vec<Vec<f64>> {
        let n = self.dim();
        let pos = &self.pos;
        let gb: Vec<f64> = pos.iter().map(|&q| g(q)).collect();
        let hb: Vec<Vec<f64>> = pos
            .iter()
            .map(|&q| pos.iter().map(|&r| h(q, r)).collect())
            .collect();
        // (x, z): Σ_b H_ib a_bk
        let xz: Vec<Vec<f64>> = (0..p)
            .map(|i| {
                (0..n)
                    .map(|k| (0..n).map(|b| h(i, pos[b]) * self.a[b][k]).sum())
                    .collect()
            })
            .collect();
        // (z, z): Σ_bc a_bk H_bc a_cl + Σ_b g_b a_bk a_bl / α̂_b
        let zz = |k: usize, l: usize| -> f64 {
            (0..n)
                .map(|b| {
                    let ab = self.a[b][k];
                    let curvature = ab * self.a[b][l] * gb[b] / self.scale[b];
                    curvature + (0..n).map(|c| ab * hb[b][c] * self.a[c][l]).sum::<f64>()
                })
                .sum()
        };
        (0..p + n)
            .map(|i| {
                (0..p + n)
                    .map(|j| match (i < p, j < p) {
                        (true, true) => h(i, j),
                        (true, false) => xz[i][j - p],
                        (false, true) => xz[j][i - p],
                        (false, false) => zz(i - p, j - p),
                    })
                    .collect()
            })
            .collect()
    }

    /// The point of the block's 3σ ellipsoid (in z: the sphere of radius 3) that moves a
    /// metric with gradient `g` (over the list) most in direction `s` (±1): z = 3 s ĝ_z.
    pub fn extreme(&self, g: impl Fn(usize) -> f64, s: f64) -> Vec<f64> {
        let gz = self.gradient(g);
        let norm = gz.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > 0.0 {
            gz.iter().map(|v| 3.0 * s * v / norm).collect()
        } else {
            vec![0.0; gz.len()]
        }
    }
}
