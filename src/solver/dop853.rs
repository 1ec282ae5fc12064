//! Dormand–Prince 8(5,3) with its seventh-order dense output (Hairer, Nørsett & Wanner,
//! Solving ODEs I, II.5 and II.10; the coefficients are those of their code DOP853, as
//! Numerical Recipes, 3rd ed., `stepperdopr853.h`, also prints them; the error estimate is
//! not, see below). The step loop is [`explicit_rk`]'s.
//!
//! Twelve stages per step (eleven plus f(y_{n+1}), which is the next step's first), and
//! three more on a step that has an output time inside it.
//!
//! **Error estimate.** The eighth-order solution is propagated and the step controlled by
//! its difference from the embedded fifth-order one, err = ‖h Σ (b_i − b̂_i) k_i‖ in the
//! weighted RMS norm of [`super::Tolerances`], with h_new = h·clamp(0.9·err^{-1/8}, 1/3, 6).
//! Hairer's code scales this by ‖e₅‖/√(‖e₅‖² + 0.01‖e₃‖²) with a third-order estimate e₃,
//! which makes it of order 8 on smooth problems; on the HHRA's sensitivities it is too
//! optimistic at the Δ = 0 crossings of the flow law, where λ has an integrable 1/√|Δ| rate
//! and every embedded solution is off by O(√h): measured on the nine conditions at rtol
//! 1e-8 / 1e-9 / 1e-10, Hairer's estimate left the worst I_E 7.9e-4 / 2.6e-5 / 4.4e-5 off
//! (not converging: λ itself off by 7e-6 of its peak at condition 7, rtol 1e-10), the
//! fifth-order one 3.6e-5 / 1.2e-6 / 1.8e-7, for 20-45% more steps.
//!
//! On the HHRA the steps are set by accuracy through the first tens of milliseconds (the
//! 2.6 kHz ringing under load) and at tight tolerances throughout: there DOP853 takes a
//! third to a quarter of DOPRI5's steps (MODEL.md, "Numerics worth knowing") at twice
//! the evaluations per step. Where stability sets the steps (the settled tail), its larger
//! stability region about makes up for the doubled stages.

// the coefficients as Hairer's DOP853 prints them, to 30 digits
#![allow(clippy::excessive_precision)]

use super::explicit_rk::{self, EmbeddedPair};
use super::stage_sum::{combine_at, nonzero};
use super::{OdeSystem, Output, SolveOptions, Stats, Tolerances};
use crate::error::SolveError;
use crate::scalar::Scalar;

/// Stages (0-based here, 1-based in Hairer's code): 0-11 the step's, 12 f(t + h, y_{n+1}),
/// 13-15 the dense output's.
const STAGES: usize = 16;

const C: [f64; STAGES] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510e+00,
    0.281649658092772603273242802490e+00,
    1.0 / 3.0,
    0.25,
    4.0 / 13.0,
    127.0 / 195.0,
    0.6,
    6.0 / 7.0,
    1.0,
    1.0,
    0.1,
    0.2,
    7.0 / 9.0,
];

/// Runge–Kutta matrix, row s the weights of stages 0..s in stage s.
const A: [[f64; STAGES]; STAGES] = {
    let mut a = [[0.0; STAGES]; STAGES];
    a[1][0] = 5.26001519587677318785587544488e-2;
    a[2][0] = 1.97250569845378994544595329183e-2;
    a[2][1] = 5.91751709536136983633785987549e-2;
    a[3][0] = 2.95875854768068491816892993775e-2;
    a[3][2] = 8.87627564304205475450678981324e-2;
    a[4][0] = 2.41365134159266685502369798665e-1;
    a[4][2] = -8.84549479328286085344864962717e-1;
    a[4][3] = 9.24834003261792003115737966543e-1;
    a[5][0] = 3.7037037037037037037037037037e-2;
    a[5][3] = 1.70828608729473871279604482173e-1;
    a[5][4] = 1.25467687566822425016691814123e-1;
    a[6][0] = 3.7109375e-2;
    a[6][3] = 1.70252211019544039314978060272e-1;
    a[6][4] = 6.02165389804559606850219397283e-2;
    a[6][5] = -1.7578125e-2;
    a[7][0] = 3.70920001185047927108779319836e-2;
    a[7][3] = 1.70383925712239993810214054705e-1;
    a[7][4] = 1.07262030446373284651809199168e-1;
    a[7][5] = -1.53194377486244017527936158236e-2;
    a[7][6] = 8.27378916381402288758473766002e-3;
    a[8][0] = 6.24110958716075717114429577812e-1;
    a[8][3] = -3.36089262944694129406857109825e0;
    a[8][4] = -8.68219346841726006818189891453e-1;
    a[8][5] = 2.75920996994467083049415600797e1;
    a[8][6] = 2.01540675504778934086186788979e1;
    a[8][7] = -4.34898841810699588477366255144e1;
    a[9][0] = 4.77662536438264365890433908527e-1;
    a[9][3] = -2.48811461997166764192642586468e0;
    a[9][4] = -5.90290826836842996371446475743e-1;
    a[9][5] = 2.12300514481811942347288949897e1;
    a[9][6] = 1.52792336328824235832596922938e1;
    a[9][7] = -3.32882109689848629194453265587e1;
    a[9][8] = -2.03312017085086261358222928593e-2;
    a[10][0] = -9.3714243008598732571704021658e-1;
    a[10][3] = 5.18637242884406370830023853209e0;
    a[10][4] = 1.09143734899672957818500254654e0;
    a[10][5] = -8.14978701074692612513997267357e0;
    a[10][6] = -1.85200656599969598641566180701e1;
    a[10][7] = 2.27394870993505042818970056734e1;
    a[10][8] = 2.49360555267965238987089396762e0;
    a[10][9] = -3.0467644718982195003823669022e0;
    a[11][0] = 2.27331014751653820792359768449e0;
    a[11][3] = -1.05344954667372501984066689879e1;
    a[11][4] = -2.00087205822486249909675718444e0;
    a[11][5] = -1.79589318631187989172765950534e1;
    a[11][6] = 2.79488845294199600508499808837e1;
    a[11][7] = -2.85899827713502369474065508674e0;
    a[11][8] = -8.87285693353062954433549289258e0;
    a[11][9] = 1.23605671757943030647266201528e1;
    a[11][10] = 6.43392746015763530355970484046e-1;
    // row 12 is y_{n+1} itself (the weights B)
    a[13][0] = 5.61675022830479523392909219681e-2;
    a[13][6] = 2.53500210216624811088794765333e-1;
    a[13][7] = -2.46239037470802489917441475441e-1;
    a[13][8] = -1.24191423263816360469010140626e-1;
    a[13][9] = 1.5329179827876569731206322685e-1;
    a[13][10] = 8.20105229563468988491666602057e-3;
    a[13][11] = 7.56789766054569976138603589584e-3;
    a[13][12] = -8.298e-3;
    a[14][0] = 3.18346481635021405060768473261e-2;
    a[14][5] = 2.83009096723667755288322961402e-2;
    a[14][6] = 5.35419883074385676223797384372e-2;
    a[14][7] = -5.49237485713909884646569340306e-2;
    a[14][10] = -1.08347328697249322858509316994e-4;
    a[14][11] = 3.82571090835658412954920192323e-4;
    a[14][12] = -3.40465008687404560802977114492e-4;
    a[14][13] = 1.41312443674632500278074618366e-1;
    a[15][0] = -4.28896301583791923408573538692e-1;
    a[15][5] = -4.69762141536116384314449447206e0;
    a[15][6] = 7.68342119606259904184240953878e0;
    a[15][7] = 4.06898981839711007970213554331e0;
    a[15][8] = 3.56727187455281109270669543021e-1;
    a[15][12] = -1.39902416515901462129418009734e-3;
    a[15][13] = 2.9475147891527723389556272149e0;
    a[15][14] = -9.15095847217987001081870187138e0;
    a
};

/// Weights of the eighth-order solution.
const B: [f64; 12] = [
    5.42937341165687622380535766363e-2,
    0.0,
    0.0,
    0.0,
    0.0,
    4.45031289275240888144113950566e0,
    1.89151789931450038304281599044e0,
    -5.8012039600105847814672114227e0,
    3.1116436695781989440891606237e-1,
    -1.52160949662516078556178806805e-1,
    2.01365400804030348374776537501e-1,
    4.47106157277725905176885569043e-2,
];

/// b − b̂₅: the fifth-order error estimate's weights (Hairer's er).
const E5: [f64; 12] = [
    0.1312004499419488073250102996e-01,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e+01,
    -0.4957589496572501915214079952e+00,
    0.1664377182454986536961530415e+01,
    -0.3503288487499736816886487290e+00,
    0.3341791187130174790297318841e+00,
    0.8192320648511571246570742613e-01,
    -0.2235530786388629525884427845e-01,
];

/// Dense-output weights (Hairer's d4.., d5.., d6.., d7..) on all sixteen stages.
const D: [[f64; STAGES]; 4] = [
    [
        -0.84289382761090128651353491142e+01,
        0.0,
        0.0,
        0.0,
        0.0,
        0.56671495351937776962531783590e+00,
        -0.30689499459498916912797304727e+01,
        0.23846676565120698287728149680e+01,
        0.21170345824450282767155149946e+01,
        -0.87139158377797299206789907490e+00,
        0.22404374302607882758541771650e+01,
        0.63157877876946881815570249290e+00,
        -0.88990336451333310820698117400e-01,
        0.18148505520854727256656404962e+02,
        -0.91946323924783554000451984436e+01,
        -0.44360363875948939664310572000e+01,
    ],
    [
        0.10427508642579134603413151009e+02,
        0.0,
        0.0,
        0.0,
        0.0,
        0.24228349177525818288430175319e+03,
        0.16520045171727028198505394887e+03,
        -0.37454675472269020279518312152e+03,
        -0.22113666853125306036270938578e+02,
        0.77334326684722638389603898808e+01,
        -0.30674084731089398182061213626e+02,
        -0.93321305264302278729567221706e+01,
        0.15697238121770843886131091075e+02,
        -0.31139403219565177677282850411e+02,
        -0.93529243588444783865713862664e+01,
        0.35816841486394083752465898540e+02,
    ],
    [
        0.19985053242002433820987653617e+02,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.38703730874935176555105901742e+03,
        -0.18917813819516756882830838328e+03,
        0.52780815920542364900561016686e+03,
        -0.11573902539959630126141871134e+02,
        0.68812326946963000169666922661e+01,
        -0.10006050966910838403183860980e+01,
        0.77771377980534432092869265740e+00,
        -0.27782057523535084065932004339e+01,
        -0.60196695231264120758267380846e+02,
        0.84320405506677161018159903784e+02,
        0.11992291136182789328035130030e+02,
    ],
    [
        -0.25693933462703749003312586129e+02,
        0.0,
        0.0,
        0.0,
        0.0,
        -0.15418974869023643374053993627e+03,
        -0.23152937917604549567536039109e+03,
        0.35763911791061412378285349910e+03,
        0.93405324183624310003907691704e+02,
        -0.37458323136451633156875139351e+02,
        0.10409964950896230045147246184e+03,
        0.29840293426660503123344363579e+02,
        -0.43533456590011143754432175058e+02,
        0.96324553959188282948394950600e+02,
        -0.39177261675615439165231486172e+02,
        -0.14972683625798562581422125276e+03,
    ],
];

/// Step-size control of DOP853: h_new = h·clamp(0.9·err^(−1/8), 1/3, 6) on acceptance
/// (no larger than h right after a rejection), h·max(0.9·err^(−1/8), 1/3) on rejection.
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.333;
const FAC_MAX: f64 = 6.0;

pub(super) fn integrate<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
    t_out: &[f64],
    options: &SolveOptions,
    out: &mut Output<T>,
) -> Result<Stats, SolveError> {
    let n = system.dim();
    let controlled = Tolerances::new(system, options).atol.len();
    let mut pair = Dop853 {
        tmp: vec![T::zero(); n],
        e5: vec![T::zero(); controlled],
        zeros: vec![T::zero(); n],
        dense: std::array::from_fn(|_| vec![T::zero(); n]),
        unread: n - system.quadratures(),
        terms: Terms::new(),
    };
    explicit_rk::integrate(system, &mut pair, y0, t_out, options, out).map(|(stats, _)| stats)
}

/// DOP853's scratch: a stage value, the error estimate and the dense output's rows.
pub(super) struct Dop853<T> {
    tmp: Vec<T>,
    e5: Vec<T>,
    zeros: Vec<T>,
    /// r5..r8 of the step being output (Hairer's rcont5..rcont8, each h·Σ d_j k_j).
    dense: [Vec<T>; 4],
    /// The components before the quadratures: the stage values need only these.
    unread: usize,
    terms: Terms,
}

/// The stages with non-zero weight in each sum of the tableau, found once per solve.
struct Terms {
    /// In stage s (rows of A).
    stage: [Vec<usize>; STAGES],
    /// In y_{n+1} (B) and the error estimate (E5).
    solution: Vec<usize>,
    error: Vec<usize>,
    /// In the dense output's rows (D).
    dense: [Vec<usize>; 4],
}

impl Terms {
    fn new() -> Self {
        Self {
            stage: std::array::from_fn(|s| nonzero(&A[s][..s])),
            solution: nonzero(&B),
            error: nonzero(&E5),
            dense: std::array::from_fn(|r| nonzero(&D[r])),
        }
    }
}

impl<T: Scalar> EmbeddedPair<T> for Dop853<T> {
    const STAGES: usize = STAGES;
    const FSAL: usize = 12;
    const ORDER: i32 = 8;
    const NODES: &'static [f64] = &C;
    const WEIGHTS: &'static [f64] = &B;

    // kept out of the step loop: inlined there, the sensitivity systems' stage loop
    // ran 4-6% slower than before the shared driver (cargo bench --bench sensitivity);
    // DOPRI5's, whose step response paid for an out-of-line loop, stays inlined
    #[inline(never)]
    fn attempt(
        &mut self,
        system: &impl OdeSystem<T>,
        t: f64,
        h: f64,
        tol: &Tolerances,
        (y, y1): (&[T], &mut [T]),
        k: &mut [Vec<T>],
        stats: &mut Stats,
    ) -> f64 {
        for s in 1..12 {
            let (done, rest) = k.split_at_mut(s);
            let at = &self.terms.stage[s];
            combine_at(&mut self.tmp[..self.unread], y, done, &A[s][..s], at, h);
            if B[s] == 0.0 {
                // stages 2-5: no weight in y_{n+1} or the dense output
                system.rhs_without_quadratures(t + C[s] * h, &self.tmp, &mut rest[0]);
            } else {
                system.rhs(t + C[s] * h, &self.tmp, &mut rest[0]);
            }
        }
        stats.rhs_evals += 11;
        combine_at(
            &mut self.e5,
            &self.zeros,
            &k[..12],
            &E5,
            &self.terms.error,
            1.0,
        );
        combine_at(y1, y, &k[..12], &B, &self.terms.solution, h);
        h * tol.norm(&self.e5, y, y1)
    }

    fn rejected(&self, h: f64, err: f64) -> f64 {
        h * (err.max(1e-300).powf(-0.125) * SAFETY).max(FAC_MIN)
    }

    fn accepted(&mut self, h: f64, err: f64) -> f64 {
        h * (err.max(1e-300).powf(-0.125) * SAFETY).clamp(FAC_MIN, FAC_MAX)
    }

    fn complete(
        &mut self,
        system: &impl OdeSystem<T>,
        t_new: f64,
        y1: &[T],
        k: &mut [Vec<T>],
        stats: &mut Stats,
    ) {
        system.rhs(t_new, y1, &mut k[12]);
        stats.rhs_evals += 1;
    }

    /// The three extra stages of the dense output and its coefficient rows r5..r8.
    fn prepare_dense(
        &mut self,
        system: &impl OdeSystem<T>,
        t: f64,
        h: f64,
        y: &[T],
        k: &mut [Vec<T>],
        stats: &mut Stats,
    ) {
        for s in 13..STAGES {
            let (done, rest) = k.split_at_mut(s);
            let at = &self.terms.stage[s];
            combine_at(&mut self.tmp[..self.unread], y, done, &A[s][..s], at, h);
            system.rhs(t + C[s] * h, &self.tmp, &mut rest[0]);
        }
        stats.rhs_evals += 3;
        for ((row, d), at) in self.dense.iter_mut().zip(&D).zip(&self.terms.dense) {
            combine_at(row, &self.zeros, k, d, at, h);
        }
    }

    fn dense_tails(&self, th: f64, _h: f64, _k: &[Vec<T>], tails: &mut [T]) {
        let [r5, r6, r7, r8] = &self.dense;
        let th1 = 1.0 - th;
        let rows = r5.iter().zip(r6).zip(r7).zip(r8);
        for (tail, (((r5, r6), r7), r8)) in tails.iter_mut().zip(rows) {
            *tail = *r5 + (*r6 + (*r7 + *r8 * th) * th1) * th;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{Method, solve_explicit};

    /// |R(iy)| of the step's stability function R(z) = 1 + z bᵀ(I − zA)⁻¹1, from the
    /// stages of y' = λy with hλ = iy.
    fn stability_on_imaginary_axis(y: f64) -> f64 {
        let mut k = [(0.0f64, 0.0f64); 12];
        for s in 0..12 {
            let (mut re, mut im) = (1.0, 0.0);
            for j in 0..s {
                re += A[s][j] * k[j].0;
                im += A[s][j] * k[j].1;
            }
            // k_s = iy · (re + i im)
            k[s] = (-y * im, y * re);
        }
        let (mut re, mut im) = (1.0, 0.0);
        for j in 0..12 {
            re += B[j] * k[j].0;
            im += B[j] * k[j].1;
        }
        re.hypot(im)
    }

    /// The README's account of the settled steps: DOP853 is stable on the imaginary axis
    /// up to h·ω = 5.96 (|R| ≤ 1, to rounding, on a 1e-3 grid to there, and > 1 just past it), and damps a
    /// barely damped mode by about 0.5% a step at h·ω = 3.4. A mistyped A or B moves both.
    #[test]
    fn stable_on_the_imaginary_axis_up_to_5_96() {
        let mut y = 1e-3;
        while y <= 5.96 {
            // |R| = 1 + O(y⁹) near 0 (order 8): allow the sums' rounding
            assert!(
                stability_on_imaginary_axis(y) <= 1.0 + 1e-12,
                "|R(i{y})| > 1"
            );
            y += 1e-3;
        }
        assert!(stability_on_imaginary_axis(5.97) > 1.0 + 1e-6);
        let r = stability_on_imaginary_axis(3.4);
        assert!((r - 0.9949).abs() < 1e-4, "|R(3.4i)| = {r}");
    }

    /// Row sums are the nodes, and the weights integrate t^q exactly up to q = 7; the error
    /// estimate is the difference of two solutions, so its weights integrate t^q to 0 up to
    /// the lower one's order. A mistyped coefficient fails one of these.
    #[test]
    fn the_tableau_satisfies_its_order_conditions() {
        for s in (1..12).chain(13..STAGES) {
            let sum: f64 = A[s].iter().sum();
            assert!((sum - C[s]).abs() < 1e-14, "row {s}: {sum} vs {}", C[s]);
        }
        for q in 0..8 {
            let quad: f64 = B.iter().zip(&C).map(|(b, c)| b * c.powi(q)).sum();
            let exact = 1.0 / (q as f64 + 1.0);
            assert!(
                (quad - exact).abs() < 1e-13,
                "Σ b c^{q} = {quad}, want {exact}"
            );
        }
        // the fifth-order embedded solution integrates t^q exactly up to q = 4 too
        for q in 0..5 {
            let quad: f64 = E5.iter().zip(&C).map(|(e, c)| e * c.powi(q)).sum();
            assert!(quad.abs() < 1e-13, "Σ e5 c^{q} = {quad}");
        }
    }

    /// y'' = −y as a system (y, y'), and a quadrature q' = y² that nothing reads.
    struct Oscillator;
    impl OdeSystem for Oscillator {
        fn dim(&self) -> usize {
            3
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -y[0];
            dy[2] = y[0] * y[0];
        }
        fn controlled_dim(&self) -> usize {
            2
        }
        fn quadratures(&self) -> usize {
            1
        }
    }

    fn exact(t: f64) -> [f64; 3] {
        [t.cos(), -t.sin(), t / 2.0 + (2.0 * t).sin() / 4.0]
    }

    /// Errors at the outputs (dense and step-end) scale with the tolerance, and the steps
    /// grow like rtol^(−1/8), an eighth-order method's.
    #[test]
    fn solves_an_oscillator_to_its_tolerance_on_a_dense_grid() {
        let t: Vec<f64> = (0..=200).map(|k| k as f64 * 0.05).collect();
        let mut steps = Vec::new();
        for rtol in [1e-6, 1e-9, 1e-12] {
            let s = solve_explicit(
                &Oscillator,
                &[1.0, 0.0, 0.0],
                &t,
                Method::Dop853,
                &SolveOptions::with_rtol(rtol),
            )
            .unwrap();
            let worst = (0..t.len())
                .flat_map(|k| (0..3).map(move |i| (k, i)))
                .map(|(k, i)| (s.state(k)[i] - exact(t[k])[i]).abs())
                .fold(0.0, f64::max);
            assert!(worst < 20.0 * rtol, "rtol {rtol}: error {worst}");
            assert!(s.stats.steps < 1000, "{:?}", s.stats);
            steps.push(s.stats.steps as f64);
        }
        let rate = (steps[2] / steps[0]).ln() / 1e6_f64.ln();
        assert!((0.09..0.16).contains(&rate), "steps {steps:?}: rate {rate}");
    }
}
