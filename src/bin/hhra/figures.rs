//! `hhra figures`: every figure of the paper.

use std::path::Path;

use hhra::condition::Condition;
use hhra::params::Params;

pub(crate) fn figures(
    params: Option<&Path>,
    out: &Path,
    measured: &[String],
    with_second_order: bool,
) -> Result<(), String> {
    use hhra::plot::{MeasuredResponse, render_all};
    use hhra::sensitivity::SensitivityOptions;
    use hhra::sensitivity::second_order::SecondOrderOptions;
    use hhra::study::Study;
    let params = params
        .map_or(Ok(Params::paper()), Params::load)
        .map_err(|e| e.to_string())?;
    let measured = measured
        .iter()
        .map(|m| MeasuredResponse::from_spec(m))
        .collect::<Result<Vec<_>, _>>()?;
    let start = std::time::Instant::now();
    let second = SecondOrderOptions::default();
    let study = Study::run_with(
        &params,
        &Condition::all(),
        &SensitivityOptions::default(),
        with_second_order.then_some(&second),
        |i, c| eprintln!("[{}/9] {} …", i + 1, c.label()),
    )
    .map_err(|e| e.to_string())?;
    eprintln!(
        "study done in {:.2} s; drawing …",
        start.elapsed().as_secs_f64()
    );
    let stems = render_all(&study, out, &measured).map_err(|e| e.to_string())?;
    println!(
        "wrote {} figures (SVG and PNG) to {} in {:.2} s",
        stems.len(),
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
