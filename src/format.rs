//! How the result tables write their fields: numbers in full precision (`{:e}`), a
//! quantity not computed as an empty field, text quoted where CSV needs it, and the Monte
//! Carlo evidence columns every judged table carries.

use crate::verdict::SampleCounts;

/// A number, or an empty field for NaN (every review and global CSV file).
pub(crate) fn num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v:e}")
    }
}

pub(crate) fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), num)
}

/// A text field, quoted where it holds a comma, a quote or a line break (RFC 4180).
pub(crate) fn text(v: &str) -> String {
    if v.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

/// The Monte Carlo evidence columns shared by `tolerance.csv` and
/// `frequency_review.csv`: `mc_used,mc_failed,mc_no_value,samples_to_decide,target_yield`.
pub(crate) fn evidence_fields(
    counts: &SampleCounts,
    samples_to_decide: Option<usize>,
    target_yield: f64,
) -> String {
    format!(
        "{},{},{},{},{}",
        counts.used,
        counts.failed,
        counts.no_value,
        samples_to_decide.map_or(String::new(), |n| n.to_string()),
        num(target_yield)
    )
}
