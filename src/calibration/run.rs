//! A whole calibration, as `hhra calibrate` and the report's calibration section run it:
//! the (multistart) fit, the profiles when asked, the identifiability analysis over all 23
//! parameters at the optimum, the residuals' whiteness and the validation experiments'
//! predictions; [`Calibration::write`] writes every file of the output directory.

use std::io::Write;
use std::path::Path;

use crate::calibration::csv::{
    write_fit, write_identifiability, write_profiles, write_validation, write_whiteness,
};
use crate::calibration::diagnostics::{Whiteness, fit_whiteness};
use crate::calibration::fit::{FitOptions, Multistart, SAME_MINIMUM, fit_multistart};
use crate::calibration::identifiability::Identifiability;
use crate::calibration::profile::{Profile, ProfileOptions, profiles};
use crate::calibration::validation::{Validation, validate};
use crate::calibration::{CalibrationFile, Fit};
use crate::error::Error;
use crate::io::with_file;
use crate::params::Params;

/// What a calibration runs.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Starts of the multistart (1: the file's start only).
    pub starts: usize,
    /// Seed of the starts' Latin hypercube.
    pub seed: u64,
    /// Whether to compute the profile likelihoods (and with which settings).
    pub profiles: Option<ProfileOptions>,
    /// The fit's settings.
    pub fit: FitOptions,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            starts: 1,
            seed: 1,
            profiles: None,
            fit: FitOptions::default(),
        }
    }
}

/// A finished calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Every start's outcome and the best fit.
    pub multistart: Multistart,
    /// The profiles (empty unless asked for).
    pub profiles: Vec<Profile>,
    /// What the data can tell apart at the optimum, over all 23 parameters.
    pub identifiability: Identifiability,
    /// The residuals' whiteness, per experiment and column.
    pub whiteness: Vec<Whiteness>,
    /// The validation experiments, predicted.
    pub validations: Vec<Validation>,
}

/// Header of `starts.csv`: each start's χ² where it converged (and whether it reached the
/// best), else why not.
pub const STARTS_HEADER: &str = "start,chi2,reached_best,error";

impl Calibration {
    /// Calibrates `file`'s parameters from `params` (see the module docs).
    pub fn run(
        params: &Params,
        file: &CalibrationFile,
        options: &RunOptions,
    ) -> Result<Self, Error> {
        let multistart = fit_multistart(params, file, &options.fit, options.starts, options.seed)?;
        let best = &multistart.best;
        let profiles = match &options.profiles {
            Some(p) => profiles(file, best, p)?,
            None => Vec::new(),
        };
        let identifiability = Identifiability::of_fit(best, &file.experiments, &options.fit)?;
        let whiteness = fit_whiteness(best);
        let validations = validate(best, &file.validation, &options.fit)?;
        Ok(Self {
            multistart,
            profiles,
            identifiability,
            whiteness,
            validations,
        })
    }

    /// The fit of least χ².
    pub fn fit(&self) -> &Fit {
        &self.multistart.best
    }

    /// Writes every file of the calibration into `dir` (the list in
    /// [`crate::calibration::csv`], and `starts.csv`).
    pub fn write(&self, dir: &Path) -> Result<(), Error> {
        let f = self.fit();
        if !self.profiles.is_empty() {
            write_profiles(dir, f, &self.profiles)?;
        }
        write_fit(dir, f, &self.profiles)?;
        with_file(&dir.join("starts.csv"), |w| {
            writeln!(w, "{STARTS_HEADER}")?;
            for (i, o) in self.multistart.outcomes.iter().enumerate() {
                match o {
                    Ok(c) => writeln!(w, "{i},{c:e},{},", c - f.chi2 < SAME_MINIMUM)?,
                    Err(e) => writeln!(w, "{i},,false,\"{}\"", e.replace('"', "'"))?,
                }
            }
            Ok(())
        })?;
        write_identifiability(dir, &self.identifiability, &f.params)?;
        write_whiteness(dir, &self.whiteness)?;
        if !self.validations.is_empty() {
            write_validation(dir, &self.validations)?;
        }
        Ok(())
    }
}
