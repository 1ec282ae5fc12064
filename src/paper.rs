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

/// One of the paper's orders of I_E: groups from the most to the least sensitive ("=" within
/// a group, ">" between groups), printed for one load torque and holding at its three step
/// amplitudes; every parameter not listed ranks below the last group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Order {
    /// Table 2's conditions of this load (1-3: no load, 4-6: 100 N·m, 7-9: 200 N·m).
    pub conditions: [usize; 3],
    /// The equation that prints the order, e.g. `"(24)"`.
    pub equation: &'static str,
    /// The groups, most sensitive first.
    pub groups: &'static [&'static [ParamId]],
}

/// Eqs. (24), (26) and (28), section 4.3.
pub const ORDERS: [Order; 3] = [
    Order {
        conditions: [1, 2, 3],
        equation: "(24)",
        groups: &[&[Ap, Kd, Kaxv, Kp], &[S2], &[Ps], &[S1], &[Omega], &[Zeta]],
    },
    Order {
        conditions: [4, 5, 6],
        equation: "(26)",
        groups: &[
            &[Kd, Kaxv, Kp],
            &[Ap],
            &[Ps],
            &[S2],
            &[S1],
            &[Omega],
            &[Zeta],
            &[Psi2],
            &[D2],
            &[Psi1],
            &[D1],
        ],
    },
    Order {
        conditions: [7, 8, 9],
        equation: "(28)",
        groups: &[
            &[Kd, Kaxv, Kp],
            &[Ps],
            &[Ap],
            &[S2],
            &[S1],
            &[Omega],
            &[Zeta],
            &[Psi2],
            &[D2],
            &[Psi1],
            &[D1],
        ],
    },
];

/// The precision to which hhra reproduces the printed ratios of [`RATIOS`]: every ratio
/// within 0.5% of the printed value (the print has three significant digits, so its own
/// rounding is up to 0.45%, e.g. 11.2 for eq. 27's Ψ2). The tests, the README and the report
/// check against this one number.
pub const RATIO_TOLERANCE: f64 = 0.005;

/// A ratio of [`RATIOS`]: the printed value for `param` at `condition`, if the paper prints
/// one.
pub fn printed_ratio(condition: usize, param: ParamId) -> Option<f64> {
    RATIOS
        .iter()
        .find(|r| r.condition == condition)?
        .ratios
        .iter()
        .find(|(p, _)| *p == param)
        .map(|(_, v)| *v)
}
