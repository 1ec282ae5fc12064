use hhra::prelude::*;
use hhra::sensitivity::*;
fn main() -> Result<(), hhra::Error> {
    let c = Condition::table2(9)?;
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot)?;
    let t = c.output_times();
    let tight = SensitivityOptions {
        solve: SolveOptions::with_rtol(1e-11),
        ..Default::default()
    };
    let fd = finite_difference::central_difference(&m, &ParamId::ALL, 1e-6, &t, &tight)?;
    for h in [4e-6, 2e-6, 1e-6] {
        let s = first_order(
            &m,
            &ParamId::ALL,
            &t,
            &SensitivityOptions {
                method: Method::Rk4 { step: h },
                ..Default::default()
            },
        )?;
        let top = fd.ie.iter().cloned().fold(0.0, f64::max);
        let mut line = format!("h={h:e}");
        for j in 0..23 {
            line += &format!(
                " {}:{:.0e}({:.0e})",
                ParamId::ALL[j].info().key,
                ((s.ie[j] - fd.ie[j]) / fd.ie[j]).abs(),
                fd.ie[j] / top
            );
        }
        println!("{line}");
    }
    Ok(())
}
