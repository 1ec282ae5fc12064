//! Operating conditions: Table 2's nine step-and-load cases, and users' own, with the
//! paper's step or another [`Command`].

pub use crate::command::Command;
use crate::error::ConditionError;
use crate::params::{ParamId, Params};

/// A response to simulate: the command u(t) (the paper's step unless set), constant load
/// T_l, horizon and output grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// Table 2's number (1..=9), or `None` for a user condition.
    pub number: Option<usize>,
    /// Step amplitude u in degrees (the model uses radians); for a sine, chirp or profile
    /// command the angle it settles about ([`Command::reference_deg`]).
    pub amplitude_deg: f64,
    /// The command u(t): [`Command::Step`] (to `amplitude_deg`) by default.
    pub command: Command,
    /// External load torque T_l in N·m (with a load profile, its value at t = 0).
    pub load_nm: f64,
    /// A load torque T_l(t) (N·m) following a `t_s,t_l_nm` profile, if any.
    pub load_profile: Option<std::sync::Arc<crate::command::Profile>>,
    /// Horizon T in s (default 0.3, the paper's).
    pub horizon_s: f64,
    /// Output interval in s (default 1e-3, the paper's 1 kHz encoder rate).
    pub output_dt_s: f64,
}

/// `items` grouped by the load torque of their condition (ascending), each group by
/// increasing amplitude: the panels and files per load of the figures.
pub fn by_load<T>(items: &[T], condition: impl Fn(&T) -> &Condition) -> Vec<(f64, Vec<&T>)> {
    let mut loads: Vec<f64> = items.iter().map(|i| condition(i).load_nm).collect();
    loads.sort_by(f64::total_cmp);
    loads.dedup();
    loads
        .into_iter()
        .map(|load| {
            let mut at: Vec<&T> = items
                .iter()
                .filter(|i| condition(i).load_nm == load)
                .collect();
            at.sort_by(|a, b| {
                condition(a)
                    .amplitude_deg
                    .total_cmp(&condition(b).amplitude_deg)
            });
            (load, at)
        })
        .collect()
}

/// Table 2: (amplitude in degrees, load in N·m) for conditions 1..=9.
pub const TABLE2: [(f64, f64); 9] = [
    (45.0, 0.0),
    (90.0, 0.0),
    (135.0, 0.0),
    (45.0, 100.0),
    (90.0, 100.0),
    (135.0, 100.0),
    (45.0, 200.0),
    (90.0, 200.0),
    (135.0, 200.0),
];

impl Condition {
    /// Default horizon (s).
    pub const HORIZON: f64 = 0.3;
    /// Default output interval (s).
    pub const OUTPUT_DT: f64 = 1e-3;
    /// Most points of an output grid: 10⁷ (0.5 GB of states; a sensitivity solve keeps
    /// 23 × 6 numbers more per point). A finer grid is refused, not allocated.
    pub const MAX_OUTPUT_POINTS: f64 = 1e7;

    /// Table 2's condition `n` (1..=9).
    pub fn table2(n: usize) -> Result<Self, ConditionError> {
        let &(amplitude_deg, load_nm) = n
            .checked_sub(1)
            .and_then(|i| TABLE2.get(i))
            .ok_or(ConditionError::UnknownCondition(n))?;
        Ok(Self {
            number: Some(n),
            amplitude_deg,
            load_nm,
            command: Command::Step,
            load_profile: None,
            horizon_s: Self::HORIZON,
            output_dt_s: Self::OUTPUT_DT,
        })
    }

    /// All nine conditions of Table 2.
    pub fn all() -> Vec<Self> {
        (1..=9)
            .map(|n| Self::table2(n).expect("1..=9 exist"))
            .collect()
    }

    /// A user condition with the default horizon and output interval.
    pub fn new(amplitude_deg: f64, load_nm: f64) -> Result<Self, ConditionError> {
        let c = Self {
            number: None,
            amplitude_deg,
            load_nm,
            command: Command::Step,
            load_profile: None,
            horizon_s: Self::HORIZON,
            output_dt_s: Self::OUTPUT_DT,
        };
        c.validate()?;
        Ok(c)
    }

    /// Same condition with another horizon and output interval.
    pub fn with_grid(mut self, horizon_s: f64, output_dt_s: f64) -> Result<Self, ConditionError> {
        self.horizon_s = horizon_s;
        self.output_dt_s = output_dt_s;
        self.validate()?;
        Ok(self)
    }

    /// Same condition under another command. A sine, chirp or profile sets
    /// `amplitude_deg` to the angle it settles about; step and ramp keep it as their
    /// target.
    pub fn with_command(mut self, command: Command) -> Result<Self, ConditionError> {
        // the command's own fields first: a NaN offset is the command's error, not the
        // amplitude it would become
        command.validate()?;
        self.amplitude_deg = command.reference_deg(self.amplitude_deg);
        self.command = command;
        self.validate()?;
        Ok(self)
    }

    /// Same condition with the load torque following `profile` (N·m over s); `load_nm`
    /// becomes its value at t = 0.
    pub fn with_load_profile(
        mut self,
        profile: std::sync::Arc<crate::command::Profile>,
    ) -> Result<Self, ConditionError> {
        self.load_nm = profile.at(0.0);
        self.load_profile = Some(profile);
        self.validate()?;
        Ok(self)
    }

    /// T_l(t) − T_l(0) (N·m): 0 without a load profile.
    #[inline]
    pub fn load_change(&self, t: f64) -> f64 {
        self.load_profile
            .as_ref()
            .map_or(0.0, |p| p.at(t) - self.load_nm)
    }

    /// The inputs of eq. (19) at t: the command and the load's change.
    #[inline]
    pub fn inputs(&self, t: f64) -> crate::command::Inputs {
        crate::command::Inputs {
            u: self.command_rad(t),
            load_change: self.load_change(t),
        }
    }

    /// The inputs, if they are the same at every time: a step (applied at t = 0) at a
    /// constant load. A solve of many right-hand sides can then read them once.
    pub fn constant_inputs(&self) -> Option<crate::command::Inputs> {
        self.is_step_at_constant_load().then(|| self.inputs(0.0))
    }

    /// The step command u in radians (for another command, the angle it settles about).
    pub fn amplitude_rad(&self) -> f64 {
        self.amplitude_deg.to_radians()
    }

    /// The command u(t) in radians.
    #[inline]
    pub fn command_rad(&self, t: f64) -> f64 {
        self.command.at(t, self.amplitude_rad())
    }

    /// The name of the condition in file names and CSV columns: Table 2's number, or
    /// `"user"`.
    pub fn id(&self) -> String {
        self.number.map_or("user".to_string(), |n| n.to_string())
    }

    /// Whether the inputs are Table 2's kind: the step at a constant load (the step
    /// metrics of [`crate::metrics`] are read against them).
    pub fn is_step_at_constant_load(&self) -> bool {
        self.command.is_step() && self.load_profile.is_none()
    }

    /// A short label, e.g. `"condition 9 (135°, 200 N·m)"`, with the command named when
    /// it is not the step.
    pub fn label(&self) -> String {
        if let Some(p) = &self.load_profile {
            let what = self.command.describe(self.amplitude_deg);
            return format!(
                "{what}, load profile of {} rows from {} N·m",
                p.times().len(),
                self.load_nm
            );
        }
        if !self.command.is_step() {
            let what = self.command.describe(self.amplitude_deg);
            return match self.number {
                Some(n) => format!("condition {n}'s load ({what}, {} N·m)", self.load_nm),
                None => format!("{what}, {} N·m", self.load_nm),
            };
        }
        match self.number {
            Some(n) => format!(
                "condition {n} ({}°, {} N·m)",
                self.amplitude_deg, self.load_nm
            ),
            None => format!("{}°, {} N·m", self.amplitude_deg, self.load_nm),
        }
    }

    /// The output grid t = 0, dt, 2dt, …, T (T included even if not a multiple of dt).
    pub fn output_times(&self) -> Vec<f64> {
        let n = (self.horizon_s / self.output_dt_s - 1e-9).ceil() as usize;
        let mut t: Vec<f64> = (0..n).map(|k| k as f64 * self.output_dt_s).collect();
        t.push(self.horizon_s);
        t
    }

    /// Checks the fields on their own.
    pub fn validate(&self) -> Result<(), ConditionError> {
        let checks: [(&'static str, f64, bool, &str); 4] = [
            (
                "amplitude_deg",
                self.amplitude_deg,
                self.amplitude_deg.is_finite(),
                "a finite angle in degrees",
            ),
            (
                "load_nm",
                self.load_nm,
                self.load_nm.is_finite(),
                "a finite torque in N·m",
            ),
            (
                "horizon_s",
                self.horizon_s,
                self.horizon_s.is_finite() && self.horizon_s > 0.0,
                "(0, ∞) s",
            ),
            (
                "output_dt_s",
                self.output_dt_s,
                self.output_dt_s.is_finite()
                    && self.output_dt_s > 0.0
                    && self.output_dt_s <= self.horizon_s,
                "(0, horizon_s] s",
            ),
        ];
        for (field, value, ok, allowed) in checks {
            if !ok {
                return Err(ConditionError::OutOfRange {
                    field,
                    value,
                    allowed: allowed.to_string(),
                });
            }
        }
        self.command.validate()?;
        // the output grid must resolve the command: at least 2 samples a period (Nyquist)
        let f = self.command.max_frequency_hz();
        if f * self.output_dt_s >= 0.5 {
            return Err(ConditionError::OutOfRange {
                field: "output_dt_s",
                value: self.output_dt_s,
                allowed: format!(
                    "(0, {:e}) s: the grid cannot resolve the command's {f} Hz (below 2 samples a period)",
                    0.5 / f
                ),
            });
        }
        if self.horizon_s / self.output_dt_s > Self::MAX_OUTPUT_POINTS {
            return Err(ConditionError::OutOfRange {
                field: "output_dt_s",
                value: self.output_dt_s,
                allowed: format!(
                    "[horizon_s / 1e7, horizon_s] = [{:e}, {}] s: at most 10⁷ output points",
                    self.horizon_s / Self::MAX_OUTPUT_POINTS,
                    self.horizon_s
                ),
            });
        }
        Ok(())
    }

    /// Checks the condition against an actuator: the commanded angle must lie inside the
    /// stroke, −φ20 < u < φ2max − φ20, at every time.
    pub fn validate_for(&self, params: &Params) -> Result<(), ConditionError> {
        self.validate()?;
        let phi20 = params.get(ParamId::Phi20);
        let max = params.get(ParamId::Phi2Max);
        if !self.command.is_step() {
            let (lo, hi) = self.command.range_deg(self.amplitude_deg);
            let value = if lo <= -phi20 { lo } else { hi };
            if !(lo > -phi20 && hi < max - phi20) {
                return Err(ConditionError::OutOfRange {
                    field: "command",
                    value,
                    allowed: format!(
                        "(-phi20, phi2_max - phi20) = ({}, {}) deg at every time, the actuator's stroke ({})",
                        -phi20,
                        max - phi20,
                        self.command.describe(self.amplitude_deg)
                    ),
                });
            }
        }
        if !(self.amplitude_deg > -phi20 && self.amplitude_deg < max - phi20) {
            return Err(ConditionError::OutOfRange {
                field: "amplitude_deg",
                value: self.amplitude_deg,
                allowed: format!(
                    "(-phi20, phi2_max - phi20) = ({}, {}) deg, the actuator's stroke",
                    -phi20,
                    max - phi20
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A solve may read the inputs once only where they never change: a step at a
    /// constant load, at every time, and not a ramp or a load profile.
    #[test]
    fn inputs_are_constant_only_for_a_step_at_a_constant_load() {
        let step = Condition::table2(9).unwrap();
        let once = step.constant_inputs().expect("a step at a constant load");
        for t in [0.0, 1e-9, 0.05, 0.3, 7.0] {
            assert_eq!(once, step.inputs(t), "t = {t}");
        }
        let ramp = step
            .clone()
            .with_command(crate::command::Command::Ramp { rate_deg_s: 100.0 })
            .unwrap();
        assert_eq!(ramp.constant_inputs(), None);
        let profile = crate::command::Profile::new(vec![0.0, 0.1], vec![200.0, 100.0]).unwrap();
        let loaded = step
            .with_load_profile(std::sync::Arc::new(profile))
            .unwrap();
        assert_eq!(loaded.constant_inputs(), None);
    }

    #[test]
    fn grid_includes_horizon() {
        let c = Condition::table2(1).unwrap();
        let t = c.output_times();
        assert_eq!(t.len(), 301);
        assert_eq!(*t.last().unwrap(), 0.3);
        assert!((t[150] - 0.15).abs() < 1e-15);
    }

    #[test]
    fn output_grid_is_bounded() {
        let c = Condition::table2(1).unwrap();
        let e = c.clone().with_grid(0.3, 1e-300).unwrap_err();
        assert!(
            matches!(
                e,
                ConditionError::OutOfRange {
                    field: "output_dt_s",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("at most 10⁷ output points"), "{e}");
        assert!(e.to_string().contains("`output_dt_s` = 1e-300 is"), "{e}");
        // the bound itself is allowed
        assert_eq!(
            c.clone().with_grid(1.0, 1e-7).unwrap().output_times().len(),
            10_000_001
        );
        assert!(c.with_grid(1.0, 0.99e-7).is_err());
    }

    #[test]
    fn unknown_condition() {
        assert_eq!(
            Condition::table2(10),
            Err(ConditionError::UnknownCondition(10))
        );
        assert!(Condition::table2(0).is_err());
    }
}
