//! The tolerance box of a design: each parameter's band about its nominal value and its
//! distribution within it (the review file's `[tolerances]`), the one map from a point of
//! the unit cube to the box ([`Tolerance::offset`], shared by the Monte Carlo draws of
//! [`crate::sampling`] and the Saltelli design of [`crate::global`]) and the standard
//! deviations the first-order propagation reads:
//! σ_i = w_i/√3 for a uniform band of half-width w_i, w_i/k for a normal one whose
//! half-width is k σ.
//!
//! ```toml
//! [tolerances]            # half-width of each parameter's band; keys of data/params/paper.toml
//! S1 = "0.2%"             # relative to the nominal value; uniform by default
//! d1 = 0.0003             # absolute, in the parameter file's unit
//! beta_e = { tol = "20%", dist = "normal" }   # normal: the half-width is `sigmas` σ (default 3)
//! ```

use crate::error::ReviewError;
use crate::params::{N_PARAMS, ParamId, Params, closest_key};
use crate::section::{Lines, expect_number, number};

/// How a parameter is distributed within its band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Uniform on [α − w, α + w]: σ = w/√3.
    Uniform,
    /// Normal with the half-width w at `sigmas` standard deviations: σ = w/sigmas.
    Normal {
        /// How many σ the half-width is (3 by default).
        sigmas: f64,
    },
}

/// One parameter's tolerance: a band of half-width `half_width` about the nominal value.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    /// Half-width of the band, in the parameter file's unit (degrees for angles).
    pub half_width: f64,
    /// The half-width as the file wrote it (`"0.2%"`, `0.0003`).
    pub written: String,
    /// The distribution.
    pub dist: Distribution,
}

impl Tolerance {
    /// The offset from the nominal value (the parameter file's unit) at the point `u` of
    /// (0, 1): w(2u − 1) for a uniform band, σ·z(u) for a normal one, `z` giving the
    /// standard normal deviate of `u` (Box–Muller for the Monte Carlo, the quantile for
    /// the Sobol design). The one map from the unit cube to the tolerance box.
    pub fn offset(&self, u: f64, z: impl FnOnce(f64) -> f64) -> f64 {
        match self.dist {
            Distribution::Uniform => self.half_width * (2.0 * u - 1.0),
            Distribution::Normal { .. } => self.sigma() * z(u),
        }
    }

    /// The standard deviation, in the parameter file's unit.
    pub fn sigma(&self) -> f64 {
        match self.dist {
            Distribution::Uniform => self.half_width / 3f64.sqrt(),
            Distribution::Normal { sigmas } => self.half_width / sigmas,
        }
    }
}

/// The tolerance of every parameter, by [`ParamId::index`]; `None` holds it nominal.
#[derive(Clone, PartialEq, Default)]
pub struct Tolerances(pub [Option<Tolerance>; N_PARAMS]);

impl std::fmt::Debug for Tolerances {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // the array's form: global's fingerprints are of it
        self.0.fmt(f)
    }
}

impl std::ops::Index<usize> for Tolerances {
    type Output = Option<Tolerance>;
    fn index(&self, i: usize) -> &Option<Tolerance> {
        &self.0[i]
    }
}

impl std::ops::IndexMut<usize> for Tolerances {
    fn index_mut(&mut self, i: usize) -> &mut Option<Tolerance> {
        &mut self.0[i]
    }
}

impl Tolerances {
    /// The tolerance of `id`, `None` where it is held nominal.
    pub fn get(&self, id: ParamId) -> Option<&Tolerance> {
        self.0[id.index()].as_ref()
    }

    /// The σ of every parameter in SI units (radians for angles), 0 where held.
    pub fn sigma_si(&self) -> [f64; N_PARAMS] {
        std::array::from_fn(|i| {
            self.0[i].as_ref().map_or(0.0, |t| {
                let s = t.sigma();
                if ParamId::ALL[i].info().degrees {
                    s.to_radians()
                } else {
                    s
                }
            })
        })
    }

    /// The parameters with a tolerance, in Table 1's order.
    pub fn toleranced(&self) -> Vec<ParamId> {
        ParamId::ALL
            .into_iter()
            .filter(|p| self.0[p.index()].is_some())
            .collect()
    }

    /// Reads `[tolerances]` for the design `params` (relative half-widths are of its
    /// values); [`Tolerances::check_edges`] then checks the bands against the physical
    /// ranges.
    pub(crate) fn parse(
        table: &toml::Table,
        params: &Params,
        lines: &Lines,
    ) -> Result<Self, ReviewError> {
        let mut tolerances = Self::default();
        parse_tolerances(table, params, lines, &mut tolerances)?;
        Ok(tolerances)
    }

    /// Every band's edges must be physical for the design `params`.
    pub(crate) fn check_edges(&self, params: &Params, lines: &Lines) -> Result<(), ReviewError> {
        check_edges(self, params, lines)
    }
}

fn parse_tolerances(
    table: &toml::Table,
    params: &Params,
    lines: &Lines,
    tolerances: &mut Tolerances,
) -> Result<(), ReviewError> {
    let section = Some("tolerances");
    for (key, value) in table {
        let line = lines.key(section, key);
        let id = ParamId::from_key(key).ok_or_else(|| ReviewError::UnknownKey {
            key: key.clone(),
            section: "[tolerances]".into(),
            line,
            suggestion: closest_key(key, ParamId::ALL.iter().map(|p| p.info().key)),
        })?;
        let (tol, dist) = match value {
            toml::Value::Table(t) => {
                for k in t.keys() {
                    if !["tol", "dist", "sigmas"].contains(&k.as_str()) {
                        return Err(ReviewError::UnknownKey {
                            key: format!("{key}.{k}"),
                            section: "[tolerances]".into(),
                            line,
                            suggestion: closest_key(k, ["tol", "dist", "sigmas"].into_iter())
                                .map(|s| format!("{key}.{s}")),
                        });
                    }
                }
                let tol = t.get("tol").ok_or_else(|| ReviewError::Missing {
                    key: format!("{key}.tol"),
                    what: "the half-width, e.g. { tol = \"20%\", dist = \"normal\" }",
                    line,
                })?;
                let dist = parse_distribution(key, t, line)?;
                (tol, dist)
            }
            other => (other, Distribution::Uniform),
        };
        let nominal = params.get(id);
        let (half_width, written) = parse_half_width(key, tol, nominal, line)?;
        tolerances[id.index()] = Some(Tolerance {
            half_width,
            written,
            dist,
        });
    }
    Ok(())
}

fn parse_distribution(
    key: &str,
    t: &toml::Table,
    line: Option<usize>,
) -> Result<Distribution, ReviewError> {
    let normal = match t.get("dist") {
        None => false,
        Some(toml::Value::String(d)) if d == "uniform" => false,
        Some(toml::Value::String(d)) if d == "normal" => true,
        Some(other) => {
            return Err(ReviewError::OutOfRange {
                key: format!("{key}.dist"),
                value: other.to_string(),
                allowed: "\"uniform\" or \"normal\"".into(),
                line,
            });
        }
    };
    let sigmas = match t.get("sigmas") {
        None => 3.0,
        Some(v) => {
            let s = expect_number(format!("{key}.sigmas"), v, line)?;
            if !(s.is_finite() && s > 0.0 && s <= 10.0) {
                return Err(ReviewError::OutOfRange {
                    key: format!("{key}.sigmas"),
                    value: s.to_string(),
                    allowed: "(0, 10] standard deviations".into(),
                    line,
                });
            }
            if !normal {
                return Err(ReviewError::OutOfRange {
                    key: format!("{key}.sigmas"),
                    value: s.to_string(),
                    allowed: "only with dist = \"normal\" (the default is uniform)".into(),
                    line,
                });
            }
            s
        }
    };
    Ok(if normal {
        Distribution::Normal { sigmas }
    } else {
        Distribution::Uniform
    })
}

/// A half-width: `"x%"` of the nominal value, or a number in the file's unit.
fn parse_half_width(
    key: &str,
    value: &toml::Value,
    nominal: f64,
    line: Option<usize>,
) -> Result<(f64, String), ReviewError> {
    let refuse = |written: String, allowed: &str| ReviewError::OutOfRange {
        key: key.to_string(),
        value: written,
        allowed: allowed.to_string(),
        line,
    };
    match value {
        toml::Value::String(s) => {
            let pct = s
                .trim()
                .strip_suffix('%')
                .and_then(|p| p.trim().parse::<f64>().ok())
                .ok_or_else(|| refuse(format!("\"{s}\""), "a percentage such as \"0.2%\""))?;
            if !(pct.is_finite() && (0.0..100.0).contains(&pct)) {
                return Err(refuse(
                    format!("\"{s}\""),
                    "[0%, 100%) of the nominal value",
                ));
            }
            Ok((pct / 100.0 * nominal.abs(), s.trim().to_string()))
        }
        other => {
            let w = number(other).ok_or_else(|| ReviewError::WrongType {
                key: key.to_string(),
                expected: "a number (absolute) or a string such as \"0.2%\"",
                found: other.type_str(),
                line,
            })?;
            if !(w.is_finite() && w >= 0.0) {
                return Err(refuse(w.to_string(), "[0, ∞) in the parameter file's unit"));
            }
            Ok((w, w.to_string()))
        }
    }
}

/// Every band's edges must be physical: each parameter alone at either edge, and the pairs
/// that share a rule (μ_i < tan Ψ_i, φ20 < φ2max, p_s > p_0) at their worst corner.
fn check_edges(tolerances: &Tolerances, params: &Params, lines: &Lines) -> Result<(), ReviewError> {
    let half = |id: ParamId| tolerances[id.index()].as_ref().map(|t| t.half_width);
    let line = |id: ParamId| lines.key(Some("tolerances"), id.info().key);
    let with = |moves: &[(ParamId, f64)]| {
        let mut p = params.clone();
        for &(id, v) in moves {
            // the rule check below reports an out-of-range value
            p.set_unchecked(id, v);
        }
        p.validate()
    };
    for id in ParamId::ALL {
        let Some(w) = half(id) else { continue };
        for edge in [params.get(id) - w, params.get(id) + w] {
            if let Err(e) = with(&[(id, edge)]) {
                return Err(ReviewError::NonPhysicalEdge {
                    key: id.info().key.to_string(),
                    edge,
                    reason: e.to_string(),
                    line: line(id),
                });
            }
        }
    }
    // (raised, lowered): the rule fails first with the first raised and the second lowered
    let pairs = [
        (ParamId::Mu1, ParamId::Psi1),
        (ParamId::Mu2, ParamId::Psi2),
        (ParamId::Phi20, ParamId::Phi2Max),
        (ParamId::P0, ParamId::Ps),
    ];
    for (up, down) in pairs {
        let (Some(wu), Some(wd)) = (half(up), half(down)) else {
            continue;
        };
        let corner = [(up, params.get(up) + wu), (down, params.get(down) - wd)];
        if let Err(e) = with(&corner) {
            return Err(ReviewError::NonPhysicalEdge {
                key: format!("{} and {}", up.info().key, down.info().key),
                edge: corner[0].1,
                reason: format!(
                    "at {} = {} with {} = {}: {e}",
                    up.info().key,
                    corner[0].1,
                    down.info().key,
                    corner[1].1
                ),
                line: line(up).or(line(down)),
            });
        }
    }
    Ok(())
}
