//! Helpers shared by the integration tests.

use hhra::params::{ParamId, Params};

/// The paper's parameter set with parameter j scaled by `scale[j]` (a random actuator);
/// a value the file's checks refuse on its own stays nominal.
pub fn scaled_paper(scale: &[f64]) -> Params {
    let mut p = Params::paper();
    for (id, s) in ParamId::ALL.into_iter().zip(scale) {
        let _ = p.set(id, p.get(id) * s);
    }
    p
}
