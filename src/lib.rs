//! placeholder
pub mod condition;
pub mod error;
pub mod io;
pub mod metrics;
pub mod model;
pub mod params;
pub mod solver;

pub use error::Error;

/// The names most programs need.
pub mod prelude {
    pub use crate::condition::Condition;
    pub use crate::error::Error;
    pub use crate::model::{Model, OrificeLaw};
    pub use crate::params::{ParamId, Params};
    pub use crate::solver::{Method, SolveOptions, Solution, solve};
}
