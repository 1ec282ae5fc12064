//! The step metrics a review judges, read off the response between its output points, and
//! their derivatives with respect to the parameters.
//!
//! **Reading the metrics.** The state is solved on a fine grid ([`METRIC_DT`]) and every
//! crossing and extremum is located inside its interval on the quintic Hermite interpolant
//! of the state, its derivative f(x) and its second derivative J(x) f(x) at both ends (exact
//! to O(h⁶), so at 10 µs the 2.6 kHz pressure ringing is resolved to a part in 10⁵):
//! - rise time t_r: the first time φ2 = 0.9 φ2(T) (the paper's, section 4.1);
//! - settling time t_s: the last exit from φ2(T)(1 ± 0.02);
//! - overshoot 100 (P − |φ2(T)|)/|φ2(T)|, P the largest sgn(φ2(T)) φ2;
//! - final error |u(T) − φ2(T)| (degrees);
//! - peak and minimum pressure: the largest and smallest of p1, p2 over [0, T] (MPa).
//!
//! An extremum is refined on the two intervals about the largest grid value. That needs
//! a grid fine enough that the largest point lies next to the largest turn, which 10 µs is
//! for the 2.6 kHz ringing (a period is 38 points) and 50 µs is not: at 50 µs a narrow
//! trough falls between points that lie higher than another trough's lowest, and over
//! 300 samples of the example review at condition 9 the minimum pressure's mean is off by
//! 0.6 σ (tests/review.rs holds it above 0.1 σ; over 3000 samples its 99th percentile was
//! off by 1.8 σ).
//!
//! **At the steps** ([`metrics_on_steps`], the Monte Carlo samples and the worst cases,
//! which need values only). The metrics are read at the solve's own step points
//! (`solver::step_log`) with f known at each: the steps are set by the error estimate, so
//! they lie close where the state turns fast (about 45 µs apart in the ringing at rtol
//! 1e-7), and every turn between two points shows as a sign change of its rate. Each
//! such interval's top is estimated on the cubic Hermite interpolant of values and rates,
//! and the turns are refined on the quintic in the order of their estimates until the
//! next falls short of the best by more than four times the largest miss of an estimate
//! so far (`Trajectory::turns_above`); the crossings are refined as on a grid. Against a
//! reading at 10 µs of the same 300 samples solved at rtol 1e-10, every mean, σ and
//! percentile agrees to 3e-5 of its σ (tests/review.rs). φ2 on the output grid is read
//! there too ([`phi2_on_steps`]), on its quintic Hermite interpolant, whose second
//! derivatives are rates the points already hold (ẋ1 = x2 in eq. 19, so φ2'' = f_2): no
//! Jacobian, and no dense output, so a sample is solved on [0, T] with no output between
//! and no step pays DOP853's three dense-output stages (6% of a sample). On the 100
//! samples of tests/review.rs at conditions 1, 5 and 9 its statistics agree with a solve
//! at rtol 1e-11 to 1.2e-5 of their σ, and no sample is further off than DOP853's own
//! dense output at the same tolerance (5.3e-5 σ against 4.3e-4 σ at most): in the
//! settled part a step spans up to h·ω ≈ 5.5 of the hydraulic mode, where a seventh-order
//! polynomial in the stages is no better than one on exact derivatives at both ends.
//!
//! **Under other commands** ([`Metric::applies_to`]): the rise, overshoot and settling
//! are read against the value φ2 approaches, so they need a command that approaches one
//! (a step or a ramp); the final error needs a command that holds its last value (a step,
//! a ramp, a profile), not the instantaneous phase of a sine or chirp, whose review is the
//! frequency response's (module `frequency::review`); the pressure extremes mean the same
//! under any command and any load profile. A metric that does not apply is flagged
//! [`Flag::NotApplicable`], with no value. Nor do the metrics read against the settled end
//! (rise, overshoot, settling, final error) where the command has not reached its final
//! value by the horizon T ([`Command::final_time_s`] ≥ T: a slow ramp, a profile still
//! moving): φ2(T) is then still moving and they would mean nothing. They are flagged
//! [`Flag::Unfinished`], also `not_applicable` in the tables.
//!
//! **Their derivatives** from the trajectory sensitivities λ = ∂x/∂α at the located times
//! (solved with those times among the outputs, on the solver's dense output):
//! - a crossing of φ2(t*) = c φ2(T) moves by the implicit-function theorem,
//!   $\partial t^*/\partial α = (c\,λ_1(T) − λ_1(t^*)) / \dot φ_2(t^*)$;
//! - an interior extremum of x_j (ẋ_j(t*) = 0) changes by λ_j(t*) (the envelope theorem);
//! - the final error by −sgn(u(T) − φ2(T)) λ_1(T).
//!
//! Where a metric has no derivative it is flagged instead: an overshoot of exactly zero
//! (the maximum is the end point), a settling time that would jump to another oscillation
//! peak (an excursion within 10% of the band's edge), a crossing at a standstill, two
//! extrema within 0.1% of each other (the metric is their maximum: a kink).

use crate::command::Command;
use crate::condition::Condition;
use crate::error::SolveError;
use crate::model::{Model, N_STATES};
use crate::solver::{Method, Place, Solution, SolveOptions, StepPoints, solve};

/// Output spacing of the solve the metrics are read from (s).
pub const METRIC_DT: f64 = 1e-5;

/// The metrics a review judges; [`Metric::key`] names them in review files and tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Metric {
    /// 0 → 90% of φ2(T) (ms).
    RiseTime,
    /// (max φ2 − φ2(T)) / |φ2(T)| (%).
    Overshoot,
    /// Last exit from ±2% of φ2(T) (ms).
    SettlingTime,
    /// |u(T) − φ2(T)| (deg).
    FinalError,
    /// max over t of p1 and p2 (MPa).
    PeakPressure,
    /// min over t of p1 and p2 (MPa).
    MinPressure,
}

impl Metric {
    /// How many metrics there are.
    pub const COUNT: usize = 6;
    /// All, in table order.
    pub const ALL: [Metric; Metric::COUNT] = [
        Metric::RiseTime,
        Metric::Overshoot,
        Metric::SettlingTime,
        Metric::FinalError,
        Metric::PeakPressure,
        Metric::MinPressure,
    ];

    /// The key in review files and the `metric` column of the tables.
    pub fn key(self) -> &'static str {
        match self {
            Metric::RiseTime => "rise_time_ms",
            Metric::Overshoot => "overshoot_pct",
            Metric::SettlingTime => "settling_time_ms",
            Metric::FinalError => "final_error_deg",
            Metric::PeakPressure => "peak_pressure_mpa",
            Metric::MinPressure => "min_pressure_mpa",
        }
    }

    /// Its name in words, for figures and reports.
    pub fn name(self) -> &'static str {
        match self {
            Metric::RiseTime => "rise time",
            Metric::Overshoot => "overshoot",
            Metric::SettlingTime => "settling time",
            Metric::FinalError => "final error",
            Metric::PeakPressure => "peak pressure",
            Metric::MinPressure => "minimum pressure",
        }
    }

    /// The unit.
    pub fn unit(self) -> &'static str {
        match self {
            Metric::RiseTime | Metric::SettlingTime => "ms",
            Metric::Overshoot => "%",
            Metric::FinalError => "deg",
            Metric::PeakPressure | Metric::MinPressure => "MPa",
        }
    }

    /// Position in [`Metric::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The metric of a key, if any.
    pub fn from_key(key: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.key() == key)
    }

    /// Whether the metric means something under `command` (module docs): rise, overshoot
    /// and settling under a step or a ramp, the final error under a command that holds
    /// its last value (not a sine or a chirp), the pressures under any.
    pub fn applies_to(self, command: &Command) -> bool {
        let approaches = matches!(command, Command::Step | Command::Ramp { .. });
        match self {
            Metric::RiseTime | Metric::Overshoot | Metric::SettlingTime => approaches,
            Metric::FinalError => approaches || matches!(command, Command::Profile(_)),
            Metric::PeakPressure | Metric::MinPressure => true,
        }
    }

    /// Whether the metric is read against the response's settled end φ2(T) or u(T).
    pub fn needs_settled_end(self) -> bool {
        !matches!(self, Metric::PeakPressure | Metric::MinPressure)
    }

    /// Why the metric has no value under `condition`, if so: not one of its command's
    /// ([`Flag::NotApplicable`]), or read against an end the command has not reached by
    /// the horizon ([`Flag::Unfinished`]).
    pub fn not_applicable(self, condition: &Condition) -> Option<Flag> {
        if !self.applies_to(&condition.command) {
            return Some(Flag::NotApplicable);
        }
        let unfinished = condition
            .command
            .final_time_s(condition.amplitude_deg)
            .is_some_and(|t| t >= condition.horizon_s);
        (unfinished && self.needs_settled_end()).then_some(Flag::Unfinished)
    }
}

/// How a metric's derivative follows from λ at its time ([`MetricReading::gradient`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// 1000 t*, where φ2(t*) = c φ2(T) (the rise and settling times, in ms).
    Crossing {
        /// The level as a fraction of φ2(T).
        c: f64,
    },
    /// 100 (s φ2(t*) − |φ2(T)|)/|φ2(T)|, s = sgn φ2(T), t* an interior maximum.
    Overshoot,
    /// (180/π) |u(T) − φ2(T)|.
    FinalError,
    /// x_j(t*)/10⁶, t* an extremum of the pressure x_j (interior, or t = 0).
    Extremum {
        /// The state component.
        component: usize,
    },
}

/// Why a metric has no derivative.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flag {
    /// φ2 never reaches 90% of its final value: no rise time.
    NeverRises,
    /// The maximum is the end point: an overshoot of 0, where it has no derivative.
    NoOvershoot,
    /// φ2 never leaves ±2% of its final value: a settling time of 0.
    NeverLeavesBand,
    /// The last excursion out of the band is within 10% of its edge: the settling time may
    /// jump to an earlier peak.
    SettlingJumpsEarlier,
    /// A later peak is within 10% of the band's edge: the settling time may jump to it.
    SettlingJumpsLater,
    /// φ2 turns at the band's edge.
    TurnsAtEdge,
    /// u(T) = φ2(T): |u(T) − φ2(T)| has no derivative at 0.
    ZeroError,
    /// p1 and p2 reach the extremum within 0.1% of each other: their maximum has a kink.
    Tie,
    /// Not a metric of the condition's command ([`Metric::applies_to`]): no value.
    NotApplicable,
    /// Read against the settled end, but the command reaches its final value only at or
    /// after the horizon ([`Metric::not_applicable`]): no value. `not_applicable` in the
    /// tables.
    Unfinished,
}

impl Flag {
    /// The code in the tables' `flag` column.
    pub fn code(self) -> &'static str {
        match self {
            Flag::NeverRises => "never_rises",
            Flag::NoOvershoot => "no_overshoot",
            Flag::NeverLeavesBand => "never_leaves_band",
            Flag::SettlingJumpsEarlier => "settling_may_jump_earlier",
            Flag::SettlingJumpsLater => "settling_may_jump_later",
            Flag::TurnsAtEdge => "turns_at_band_edge",
            Flag::ZeroError => "zero_error",
            Flag::Tie => "p1_p2_tie",
            Flag::NotApplicable | Flag::Unfinished => "not_applicable",
        }
    }

    /// Whether the metric has no value at all here (not merely no derivative).
    pub fn is_not_applicable(self) -> bool {
        matches!(self, Flag::NotApplicable | Flag::Unfinished)
    }
}

impl std::fmt::Display for Flag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Flag::NeverRises => "φ2 never reaches 90% of its final value",
            Flag::NoOvershoot => {
                "no overshoot: the maximum is the end point, where 0 has no derivative"
            }
            Flag::NeverLeavesBand => "φ2 never leaves ±2% of its final value",
            Flag::SettlingJumpsEarlier => {
                "the last excursion is within 10% of the band's edge: the settling time may \
                 jump to an earlier peak"
            }
            Flag::SettlingJumpsLater => {
                "a later peak is within 10% of the band's edge: the settling time may jump to it"
            }
            Flag::TurnsAtEdge => "φ2 turns at the band's edge",
            Flag::ZeroError => "zero final error: |u(T) − φ2(T)| has no derivative there",
            Flag::Tie => "p1 and p2 reach it within 0.1% of each other: a kink",
            Flag::NotApplicable => "not a metric of this command",
            Flag::Unfinished => {
                "the command reaches its final value only at or after the horizon: nothing \
                 has settled (a longer --horizon, or a faster command)"
            }
        })
    }
}

/// One metric as read off a response.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricReading {
    /// The metric.
    pub metric: Metric,
    /// Its value in [`Metric::unit`] (NaN if it does not exist, e.g. never reaching 90%).
    pub value: f64,
    /// The time it is read at (s).
    pub t: f64,
    /// How its derivative is formed.
    pub reading: Reading,
    /// Why it has no derivative, if it has none.
    pub flag: Option<Flag>,
}

impl MetricReading {
    /// ∂m/∂α_j from the command u(T) at the horizon, the state x(t*) at the metric's time,
    /// x(T), λ_j(t*) and λ_j(T) (SI per SI unit of α_j); NaN where the metric is flagged or
    /// does not exist.
    pub fn gradient(
        &self,
        command_at_end_rad: f64,
        (x_at, x_end): (&[f64; N_STATES], &[f64; N_STATES]),
        (l_at, l_end): (&[f64; N_STATES], &[f64; N_STATES]),
    ) -> f64 {
        if self.flag.is_some() || !self.value.is_finite() {
            return f64::NAN;
        }
        let f = x_end[0];
        match self.reading {
            Reading::Crossing { c } => 1e3 * (c * l_end[0] - l_at[0]) / x_at[1],
            Reading::Overshoot => {
                let s = f.signum();
                let (peak, dpeak, df) = (s * x_at[0], s * l_at[0], s * l_end[0]);
                100.0 * (dpeak * f.abs() - peak * df) / (f * f)
            }
            Reading::FinalError => -(command_at_end_rad - f).signum() * l_end[0].to_degrees(),
            Reading::Extremum { component } => l_at[component] / 1e6,
        }
    }
}

/// A state trajectory on a grid or at a solve's step points, for reading metrics between
/// the points; the second time derivative J(x) f(x) is evaluated only at the few points
/// whose intervals are refined, and so is f(x) where the points do not carry it (φ̇2 is
/// itself a state).
struct Trajectory<'a> {
    model: &'a Model,
    t: &'a [f64],
    /// The states: component i at time k is `y[k·row + first + i·stride]`.
    y: &'a [f64],
    /// f at every point, laid out as `y`, where it is known (step points).
    f: Option<&'a [f64]>,
    row: usize,
    first: usize,
    stride: usize,
}

impl<'a> Trajectory<'a> {
    /// The trajectory of `model` in its `solution`.
    fn new(model: &'a Model, solution: &'a Solution) -> Self {
        Self {
            model,
            t: &solution.t,
            y: &solution.y,
            f: None,
            row: solution.dim,
            first: 0,
            stride: 1,
        }
    }

    /// The trajectory of `model` at the step points of a solve of a system that holds it
    /// at `place` (its state i at `place.first + i·place.stride` of each point).
    fn on_steps(model: &'a Model, steps: &'a StepPoints, place: Place) -> Self {
        Self {
            model,
            t: &steps.t,
            y: &steps.y,
            f: Some(&steps.f),
            row: steps.dim,
            first: place.first,
            stride: place.stride,
        }
    }

    /// Where component i at time k is.
    #[inline]
    fn at(&self, k: usize, i: usize) -> usize {
        k * self.row + self.first + i * self.stride
    }

    /// Component i of the state at time k.
    #[inline]
    fn xi(&self, k: usize, i: usize) -> f64 {
        self.y[self.at(k, i)]
    }

    /// The state at time k.
    fn x(&self, k: usize) -> [f64; N_STATES] {
        std::array::from_fn(|i| self.xi(k, i))
    }

    /// Component i of f(x_k) and of the second time derivative J(x_k) f(x_k): for φ2
    /// (i = 0) that is f_2 (eq. 19: ẋ1 = x2, so row 0 of J is e_2 and the product is f_2
    /// exactly), with no Jacobian; for the others row i of J times f.
    fn derivatives(&self, k: usize, i: usize) -> (f64, f64) {
        let f = match self.f {
            Some(f) if i == 0 => return (f[self.at(k, 0)], f[self.at(k, 1)]),
            Some(f) => std::array::from_fn(|c| f[self.at(k, c)]),
            None => self.model.rhs(self.t[k], &self.x(k)),
        };
        if i == 0 {
            return (f[0], f[1]);
        }
        let j = self.model.jacobian_x(&self.x(k));
        (f[i], (0..N_STATES).map(|c| j[i][c] * f[c]).sum())
    }

    /// The quintic Hermite interpolant of component `i` on interval `k` (t_k, t_{k+1}), as
    /// polynomial coefficients in θ ∈ [0, 1].
    #[inline]
    fn quintic(&self, k: usize, i: usize) -> [f64; 6] {
        let h = self.t[k + 1] - self.t[k];
        let ((f0, g0), (f1, g1)) = (self.derivatives(k, i), self.derivatives(k + 1, i));
        let (y0, y1) = (self.xi(k, i), self.xi(k + 1, i));
        quintic_coefficients((y0, y1), (h * f0, h * f1), (h * h * g0, h * h * g1))
    }

    /// φ2 at the times `t` (inside the points' span, increasing), where the points carry
    /// their rates: at a point its value, between two on its quintic Hermite interpolant
    /// ([`Trajectory::quintic`]), whose rate and second derivative there are the points'
    /// own f_1 = x2 and f_2 = ẋ2 (eq. 19: ẋ1 = x2), with no Jacobian.
    fn phi2_at(&self, t: &[f64]) -> Vec<f64> {
        assert!(self.f.is_some(), "φ2 off the points needs their rates");
        let last = self.t.len() - 1;
        let mut k = 0;
        t.iter()
            .map(|&to| {
                // the interval (t_k, t_{k+1}] that holds `to`, or the first point itself
                while k < last && self.t[k + 1] < to {
                    k += 1;
                }
                if to == self.t[k] || k == last {
                    return self.xi(k, 0);
                }
                if to == self.t[k + 1] {
                    return self.xi(k + 1, 0);
                }
                let h = self.t[k + 1] - self.t[k];
                let p = self.quintic(k, 0);
                eval(&p, (to - self.t[k]) / h)
            })
            .collect()
    }

    /// Root of `p − level` on interval `k` (a sign change at its ends), by bisection: the
    /// time and θ.
    fn crossing(&self, k: usize, i: usize, level: f64) -> f64 {
        let p = self.quintic(k, i);
        let root = bisect(|th| eval(&p, th) - level);
        self.t[k] + root * (self.t[k + 1] - self.t[k])
    }

    /// The value of x_i where it turns inside interval `k` (its extremum there).
    fn extremum_on(&self, k: usize, i: usize) -> f64 {
        let p = self.quintic(k, i);
        let dp = derivative(&p);
        let s0 = eval(&dp, 0.0).signum();
        eval(&p, bisect(|th| eval(&dp, th) * s0))
    }

    /// The grid point of the largest s·x_i for each (i, s) of `which`, in one scan of the
    /// grid; of equal values the last (as `Iterator::max_by` takes it).
    fn largest_on_grid<const M: usize>(&self, which: [(usize, f64); M]) -> [usize; M] {
        // total_cmp's order as integers (its own definition): blocks of the grid reduce to
        // their largest keys without a branch, and only a block that reaches the largest so
        // far is searched, from its end, for the point
        let key = |x: f64| {
            let bits = x.to_bits() as i64;
            bits ^ ((((bits >> 63) as u64) >> 1) as i64)
        };
        let keys = |k: usize| which.map(|(i, s)| key(s * self.xi(k, i)));
        const BLOCK: usize = 16;
        let n = self.t.len();
        let (mut largest, mut at) = (keys(0), [0; M]);
        let mut start = 1;
        while start < n {
            let end = (start + BLOCK).min(n);
            let mut block = [i64::MIN; M];
            for k in start..end {
                let kk = keys(k);
                for m in 0..M {
                    block[m] = block[m].max(kk[m]);
                }
            }
            for m in 0..M {
                if block[m] >= largest[m] {
                    largest[m] = block[m];
                    let (i, s) = which[m];
                    at[m] = (start..end)
                        .rev()
                        .find(|&k| key(s * self.xi(k, i)) == block[m])
                        .unwrap_or(at[m]);
                }
            }
            start = end;
        }
        at
    }

    /// The largest s·x_i over [t_0, t_end] (s = ±1: maximum or minimum) for each (i, s) of
    /// `which`: value (as s·x_i) and time, refined on the two intervals about the largest
    /// grid value; where the rates are known at every point, on the turns between points
    /// instead ([`Trajectory::turns_above`]).
    fn extrema<const M: usize>(&self, which: [(usize, f64); M]) -> [(f64, f64); M] {
        if let Some(f) = self.f {
            return self.turns_above(f, which);
        }
        let n = self.t.len();
        let at = self.largest_on_grid(which);
        std::array::from_fn(|m| {
            let ((i, s), k) = (which[m], at[m]);
            let mut best = (s * self.xi(k, i), self.t[k]);
            for interval in [k.checked_sub(1), (k + 1 < n).then_some(k)]
                .into_iter()
                .flatten()
            {
                if let Some(top) = self.top_on(interval, i, s)
                    && top.0 > best.0
                {
                    best = top;
                }
            }
            best
        })
    }

    /// The largest s·x_i inside interval `k` and its time, on the quintic, if s·x_i turns
    /// there (its rate goes from positive to negative).
    fn top_on(&self, k: usize, i: usize, s: f64) -> Option<(f64, f64)> {
        let p = self.quintic(k, i).map(|c| s * c);
        let dp = derivative(&p);
        if eval(&dp, 0.0).signum() * eval(&dp, 1.0).signum() >= 0.0 {
            return None;
        }
        let th = bisect(|th| eval(&dp, th) * eval(&dp, 0.0).signum());
        let h = self.t[k + 1] - self.t[k];
        Some((eval(&p, th), self.t[k] + th * h))
    }

    /// The largest s·x_i for each (i, s) of `which` where the rates f are known at every
    /// point: the largest point, or a larger turn of s·x_i between two points. Each interval
    /// whose s·f_i goes from positive to not positive holds a turn, which the points on
    /// either side can both miss (a narrow trough between points that lie higher than
    /// another trough's lowest). Its top is estimated on the cubic Hermite interpolant of
    /// the values and rates, and the turns are refined on the quintic in the order of their
    /// estimates (the highest always) until the next estimate falls short of the best found
    /// by more than four times the largest miss of an estimate so far. One scan of the
    /// points finds the largest point (the last of equal values) and the turns of all.
    fn turns_above<const M: usize>(&self, f: &[f64], which: [(usize, f64); M]) -> [(f64, f64); M] {
        let n = self.t.len();
        let scan = |(i, s): (usize, f64)| {
            let value = |k: usize| (s * self.xi(k, i), s * f[self.at(k, i)]);
            let mut turns: Vec<(f64, usize)> = Vec::new();
            let (mut y0, mut r0) = value(0);
            let mut best = (y0, self.t[0]);
            for k in 0..n - 1 {
                let (y1, r1) = value(k + 1);
                if y1 >= best.0 {
                    best = (y1, self.t[k + 1]);
                }
                if r0 > 0.0 && r1 <= 0.0 {
                    let h = self.t[k + 1] - self.t[k];
                    turns.push((cubic_top((y0, y1), (h * r0, h * r1)), k));
                }
                (y0, r0) = (y1, r1);
            }
            (best, turns)
        };
        let mut scanned = which.map(scan);
        std::array::from_fn(|m| {
            let (i, s) = which[m];
            let (mut best, mut turns) = std::mem::take(&mut scanned[m]);
            turns.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            let mut miss = 0.0_f64;
            for (refined, &(estimate, k)) in turns.iter().enumerate() {
                if refined >= 1 && estimate < best.0 - 4.0 * miss {
                    break;
                }
                if let Some(top) = self.top_on(k, i, s) {
                    miss = miss.max((top.0 - estimate).abs());
                    if top.0 > best.0 {
                        best = top;
                    }
                }
            }
            best
        })
    }
}

/// The largest value on [0, 1] of the cubic Hermite interpolant of the values `(y0, y1)`
/// and the rates `(d0, d1)` (scaled by the interval's length).
fn cubic_top((y0, y1): (f64, f64), (d0, d1): (f64, f64)) -> f64 {
    let dy = y1 - y0;
    let (c1, c2, c3) = (d0, 3.0 * dy - 2.0 * d0 - d1, -2.0 * dy + d0 + d1);
    let p = |th: f64| y0 + th * (c1 + th * (c2 + th * c3));
    // p'(θ) = c1 + 2 c2 θ + 3 c3 θ²: its roots inside [0, 1], and the ends
    let (a, b, c) = (3.0 * c3, 2.0 * c2, c1);
    let disc = b * b - 4.0 * a * c;
    let mut top = y0.max(y1);
    if disc >= 0.0 {
        let q = -0.5 * (b + b.signum() * disc.sqrt());
        for th in [q / a, c / q] {
            if (0.0..=1.0).contains(&th) {
                top = top.max(p(th));
            }
        }
    }
    top
}

/// p(θ) = y0 + d0 θ + s0/2 θ² + a θ³ + b θ⁴ + c θ⁵ with p(1) = y1, p'(1) = d1, p''(1) = s1
/// (d, s: the derivatives scaled by h and h²).
fn quintic_coefficients(
    (y0, y1): (f64, f64),
    (d0, d1): (f64, f64),
    (s0, s1): (f64, f64),
) -> [f64; 6] {
    let r0 = y1 - y0 - d0 - s0 / 2.0;
    let r1 = d1 - d0 - s0;
    let r2 = s1 - s0;
    let a = 10.0 * r0 - 4.0 * r1 + r2 / 2.0;
    let b = -15.0 * r0 + 7.0 * r1 - r2;
    let c = 6.0 * r0 - 3.0 * r1 + r2 / 2.0;
    [y0, d0, s0 / 2.0, a, b, c]
}

fn eval(p: &[f64], th: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, c| acc * th + c)
}

fn derivative(p: &[f64; 6]) -> [f64; 5] {
    std::array::from_fn(|k| (k + 1) as f64 * p[k + 1])
}

/// The root in [0, 1] of a function positive at 0 and negative at 1 or the reverse.
fn bisect(f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    let s0 = f(0.0).signum();
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if f(mid).signum() == s0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The largest p1 and p2 over a solution of `model` (Pa), each refined as the review's
/// peak pressure is (module docs).
pub(crate) fn chamber_peaks(model: &Model, solution: &Solution) -> [f64; 2] {
    let tr = Trajectory::new(model, solution);
    tr.extrema([(4, 1.0), (5, 1.0)]).map(|(v, _)| v)
}

/// A fine grid for reading metrics under `condition`: [0, T] at about `dt` (the horizon
/// included), e.g. [`METRIC_DT`].
pub fn metric_grid(condition: &Condition, dt: f64) -> Vec<f64> {
    let t_end = condition.horizon_s;
    let n = ((t_end / dt).round() as usize).max(1);
    (0..=n).map(|k| t_end * k as f64 / n as f64).collect()
}

/// Solves the state of `model` on [`metric_grid`] at [`METRIC_DT`] and reads the metrics off it, in
/// [`Metric::ALL`]'s order.
pub fn read_metrics(
    model: &Model,
    condition: &Condition,
    method: Method,
    options: &SolveOptions,
) -> Result<Vec<MetricReading>, SolveError> {
    let grid = metric_grid(condition, METRIC_DT);
    let solution = solve(model, &model.initial_state(), &grid, method, options)?;
    Ok(metrics_of(model, condition, &solution))
}

/// The metrics of a solution on a fine grid (e.g. [`metric_grid`]), in [`Metric::ALL`]'s
/// order.
pub fn metrics_of(model: &Model, condition: &Condition, solution: &Solution) -> Vec<MetricReading> {
    read(&Trajectory::new(model, solution), condition)
}

/// The metrics read at the step points of a solve of `model` (the Monte Carlo samples' and
/// the worst cases', [`crate::sampling::solve_sample`]), in [`Metric::ALL`]'s order: as
/// [`metrics_of`] reads them, and every turn of φ2, p1 and p2 between two points found by
/// its rates (module docs).
pub fn metrics_on_steps(
    model: &Model,
    condition: &Condition,
    steps: &StepPoints,
) -> Vec<MetricReading> {
    metrics_in_place(model, condition, steps, Place::WHOLE)
}

/// [`metrics_on_steps`] of the model at `place` in the step points of a batch.
pub(crate) fn metrics_in_place(
    model: &Model,
    condition: &Condition,
    steps: &StepPoints,
    place: Place,
) -> Vec<MetricReading> {
    read(&Trajectory::on_steps(model, steps, place), condition)
}

/// φ2 at the times `t` (inside the solve's span, increasing) from the step points of a
/// solve of `model`: at a step point its value, between two on the quintic Hermite
/// interpolant of its values, rates and second derivatives there (module docs, "At the
/// steps"). The Monte Carlo samples' φ2 on the output grid, in place of the solver's dense
/// output.
pub fn phi2_on_steps(model: &Model, steps: &StepPoints, t: &[f64]) -> Vec<f64> {
    phi2_in_place(model, steps, Place::WHOLE, t)
}

/// [`phi2_on_steps`] of the model at `place` in the step points of a batch.
pub(crate) fn phi2_in_place(
    model: &Model,
    steps: &StepPoints,
    place: Place,
    t: &[f64],
) -> Vec<f64> {
    Trajectory::on_steps(model, steps, place).phi2_at(t)
}

fn read(tr: &Trajectory, condition: &Condition) -> Vec<MetricReading> {
    let n = tr.t.len();
    let t_end = tr.t[n - 1];
    let f = tr.xi(n - 1, 0);
    let s = f.signum();
    let reading = |metric, value, t, reading, flag| MetricReading {
        metric,
        value,
        t,
        reading,
        flag,
    };

    // rise time: the first time s·φ2 reaches 0.9 |F|
    let target = 0.9 * f;
    let rise = (0..n - 1)
        .find(|&k| s * (tr.xi(k, 0) - target) < 0.0 && s * (tr.xi(k + 1, 0) - target) >= 0.0)
        .map(|k| tr.crossing(k, 0, target));
    let rise = match rise {
        Some(t) => reading(
            Metric::RiseTime,
            1e3 * t,
            t,
            Reading::Crossing { c: 0.9 },
            None,
        ),
        None => reading(
            Metric::RiseTime,
            f64::NAN,
            t_end,
            Reading::Crossing { c: 0.9 },
            Some(Flag::NeverRises),
        ),
    };

    // the extrema of s·φ2 and of p1 and p2 either way, in one scan of the grid
    let [(peak, t_peak), p1_max, p2_max, p1_min, p2_min] =
        tr.extrema([(0, s), (4, 1.0), (5, 1.0), (4, -1.0), (5, -1.0)]);

    // overshoot: the largest s·φ2 against |F|
    let overshoot = if peak > f.abs() && t_peak < t_end {
        reading(
            Metric::Overshoot,
            100.0 * (peak - f.abs()) / f.abs(),
            t_peak,
            Reading::Overshoot,
            None,
        )
    } else {
        reading(
            Metric::Overshoot,
            0.0,
            t_end,
            Reading::Overshoot,
            Some(Flag::NoOvershoot),
        )
    };

    // settling time: the last exit from F(1 ± 0.02)
    let band = 0.02 * f.abs();
    let outside = |k: usize| (tr.xi(k, 0) - f).abs() > band;
    let settling = match (0..n).rev().find(|&k| outside(k)) {
        Some(k) if k + 1 < n => {
            let side = (tr.xi(k, 0) - f).signum();
            let level = f + side * band;
            let t = tr.crossing(k, 0, level);
            // the excursion it exits from, and the largest one after it
            let excursion_before = (0..=k)
                .rev()
                .take_while(|&j| outside(j))
                .map(|j| (tr.xi(j, 0) - f).abs())
                .fold(0.0, f64::max);
            // the later turning points of φ2 (inside the band)
            let after = (k + 1..n - 1)
                .filter(|&j| tr.xi(j, 1) * tr.xi(j + 1, 1) <= 0.0)
                .map(|j| tr.extremum_on(j, 0))
                .fold(0.0, |a: f64, v| a.max((v - f).abs()));
            let flag = if excursion_before < 1.1 * band {
                Some(Flag::SettlingJumpsEarlier)
            } else if after > 0.9 * band {
                Some(Flag::SettlingJumpsLater)
            } else if tr.xi(k, 1) * tr.xi(k + 1, 1) <= 0.0 {
                Some(Flag::TurnsAtEdge)
            } else {
                None
            };
            reading(
                Metric::SettlingTime,
                1e3 * t,
                t,
                Reading::Crossing { c: level / f },
                flag,
            )
        }
        _ => reading(
            Metric::SettlingTime,
            0.0,
            0.0,
            Reading::Crossing { c: 1.0 },
            Some(Flag::NeverLeavesBand),
        ),
    };

    let error = condition.command_rad(t_end) - f;
    let final_error = reading(
        Metric::FinalError,
        error.abs().to_degrees(),
        t_end,
        Reading::FinalError,
        (error == 0.0).then_some(Flag::ZeroError),
    );

    let pressure = |metric, s: f64, [(a, ta), (b, tb)]: [(f64, f64); 2]| {
        let (v, t, component, other) = if a >= b { (a, ta, 4, b) } else { (b, tb, 5, a) };
        // both at t = 0 is the initial state, the same for every α: no kink
        let tie = (v - other).abs() <= 1e-3 * v.abs().max(1.0) && ta.max(tb) > 0.0;
        reading(
            metric,
            s * v / 1e6,
            t,
            Reading::Extremum { component },
            tie.then_some(Flag::Tie),
        )
    };
    let mut readings = vec![
        rise,
        overshoot,
        settling,
        final_error,
        pressure(Metric::PeakPressure, 1.0, [p1_max, p2_max]),
        pressure(Metric::MinPressure, -1.0, [p1_min, p2_min]),
    ];
    for r in &mut readings {
        if let Some(flag) = r.metric.not_applicable(condition) {
            (r.value, r.t, r.flag) = (f64::NAN, t_end, Some(flag));
        }
    }
    readings
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One scan finds, for every (component, sign), the grid point `max_by` finds alone:
    /// the last of equal values, -0 below +0, on plateaus over several blocks, at the ends,
    /// on a grid that is not a whole number of blocks.
    #[test]
    fn one_scan_finds_each_extremum_max_by_finds() {
        use crate::prelude::{Condition, OrificeLaw, Params};
        let condition = Condition::table2(9).unwrap();
        let model = Model::new(&Params::paper(), &condition, OrificeLaw::SignedRoot).unwrap();
        let n = 103;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = (0..n)
            .flat_map(|k| {
                let k = k as f64;
                [
                    (0.3 * k).sin(),                   // turns inside
                    (k / 10.0).floor().min(3.0),       // plateaus: ties over blocks
                    if k == 7.0 { -0.0 } else { 0.0 }, // -0 once among +0
                    k,                                 // largest at the end
                    -k,                                // largest at the start
                    (k - 51.0).abs(),                  // equal at both ends
                ]
            })
            .collect();
        let solution = Solution {
            t,
            y,
            dim: N_STATES,
            stats: Default::default(),
        };
        let tr = Trajectory::new(&model, &solution);
        let which: [(usize, f64); 12] =
            std::array::from_fn(|m| (m % N_STATES, if m < N_STATES { 1.0 } else { -1.0 }));
        let alone = which.map(|(i, s)| {
            (0..n)
                .max_by(|&a, &b| (s * tr.xi(a, i)).total_cmp(&(s * tr.xi(b, i))))
                .unwrap()
        });
        assert_eq!(tr.largest_on_grid(which), alone);
        // and the ties are where they should be: the last of a plateau, +0 above -0
        assert_eq!([alone[1], alone[2], alone[5]], [102, 102, 102]);
        assert_eq!([alone[7], alone[8]], [9, 7]);
    }

    /// At the step points, the screened turns give bitwise the extrema that refining every
    /// turn gives: 20 samples of the example review at conditions 1, 5 and 9 (a screen that
    /// stopped too early, on a too small multiple of the estimates' miss, fails it).
    #[test]
    fn screened_turns_find_the_extrema_every_turn_finds() {
        use crate::prelude::{Condition, OrificeLaw, Params};
        use crate::sampling::{SAMPLE_RTOL, draw, solve_sample};
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
        let review = crate::ReviewFile::load(path, &Params::paper()).unwrap();
        let options = SolveOptions::with_rtol(SAMPLE_RTOL);
        let mut turns = 0;
        for n in [1, 5, 9] {
            let condition = Condition::table2(n).unwrap();
            for sample in 0..20 {
                let p = draw(&Params::paper(), &review.spread, sample);
                let model = Model::new(&p, &condition, OrificeLaw::SignedRoot).unwrap();
                let t = [0.0, condition.horizon_s];
                let (_, steps) = solve_sample(&model, &t, Method::Dop853, &options).unwrap();
                let tr = Trajectory::on_steps(&model, &steps, Place::WHOLE);
                let sign = tr.xi(tr.t.len() - 1, 0).signum();
                let which = [(0, sign), (4, 1.0), (5, 1.0), (4, -1.0), (5, -1.0)];
                let screened = tr.extrema(which);
                for (m, (i, s)) in which.into_iter().enumerate() {
                    let points = (0..tr.t.len()).map(|k| (s * tr.xi(k, i), tr.t[k]));
                    let tops: Vec<_> = (0..tr.t.len() - 1)
                        .filter_map(|k| tr.top_on(k, i, s))
                        .collect();
                    turns += tops.len();
                    let every = points.chain(tops).fold((f64::NEG_INFINITY, 0.0), |a, b| {
                        if b.0 > a.0 { b } else { a }
                    });
                    assert_eq!(
                        screened[m].0.to_bits(),
                        every.0.to_bits(),
                        "condition {n}, sample {sample}, ({i}, {s}): {:?} against {every:?}",
                        screened[m]
                    );
                }
            }
        }
        // the screen had turns to choose from
        assert!(turns > 1000, "{turns}");
    }

    /// The quintic reproduces a quintic polynomial exactly from its values and first two
    /// derivatives at the ends.
    #[test]
    fn quintic_hermite_is_exact_for_quintics() {
        let q = |t: f64| {
            0.3 - 1.1 * t + 0.7 * t * t + 2.0 * t.powi(3) - 1.3 * t.powi(4) + 0.4 * t.powi(5)
        };
        let dq = |t: f64| -1.1 + 1.4 * t + 6.0 * t * t - 5.2 * t.powi(3) + 2.0 * t.powi(4);
        let ddq = |t: f64| 1.4 + 12.0 * t - 15.6 * t * t + 8.0 * t.powi(3);
        let (a, b) = (0.5, 1.25);
        let h = b - a;
        let p = quintic_coefficients(
            (q(a), q(b)),
            (h * dq(a), h * dq(b)),
            (h * h * ddq(a), h * h * ddq(b)),
        );
        for th in [0.0, 0.2, 0.5, 0.9, 1.0] {
            let s = a + th * h;
            assert!((eval(&p, th) - q(s)).abs() < 1e-13, "θ = {th}");
        }
    }
}
