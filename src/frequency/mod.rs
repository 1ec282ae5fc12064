//! Frequency response of the nonlinear model the way a rig measures it, with exact
//! sensitivities: gain, phase and distortion under a sine at each frequency, the bandwidth
//! and the resonance peak, and their derivatives with respect to all 23 parameters.
//!
//! **Measurement.** At frequency f the model is driven by u = O + A sin 2πft (a step to the
//! offset O at t = 0, then the sine; [`crate::command::Command::Sine`]) and φ2 is sampled
//! at N points a period. The first p periods are discarded, p being the first period the
//! next one changes by less than `tolerance` ([`fourier::settled_period`]); period p is
//! projected on the fundamental ([`fourier`]): gain G = R/A (dB: 20 log₁₀ G), phase θ =
//! arg c (negative: φ2 lags u), distortion √(2P − R²)/R.
//!
//! **Sensitivities.** c is a linear functional of φ2 over period p, so ∂c/∂α_j is the same
//! functional of λ_{1,j} = ∂φ2/∂α_j (eq. 20b, solved with the state by
//! [`crate::sensitivity::first_order`]), and
//! $$\frac{∂G_{dB}}{∂α_j} = \frac{20}{\ln 10}\frac{\Re(\bar c\, ∂c/∂α_j)}{|c|^2}, \qquad
//!   \frac{∂θ}{∂α_j} = \frac{\Im(\bar c\, ∂c/∂α_j)}{|c|^2}.$$
//!
//! **Bandwidth.** The −3 dB frequency f₃ solves G_dB(f₃, α) = −3 (the first downward
//! crossing), the −90° frequency f₉₀ solves θ(f₉₀, α) = −90°; the bandwidth is the lower.
//! Each crossing is bracketed on the grid and refined by the Illinois method in ln f with
//! the window held at the bracket's periods ([`crossing`]). By the implicit-function
//! theorem ∂f_c/∂α_j = −(∂g/∂α_j)/(∂g/∂f) at the crossing, ∂g/∂α_j from one sensitivity
//! solve there and ∂g/∂ln f from a central difference (relative step 1e-4). The peak gain
//! is the largest G_dB, refined by golden section between the grid's neighbours; by the
//! envelope theorem its derivative is ∂G_dB/∂α_j at the peak, and the peak frequency's is
//! −(∂²G/∂ln f ∂α_j)/(∂²G/∂ln f²) (central differences of the sensitivities). At a peak on
//! the grid's edge the peak frequency is the edge and has no derivative (NaN).
//!
//! The metrics' sensitivities are reported relative, α_j ∂m/∂α_j.

pub mod csv;
pub mod fourier;
pub mod linear;
pub mod raw;
pub mod review;
pub mod settings;

use rayon::prelude::*;

use crate::command::Command;
use crate::condition::Condition;
use crate::error::{CommandError, Error};
use crate::model::{Model, OrificeLaw};
use crate::params::{N_AUX, N_PARAMS, ParamId, Params};
use crate::sampling::Batching;
use crate::sensitivity::{SensitivityOptions, first_order};
use crate::solver::{Method, SolveOptions, solve};
use crate::stats::{sigma_of, variance_parts};

pub use linear::Linearization;
pub use settings::FrequencyRequirements;

/// How the response is measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Sine amplitude A (°), default 2.
    pub amplitude_deg: f64,
    /// Offset O (°), default 45.
    pub offset_deg: f64,
    /// Load torque (N·m), default 0.
    pub load_nm: f64,
    /// Samples a period N (default 64: harmonics up to the 31st are resolved).
    pub samples_per_period: usize,
    /// Settling tolerance (default 1e-4): the next period changes the phasor by less.
    pub tolerance: f64,
    /// The transient to expect before the sine settles (s, default 0.3): the first
    /// horizon is this plus three periods, doubled until the response settles.
    pub transient_s: f64,
    /// Method and tolerance of the solves (default DOP853, rtol 1e-9).
    pub solve: SensitivityOptions,
    /// Orifice law.
    pub law: OrificeLaw,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            amplitude_deg: 2.0,
            offset_deg: 45.0,
            load_nm: 0.0,
            samples_per_period: 64,
            tolerance: 1e-4,
            transient_s: 0.3,
            solve: SensitivityOptions {
                method: Method::Dop853,
                solve: SolveOptions::with_rtol(1e-9),
                ..SensitivityOptions::default()
            },
            law: OrificeLaw::SignedRoot,
        }
    }
}

/// Most periods a measurement simulates before it gives up on settling.
pub const MAX_PERIODS: usize = 4096;

/// The longest horizon (s) a measurement simulates before it gives up on settling: with
/// [`MAX_PERIODS`] it bounds a measurement's work at every frequency (4096 periods are
/// 20.5 s at 200 Hz, 8192 s at 0.5 Hz). The actuator's own transient is about 0.3 s.
pub const MAX_HORIZON_S: f64 = 30.0;

/// The frequencies a response can be measured at (Hz): from [`MIN_FREQ_HZ`], where the
/// first horizon (the transient and three periods) is 30 s of simulation, to
/// [`MAX_FREQ_HZ`], below the 2.6 kHz hydraulic mode (MODEL.md), where the transient alone
/// is 300 periods of 64 samples.
pub const MIN_FREQ_HZ: f64 = 0.1;

/// See [`MIN_FREQ_HZ`].
pub const MAX_FREQ_HZ: f64 = 1000.0;

fn check_freq(field: &'static str, f: f64) -> Result<(), CommandError> {
    if f.is_finite() && (MIN_FREQ_HZ..=MAX_FREQ_HZ).contains(&f) {
        Ok(())
    } else {
        Err(CommandError::OutOfRange {
            field,
            value: f,
            allowed: format!(
                "{MIN_FREQ_HZ} to {MAX_FREQ_HZ} Hz (below, a measurement's horizon grows \
                 past {MAX_HORIZON_S} s; above, it nears the 2.6 kHz hydraulic mode)"
            ),
        })
    }
}

/// One frequency's measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// f (Hz).
    pub freq_hz: f64,
    /// 20 log₁₀(R/A).
    pub gain_db: f64,
    /// θ (°), unwrapped along the grid by [`response`] (a single measurement: in (−180, 180]).
    pub phase_deg: f64,
    /// Distortion (%).
    pub distortion_pct: f64,
    /// Periods discarded before the measured one.
    pub discarded: usize,
    /// ∂G_dB/∂α_j for [`ParamId::ALL`] (per SI unit of α_j), empty without sensitivities.
    pub d_gain_db: Vec<f64>,
    /// ∂θ/∂α_j (°), likewise.
    pub d_phase_deg: Vec<f64>,
}

/// The actuator whose response is measured: α, the auxiliary values and the settings.
#[derive(Debug, Clone)]
pub struct Plant {
    alpha: [f64; N_PARAMS],
    aux: [f64; N_AUX],
    settings: Settings,
}

impl Plant {
    /// A validated parameter set under `settings`; the sine must stay inside the stroke.
    pub fn new(params: &Params, settings: Settings) -> Result<Self, Error> {
        params.validate()?;
        if !(settings.amplitude_deg.is_finite() && settings.amplitude_deg > 0.0) {
            return Err(CommandError::OutOfRange {
                field: "amplitude_deg",
                value: settings.amplitude_deg,
                allowed: "(0, ∞)° (the sine's amplitude; its phase is measured against \
                          u(t), so a negative one would read as the sine inverted)"
                    .into(),
            }
            .into());
        }
        if settings.samples_per_period < 8 || settings.samples_per_period > 4096 {
            return Err(CommandError::OutOfRange {
                field: "samples_per_period",
                value: settings.samples_per_period as f64,
                allowed: "8..=4096".into(),
            }
            .into());
        }
        if !(settings.tolerance > 0.0 && settings.tolerance < 0.1) {
            return Err(CommandError::OutOfRange {
                field: "tolerance",
                value: settings.tolerance,
                allowed: "(0, 0.1)".into(),
            }
            .into());
        }
        if !(settings.transient_s.is_finite() && settings.transient_s >= 0.0) {
            return Err(CommandError::OutOfRange {
                field: "transient_s",
                value: settings.transient_s,
                allowed: "[0, ∞) s".into(),
            }
            .into());
        }
        let plant = Self {
            alpha: params.alpha_si(),
            aux: params.aux_si(),
            settings,
        };
        plant.condition(1.0, 4)?.validate_for(params)?;
        Ok(plant)
    }

    /// The same plant with α replaced (no validation: for perturbed copies).
    pub fn with_alpha(&self, alpha: [f64; N_PARAMS]) -> Self {
        Self {
            alpha,
            ..self.clone()
        }
    }

    /// α (SI).
    pub fn alpha(&self) -> &[f64; N_PARAMS] {
        &self.alpha
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The condition of `periods` periods of the sine at `freq_hz`.
    fn condition(&self, freq_hz: f64, periods: usize) -> Result<Condition, Error> {
        let s = &self.settings;
        let n = s.samples_per_period as f64;
        let sine = Command::sine(s.amplitude_deg, freq_hz, s.offset_deg);
        Ok(Condition::new(s.offset_deg, s.load_nm)?
            .with_grid(periods as f64 / freq_hz, 1.0 / (n * freq_hz))?
            .with_command(sine)?)
    }

    /// The model at the sine's offset (its command the step to the offset).
    pub fn offset_model(&self) -> Result<Model, Error> {
        let s = &self.settings;
        let c = Condition::new(s.offset_deg, s.load_nm)?;
        Ok(Model::from_alpha(self.alpha, self.aux, &c, s.law))
    }

    /// The linearization at the operating point.
    pub fn linearization(&self) -> Result<Linearization, Error> {
        Linearization::new(&self.offset_model()?, self.settings.solve.solve.rtol)
    }

    /// Measures the response at `freq_hz`: with `discard` given, period `discard` is
    /// measured (its horizon `discard + 2` periods, as the search would have it); otherwise
    /// the first settled one. With `sensitivities`, the derivatives of gain and phase.
    pub fn measure(
        &self,
        freq_hz: f64,
        discard: Option<usize>,
        sensitivities: bool,
    ) -> Result<Measured, Error> {
        let s = &self.settings;
        let n = s.samples_per_period;
        let (mut periods, most) = self.first_horizon(freq_hz, discard)?;
        loop {
            let condition = self.condition(freq_hz, periods)?;
            let model = Model::from_alpha(self.alpha, self.aux, &condition, s.law);
            let t = self.sample_times(freq_hz, periods);
            let (phi, lambda) = if sensitivities {
                let r = first_order(&model, &ParamId::ALL, &t, &s.solve)?;
                let phi: Vec<f64> = r.x.iter().map(|x| x[0]).collect();
                let lambda: Vec<Vec<f64>> = r
                    .lambda
                    .iter()
                    .map(|l| l.iter().map(|x| x[0]).collect())
                    .collect();
                (phi, lambda)
            } else {
                let r = solve(
                    &model,
                    &model.initial_state(),
                    &t,
                    s.solve.method,
                    &s.solve.solve,
                )?;
                (r.component(0), Vec::new())
            };
            let measured = measure_samples(
                freq_hz,
                s.amplitude_deg,
                &phi[..periods * n],
                &lambda,
                n,
                discard,
                s.tolerance,
            );
            let Some(measured) = measured else {
                if periods >= most {
                    return Err(CommandError::OutOfRange {
                        field: "freq_hz",
                        value: freq_hz,
                        allowed: format!(
                            "a frequency whose response settles within {most} periods \
                             ({MAX_PERIODS} at most, {MAX_HORIZON_S} s at most) to {:e}",
                            s.tolerance
                        ),
                    }
                    .into());
                }
                periods = (2 * periods).min(most);
                continue;
            };
            return Ok(measured);
        }
    }
}

impl Plant {
    /// The first horizon of a measurement at `freq_hz` (periods: `discard + 2` with the
    /// period given, else the transient and three) and the most it may grow to (the
    /// horizon is bounded in periods and in time, so the search ends at every f); refused
    /// where even the first does not fit.
    fn first_horizon(&self, freq_hz: f64, discard: Option<usize>) -> Result<(usize, usize), Error> {
        check_freq("freq_hz", freq_hz)?;
        let most = MAX_PERIODS.min((MAX_HORIZON_S * freq_hz).floor() as usize);
        let periods = match discard {
            Some(d) => d + 2,
            None => (self.settings.transient_s * freq_hz).ceil() as usize + 3,
        };
        if periods > most.max(4) {
            return Err(CommandError::OutOfRange {
                field: "freq_hz",
                value: freq_hz,
                allowed: format!(
                    "a frequency whose first horizon ({periods} periods) fits in \
                     {MAX_HORIZON_S} s and {MAX_PERIODS} periods"
                ),
            }
            .into());
        }
        Ok((periods, most))
    }

    /// The sampling times of `periods` periods at `freq_hz`, N a period from t = 0.
    fn sample_times(&self, freq_hz: f64, periods: usize) -> Vec<f64> {
        let n = self.settings.samples_per_period;
        (0..=periods * n)
            .map(|k| k as f64 / (n as f64 * freq_hz))
            .collect()
    }

    /// [`Plant::measure`] at period `discard`, without sensitivities, of this plant with
    /// each of `alphas` in turn: one solve of them all on one step sequence
    /// ([`crate::sampling`]'s batches, in lanes; each solved alone where the batch fails),
    /// so a result depends on its batch, and the same batches give bitwise the same
    /// results. Refused as a whole where the frequency or the period is (as
    /// [`Plant::measure`] refuses them); each's own failure to solve is its own.
    pub fn measure_batch(
        &self,
        alphas: &[[f64; N_PARAMS]],
        freq_hz: f64,
        discard: usize,
    ) -> Result<Vec<Result<Measured, Error>>, Error> {
        let s = &self.settings;
        let n = s.samples_per_period;
        let (periods, _) = self.first_horizon(freq_hz, Some(discard))?;
        let condition = self.condition(freq_hz, periods)?;
        let models: Vec<Model> = alphas
            .iter()
            .map(|&alpha| Model::from_alpha(alpha, self.aux, &condition, s.law))
            .collect();
        let t = self.sample_times(freq_hz, periods);
        let refs: Vec<&Model> = models.iter().collect();
        let solver = (s.solve.method, &s.solve.solve);
        let solved = crate::sampling::solve_batch(&refs, &t, solver, Batching::Lanes, false);
        let measured = solved.into_iter().map(|sol| {
            let phi = sol?.outputs.component(0);
            // period `discard` of the `discard + 2` solved: always inside
            let window = &phi[..periods * n];
            measure_samples(
                freq_hz,
                s.amplitude_deg,
                window,
                &[],
                n,
                Some(discard),
                s.tolerance,
            )
            .ok_or_else(|| {
                Error::from(CommandError::OutOfRange {
                    field: "discard",
                    value: discard as f64,
                    allowed: format!("a period inside the {periods} solved"),
                })
            })
        });
        Ok(measured.collect())
    }
}

impl Meter for Plant {
    fn measure(
        &self,
        freq_hz: f64,
        discard: Option<usize>,
        sensitivities: bool,
    ) -> Result<Measured, Error> {
        Plant::measure(self, freq_hz, discard, sensitivities)
    }

    fn alpha(&self) -> &[f64] {
        &self.alpha
    }
}

/// What [`bandwidth`] measures with: anything that measures a sine response at a
/// frequency (the HHRA [`Plant`], or a test system with a known transfer function).
pub trait Meter: Sync {
    /// The response at `freq_hz`, at period `discard` if given (else the first settled
    /// one), with the derivatives with respect to [`Meter::alpha`] if `sensitivities`.
    fn measure(
        &self,
        freq_hz: f64,
        discard: Option<usize>,
        sensitivities: bool,
    ) -> Result<Measured, Error>;

    /// The parameters the derivatives are taken with respect to (for relative values).
    fn alpha(&self) -> &[f64];
}

/// Gain, phase and distortion of a response `phi` sampled at `n` points a period from
/// t = 0 under a sine of `amplitude_deg`, at period `discard` or the first settled one
/// (`None` if none has), with the derivatives from the sensitivities `lambda` (each
/// sampled like `phi`; empty for none).
pub fn measure_samples(
    freq_hz: f64,
    amplitude_deg: f64,
    phi: &[f64],
    lambda: &[Vec<f64>],
    n: usize,
    discard: Option<usize>,
    tolerance: f64,
) -> Option<Measured> {
    let basis = fourier::basis(n);
    let p = match discard {
        Some(d) => d,
        None => fourier::settled_period(phi, &basis, tolerance)?,
    };
    let window = p * n..(p + 1) * n;
    if window.end > phi.len() {
        return None;
    }
    let f = fourier::fundamental(&phi[window.clone()], &basis);
    let c = f.phasor;
    let amplitude = amplitude_deg.to_radians().abs();
    let r2 = c.norm_sqr();
    let db = 20.0 / std::f64::consts::LN_10;
    let (mut d_gain_db, mut d_phase_deg) = (Vec::new(), Vec::new());
    for l in lambda {
        let dc = fourier::phasor(&l[window.clone()], &basis);
        let w = c.conj() * dc / r2;
        d_gain_db.push(db * w.re);
        d_phase_deg.push(w.im.to_degrees());
    }
    Some(Measured {
        freq_hz,
        gain_db: db * (c.norm() / amplitude).ln(),
        phase_deg: c.arg().to_degrees(),
        distortion_pct: 100.0 * f.distortion,
        discarded: p,
        d_gain_db,
        d_phase_deg,
    })
}

/// Parses `LO:HI:N` (N frequencies spaced logarithmically from LO to HI) or a list
/// `F1,F2,…`: positive, finite, strictly increasing.
pub fn parse_freqs(spec: &str) -> Result<Vec<f64>, CommandError> {
    let bad = |reason: String| CommandError::Spec {
        spec: spec.to_string(),
        reason,
    };
    let number = |s: &str| {
        s.trim()
            .parse::<f64>()
            .map_err(|_| bad(format!("`{}` is not a number", s.trim())))
    };
    let freqs: Vec<f64> = if let [lo, hi, n] = spec.split(':').collect::<Vec<_>>()[..] {
        let (lo, hi) = (number(lo)?, number(hi)?);
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad(format!("`{}` is not a count of frequencies", n.trim())))?;
        if !(2..=1000).contains(&n) {
            return Err(CommandError::OutOfRange {
                field: "freqs",
                value: n as f64,
                allowed: "2..=1000 frequencies".into(),
            });
        }
        (0..n)
            .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64))
            .collect()
    } else {
        spec.split(',').map(number).collect::<Result<_, _>>()?
    };
    for (k, &f) in freqs.iter().enumerate() {
        check_freq("freqs", f)?;
        if k > 0 && f <= freqs[k - 1] {
            return Err(bad(format!(
                "{f} Hz does not follow {} Hz: frequencies must increase",
                freqs[k - 1]
            )));
        }
    }
    Ok(freqs)
}

/// The phase nearest `reference` among θ + 360°·k.
fn unwrap_near(phase_deg: f64, reference: f64) -> f64 {
    phase_deg + 360.0 * ((reference - phase_deg) / 360.0).round()
}

/// The response at every frequency (in parallel; each measurement is independent, so the
/// result does not depend on the number of threads), phases unwrapped from the lowest.
pub fn response(
    meter: &impl Meter,
    freqs: &[f64],
    sensitivities: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Measured>, Error> {
    let points: Vec<Measured> = freqs
        .par_iter()
        .map(|&f| {
            let m = meter.measure(f, None, sensitivities);
            progress();
            m
        })
        .collect::<Result<_, _>>()?;
    Ok(unwrapped(points))
}

/// The grid of `points` measured again by `meter` at the same periods, without
/// sensitivities: for re-simulations of a perturbed plant that must read the same windows.
pub fn remeasure(meter: &impl Meter, points: &[Measured]) -> Result<Vec<Measured>, Error> {
    let again: Vec<Measured> = points
        .par_iter()
        .map(|p| meter.measure(p.freq_hz, Some(p.discarded), false))
        .collect::<Result<_, _>>()?;
    Ok(unwrapped(again))
}

/// [`remeasure`] of this plant with each of `alphas` ([`Plant::measure_batch`], one
/// batch a grid point): each's grid, or the first failure of its measurements.
pub fn remeasure_batch(
    plant: &Plant,
    alphas: &[[f64; N_PARAMS]],
    points: &[Measured],
) -> Result<Vec<Result<Vec<Measured>, Error>>, Error> {
    let mut each: Vec<Result<Vec<Measured>, Error>> = alphas
        .iter()
        .map(|_| Ok(Vec::with_capacity(points.len())))
        .collect();
    for p in points {
        let measured = plant.measure_batch(alphas, p.freq_hz, p.discarded)?;
        for (grid, m) in each.iter_mut().zip(measured) {
            if let Ok(g) = grid {
                match m {
                    Ok(m) => g.push(m),
                    Err(e) => *grid = Err(e),
                }
            }
        }
    }
    Ok(each.into_iter().map(|g| g.map(unwrapped)).collect())
}

/// Phases unwrapped along the grid from the lowest frequency (near 0°).
fn unwrapped(mut points: Vec<Measured>) -> Vec<Measured> {
    unwrap_along(points.iter_mut().map(|p| &mut p.phase_deg));
    points
}

/// Unwraps `phases` (°) in order, from near 0°: each becomes the θ + 360°·k nearest the
/// one before.
fn unwrap_along<'a>(phases: impl IntoIterator<Item = &'a mut f64>) {
    let mut previous = 0.0;
    for p in phases {
        *p = unwrap_near(*p, previous);
        previous = *p;
    }
}

/// The linearized response at every frequency: (G_dB, θ°), phases unwrapped from 0.
pub fn linear_response(linear: &Linearization, freqs: &[f64]) -> Vec<(f64, f64)> {
    let mut response: Vec<(f64, f64)> = freqs
        .iter()
        .map(|&f| {
            let g = linear.transfer(f);
            (20.0 * g.norm().log10(), g.arg().to_degrees())
        })
        .collect();
    unwrap_along(response.iter_mut().map(|(_, phase)| phase));
    response
}

/// The root in ln f of g(f) = `target` between `lo` and `hi` (each a frequency with its
/// g, on opposite sides), by the Illinois method to |Δ ln f| < 1e-10.
pub fn crossing<E>(
    mut g: impl FnMut(f64) -> Result<f64, E>,
    lo: (f64, f64),
    hi: (f64, f64),
    target: f64,
) -> Result<f64, E> {
    let (mut a, mut fa) = (lo.0.ln(), lo.1 - target);
    let (mut b, mut fb) = (hi.0.ln(), hi.1 - target);
    let mut side = 0;
    for _ in 0..100 {
        if (b - a).abs() < 1e-10 {
            break;
        }
        let x = (a * fb - b * fa) / (fb - fa);
        let fx = g(x.exp())? - target;
        if fx == 0.0 {
            return Ok(x.exp());
        }
        if (fx > 0.0) == (fb > 0.0) {
            (b, fb) = (x, fx);
            if side == 1 {
                fa /= 2.0;
            }
            side = 1;
        } else {
            (a, fa) = (x, fx);
            if side == -1 {
                fb /= 2.0;
            }
            side = -1;
        }
    }
    Ok(((a * fb - b * fa) / (fb - fa)).exp())
}

/// A bandwidth metric: its value and relative sensitivities α_j ∂m/∂α_j (NaN where none).
#[derive(Debug, Clone, PartialEq)]
pub struct Metric {
    /// `bandwidth_hz`, `f_3db_hz`, `phase_90_hz`, `peak_gain_db` or `peak_freq_hz`.
    pub name: &'static str,
    /// The value (NaN if the grid holds no crossing).
    pub value: f64,
    /// α_j ∂m/∂α_j for [`ParamId::ALL`].
    pub relative: Vec<f64>,
}

/// The names of the metrics, in [`bandwidth`]'s order.
pub const METRICS: [&str; 5] = [
    "bandwidth_hz",
    "f_3db_hz",
    "phase_90_hz",
    "peak_gain_db",
    "peak_freq_hz",
];

/// Relative step of the frequency differences.
const FREQ_STEP: f64 = 1e-4;

/// The bandwidth, −3 dB and −90° frequencies and the peak, with their sensitivities, from
/// a measured grid (`points` of [`response`]).
pub fn bandwidth(plant: &impl Meter, points: &[Measured]) -> Result<Vec<Metric>, Error> {
    metrics_of(plant, points, true)
}

/// The metrics' values only (their `relative` NaN): for Monte Carlo samples and
/// re-simulations.
pub fn bandwidth_values(plant: &impl Meter, points: &[Measured]) -> Result<Vec<Metric>, Error> {
    metrics_of(plant, points, false)
}

fn metrics_of(
    plant: &impl Meter,
    points: &[Measured],
    sensitivities: bool,
) -> Result<Vec<Metric>, Error> {
    let alpha = plant.alpha();
    let nan = || vec![f64::NAN; alpha.len()];
    let relative_of =
        |dm: &[f64]| -> Vec<f64> { dm.iter().zip(alpha.iter()).map(|(d, a)| d * a).collect() };
    // a crossing of `read(point) = target` downwards, refined, with its sensitivities
    let crossing_metric = |name: &'static str,
                           read: &(dyn Fn(&Measured) -> f64 + Sync),
                           d_read: &(dyn Fn(&Measured) -> &[f64] + Sync),
                           target: f64|
     -> Result<Metric, Error> {
        let Some(i) = points
            .windows(2)
            .position(|w| read(&w[0]) > target && read(&w[1]) <= target)
        else {
            return Ok(Metric {
                name,
                value: f64::NAN,
                relative: nan(),
            });
        };
        let (lo, hi) = (&points[i], &points[i + 1]);
        let discard = lo.discarded.max(hi.discarded);
        // a phase unwrapped near the bracket's (gains are unchanged by it)
        let near = lo.phase_deg;
        let unwrapped = |mut m: Measured| {
            m.phase_deg = unwrap_near(m.phase_deg, near);
            m
        };
        let at = |f: f64| -> Result<f64, Error> {
            Ok(read(&unwrapped(plant.measure(f, Some(discard), false)?)))
        };
        let fc = crossing(
            at,
            (lo.freq_hz, at(lo.freq_hz)?),
            (hi.freq_hz, at(hi.freq_hz)?),
            target,
        )?;
        if !sensitivities {
            return Ok(Metric {
                name,
                value: fc,
                relative: nan(),
            });
        }
        let slope = (at(fc * (1.0 + FREQ_STEP))? - at(fc * (1.0 - FREQ_STEP))?) / (2.0 * FREQ_STEP);
        let m = plant.measure(fc, Some(discard), true)?;
        // ∂f_c/∂α = −f_c (∂g/∂α)/(∂g/∂ln f)
        let df: Vec<f64> = d_read(&m).iter().map(|d| -fc * d / slope).collect();
        Ok(Metric {
            name,
            value: fc,
            relative: relative_of(&df),
        })
    };
    let f3 = crossing_metric("f_3db_hz", &|m| m.gain_db, &|m| &m.d_gain_db, -3.0)?;
    let f90 = crossing_metric("phase_90_hz", &|m| m.phase_deg, &|m| &m.d_phase_deg, -90.0)?;
    let lower = if f3.value.is_nan() || f90.value < f3.value {
        &f90
    } else {
        &f3
    };
    let band = Metric {
        name: "bandwidth_hz",
        ..lower.clone()
    };
    let (peak_gain, peak_freq) = peak(plant, points, sensitivities, &relative_of)?;
    Ok(vec![band, f3, f90, peak_gain, peak_freq])
}

/// The peak gain and its frequency (module docs).
fn peak(
    plant: &impl Meter,
    points: &[Measured],
    sensitivities: bool,
    relative_of: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Result<(Metric, Metric), Error> {
    let nan = || vec![f64::NAN; plant.alpha().len()];
    let i = (0..points.len())
        .max_by(|&a, &b| points[a].gain_db.total_cmp(&points[b].gain_db))
        .unwrap_or(0);
    let p = &points[i];
    if i == 0 || i + 1 == points.len() {
        if !sensitivities {
            return Ok((
                Metric {
                    name: "peak_gain_db",
                    value: p.gain_db,
                    relative: nan(),
                },
                Metric {
                    name: "peak_freq_hz",
                    value: p.freq_hz,
                    relative: nan(),
                },
            ));
        }
        let d_gain = if p.d_gain_db.is_empty() {
            plant.measure(p.freq_hz, Some(p.discarded), true)?.d_gain_db
        } else {
            p.d_gain_db.clone()
        };
        return Ok((
            Metric {
                name: "peak_gain_db",
                value: p.gain_db,
                relative: relative_of(&d_gain),
            },
            Metric {
                name: "peak_freq_hz",
                value: p.freq_hz,
                relative: vec![f64::NAN; plant.alpha().len()],
            },
        ));
    }
    let discard = points[i - 1..=i + 1]
        .iter()
        .map(|m| m.discarded)
        .max()
        .unwrap_or(0);
    let g = |x: f64| -> Result<f64, Error> {
        Ok(plant.measure(x.exp(), Some(discard), false)?.gain_db)
    };
    // golden section on ln f
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (points[i - 1].freq_hz.ln(), points[i + 1].freq_hz.ln());
    let (mut x1, mut x2) = (b - r * (b - a), a + r * (b - a));
    let (mut g1, mut g2) = (g(x1)?, g(x2)?);
    while b - a > 1e-6 {
        if g1 > g2 {
            b = x2;
            (x2, g2) = (x1, g1);
            x1 = b - r * (b - a);
            g1 = g(x1)?;
        } else {
            a = x1;
            (x1, g1) = (x2, g2);
            x2 = a + r * (b - a);
            g2 = g(x2)?;
        }
    }
    let x = 0.5 * (a + b);
    let fp = x.exp();
    if !sensitivities {
        return Ok((
            Metric {
                name: "peak_gain_db",
                value: plant.measure(fp, Some(discard), false)?.gain_db,
                relative: nan(),
            },
            Metric {
                name: "peak_freq_hz",
                value: fp,
                relative: nan(),
            },
        ));
    }
    let at = plant.measure(fp, Some(discard), true)?;
    // ∂f_p/∂α = −f_p (∂²G/∂ln f∂α)/(∂²G/∂ln f²), with steps of 1e-3 in ln f
    let h = 1e-3;
    let (plus, minus) = (
        plant.measure((x + h).exp(), Some(discard), true)?,
        plant.measure((x - h).exp(), Some(discard), true)?,
    );
    let curvature = (plus.gain_db - 2.0 * at.gain_db + minus.gain_db) / (h * h);
    let df: Vec<f64> = plus
        .d_gain_db
        .iter()
        .zip(&minus.d_gain_db)
        .map(|(p, m)| -fp * (p - m) / (2.0 * h) / curvature)
        .collect();
    Ok((
        Metric {
            name: "peak_gain_db",
            value: at.gain_db,
            relative: relative_of(&at.d_gain_db),
        },
        Metric {
            name: "peak_freq_hz",
            value: fp,
            relative: relative_of(&df),
        },
    ))
}

/// First-order tolerance band of the measured grid: σ of G_dB and of θ (°) at each point,
/// σ² = Σ_j (∂g/∂α_j σ_j)², for the σ of each parameter in SI units (`sigma_si`, indexed
/// by [`ParamId::index`]; 0 for held ones), plus a calibrated block's ‖Lᵀ D g_B‖²
/// ([`crate::calibrated`]; `block` read against [`ParamId::ALL`]). The points must carry
/// sensitivities.
pub fn first_order_band(
    points: &[Measured],
    sigma_si: &[f64; N_PARAMS],
    block: Option<&crate::calibrated::Block>,
) -> Vec<(f64, f64)> {
    let rss = |d: &[f64]| {
        let mut parts = variance_parts(d.iter().copied(), sigma_si.iter().copied());
        if let Some(b) = block {
            parts.extend(b.gradient(|j| d[j]).iter().map(|v| v * v));
        }
        sigma_of(&parts)
    };
    points
        .iter()
        .map(|p| (rss(&p.d_gain_db), rss(&p.d_phase_deg)))
        .collect()
}

impl Metric {
    /// The first-order σ of the metric and each parameter's signed effect ∂m/∂α_j σ_j,
    /// for `sigma_si` as in [`first_order_band`] and α the metric's parameters.
    pub fn first_order(&self, alpha: &[f64], sigma_si: &[f64]) -> (f64, Vec<f64>) {
        let effects: Vec<f64> = self
            .relative
            .iter()
            .zip(alpha)
            .zip(sigma_si)
            .map(|((r, a), s)| if *s == 0.0 { 0.0 } else { r / a * s })
            .collect();
        let sigma = sigma_of(&variance_parts(effects.iter().copied(), [1.0; N_PARAMS]));
        (sigma, effects)
    }
}

/// A whole frequency study: the measured grid, its linearization and the metrics.
#[derive(Debug, Clone)]
pub struct FrequencyResponse {
    /// The measured points.
    pub points: Vec<Measured>,
    /// The linearized (G_dB, θ°) at the same frequencies.
    pub linear: Vec<(f64, f64)>,
    /// The operating point and linearization.
    pub linearization: Linearization,
    /// [`bandwidth`]'s metrics.
    pub metrics: Vec<Metric>,
}

/// Measures `freqs` with sensitivities, linearizes, and computes the metrics.
pub fn frequency_response(
    plant: &Plant,
    freqs: &[f64],
    progress: &(dyn Fn() + Sync),
) -> Result<FrequencyResponse, Error> {
    let points = response(plant, freqs, true, progress)?;
    let linearization = plant.linearization()?;
    let linear = linear_response(&linearization, freqs);
    let metrics = bandwidth(plant, &points)?;
    Ok(FrequencyResponse {
        points,
        linear,
        linearization,
        metrics,
    })
}
