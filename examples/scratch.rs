use hhra::prelude::*;
use hhra::sensitivity::second_order::*;
use std::time::Instant;
fn main() -> Result<(), hhra::Error> {
    let c = Condition::table2(9)?;
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot)?;
    let t = c.output_times();
    for rtol in [1e-8, 1e-10] {
        let o = SecondOrderOptions {
            first: hhra::sensitivity::SensitivityOptions {
                solve: SolveOptions::with_rtol(rtol),
                ..Default::default()
            },
            ..Default::default()
        };
        let t0 = Instant::now();
        let s = second_order(&m, &ParamId::ALL, &t, &o)?;
        println!(
            "rtol {rtol:e}: {:?} asym {:.2e} steps {} rhs {}",
            t0.elapsed(),
            s.asymmetry,
            s.stats.steps,
            s.stats.rhs_evals
        );
        let r = s.ranked_interactions();
        for ((i, j), v) in r.iter().take(8) {
            print!(
                "{}-{}:{:.2e} ",
                ParamId::ALL[*i].info().key,
                ParamId::ALL[*j].info().key,
                v
            );
        }
        println!();
        for j in [11usize, 16, 17, 19, 20, 22] {
            print!(
                "{} ie {:.4e} ie2 {:.4e}; ",
                ParamId::ALL[j].info().key,
                s.first.ie[j],
                s.ie2[j]
            );
        }
        println!();
    }
    Ok(())
}
