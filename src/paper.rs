//! Numbers printed in the paper (Zhang et al.), kept once as the reference values that the
//! tests, the tables and the report compare against. Each constant says where it is printed.

use crate::params::ParamId::{self, *};

/// One of the paper's ratio lists: I_E of the top parameter (K_d, with K_axv and K_p tied
/// to it) divided by I_E of each listed parameter, at one 90° condition of Table 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ratios {
    /// Table 2's condition (2, 5, 8: 90° at 0, 100, 200 N·m).
    pub condition: usize,
    /// The equation that prints the list, e.g. `"(25)"`.
    pub equation: &'static str,
    /// (parameter, the printed ratio), in the paper's order.
    pub ratios: &'static [(ParamId, f64)],
}

/// Eqs. (25), (27) and (29), section 4.3.
pub const RATIOS: [Ratios; 3] = [
    Ratios {
        condition: 2,
        equation: "(25)",
        ratios: &[
            (S2, 1.75),
            (Ps, 1.95),
            (S1, 2.33),
            (Omega, 3.06),
            (Zeta, 3.11),
        ],
    },
    Ratios {
        condition: 5,
        equation: "(27)",
        ratios: &[
            (Ap, 1.12),
            (Ps, 1.62),
            (S2, 1.75),
            (S1, 2.33),
            (Omega, 3.45),
            (Zeta, 3.5),
            (Psi2, 11.2),
            (D2, 16.1),
            (Psi1, 17.5),
            (D1, 21.2),
        ],
    },
    Ratios {
        condition: 8,
        equation: "(29)",
        ratios: &[
            (Ps, 1.28),
            (Ap, 1.37),
            (S2, 1.75),
            (S1, 2.33),
            (Omega, 4.0),
            (Zeta, 4.06),
            (Psi2, 4.42),
            (D2, 6.39),
            (Psi1, 7.0),
            (D1, 8.43),
        ],
    },
];
