//! Bad input never panics: the parameter-file parser and the condition checks fed 10⁵
//! random inputs (random bytes; random TOML with the real keys and extreme values: 0, −0,
//! subnormals, ±∞, NaN, ±1e308, very long strings, wrong types; random condition fields),
//! and the review-file parser 4000 random files of real and near-miss sections, keys and
//! values.
//! Every input is either accepted as a valid, finite set or refused with an error that
//! names the key (or, for TOML that does not parse, the line).

use hhra::condition::Condition;
use hhra::error::{ConditionError, ParamError};
use hhra::params::{AuxId, ParamId, Params};
use proptest::prelude::*;

fn keys() -> Vec<&'static str> {
    ParamId::ALL
        .iter()
        .map(|p| p.info().key)
        .chain(AuxId::ALL.iter().map(|a| a.info().key))
        .collect()
}

/// A TOML value an engineer (or a fuzzer) might write.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("0.0".to_string()),
        Just("5e-324".to_string()),
        Just("-5e-324".to_string()),
        Just("2.2250738585072014e-308".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("nan".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1.7976931348623157e308".to_string()),
        Just("true".to_string()),
        Just("[1, 2]".to_string()),
        Just("{ a = 1 }".to_string()),
        Just("1979-05-27".to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        any::<i64>().prop_map(|v| v.to_string()),
        (-400.0..400.0f64).prop_map(|v| v.to_string()),
        "[a-zA-Z0-9 ]{0,40}".prop_map(|s| format!("\"{s}\"")),
        (1usize..5_000).prop_map(|n| format!("\"{}\"", "x".repeat(n))),
    ]
}

/// A file of up to eight lines, mostly real keys, some unknown or odd ones.
fn toml_file() -> impl Strategy<Value = String> {
    let key = prop_oneof![
        8 => proptest::sample::select(keys()).prop_map(str::to_string),
        1 => "[a-z_]{1,12}",
        1 => (1usize..5000).prop_map(|n| "k".repeat(n)),
    ];
    proptest::collection::vec((key, value()), 0..8).prop_map(|lines| {
        lines
            .into_iter()
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect()
    })
}

/// A refusal names a key that the text holds (or a line, for TOML that does not parse).
fn check_refusal(text: &str, e: &ParamError) -> Result<(), TestCaseError> {
    let shown = e.to_string();
    match e {
        ParamError::Syntax { .. } => {
            prop_assert!(shown.contains("invalid TOML"), "{shown}");
        }
        _ => {
            let key = e.key().expect("every non-syntax refusal names its key");
            prop_assert!(shown.contains(&format!("`{key}`")), "{shown}");
            // the key is in the file, or (a cross-field rule: μ_i against Ψ_i, φ20 against
            // φ2max, p_s against p_0) the message names the key of the file that broke it
            let written = |k: &str| text.lines().any(|l| l.trim_start().starts_with(k));
            prop_assert!(
                written(key) || keys().iter().any(|k| written(k) && shown.contains(k)),
                "refusal of {text:?} names no key of the file: {shown}"
            );
            prop_assert!(e.line().is_some(), "refusal without a line: {shown}");
        }
    }
    Ok(())
}

/// An accepted set is valid and finite.
fn check_accepted(p: &Params) -> Result<(), TestCaseError> {
    prop_assert!(p.validate().is_ok());
    prop_assert!(
        p.alpha_si()
            .iter()
            .chain(p.aux_si().iter())
            .all(|v| v.is_finite())
    );
    Ok(())
}

fn condition_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.0),
        Just(5e-324),
        Just(-5e-324),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::NAN),
        Just(1e308),
        Just(-1e308),
        Just(1e-300),
        any::<f64>(),
        -400.0..400.0f64,
        1e-9..10.0f64,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 30_000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        match Params::from_toml_str(&text) {
            Ok(p) => check_accepted(&p)?,
            Err(e) => check_refusal(&text, &e)?,
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 50_000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_toml_with_extreme_values_is_accepted_or_refused_by_key(text in toml_file()) {
        match Params::from_toml_str(&text) {
            Ok(p) => check_accepted(&p)?,
            Err(e) => check_refusal(&text, &e)?,
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20_000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_conditions_are_accepted_or_refused_by_field(
        amplitude in condition_value(),
        load in condition_value(),
        horizon in condition_value(),
        dt in condition_value(),
        number in 0usize..12,
    ) {
        let names = ["amplitude_deg", "load_nm", "horizon_s", "output_dt_s"];
        let refused = |e: &ConditionError| -> Result<(), TestCaseError> {
            match e {
                ConditionError::OutOfRange { field, .. } => {
                    prop_assert!(names.contains(field), "{e}");
                    prop_assert!(e.to_string().contains(&format!("`{field}`")), "{e}");
                }
                ConditionError::UnknownCondition(n) => prop_assert!(!(1..=9).contains(n)),
                // a step condition has no other command to refuse
                ConditionError::Command(_) => prop_assert!(false, "{e}"),
            }
            Ok(())
        };
        let built = Condition::new(amplitude, load).and_then(|c| c.with_grid(horizon, dt));
        match built {
            Ok(c) => {
                // the grid it would allocate is bounded, and the condition checks against the
                // actuator without panicking
                prop_assert!(c.horizon_s / c.output_dt_s <= Condition::MAX_OUTPUT_POINTS);
                if let Err(e) = c.validate_for(&Params::paper()) {
                    refused(&e)?;
                }
            }
            Err(e) => refused(&e)?,
        }
        match Condition::table2(number).and_then(|c| c.with_grid(horizon, dt)) {
            Ok(c) => prop_assert!(c.horizon_s / c.output_dt_s <= Condition::MAX_OUTPUT_POINTS),
            Err(e) => refused(&e)?,
        }
    }
}

mod review_files {
    use hhra::ReviewFile;
    use hhra::params::{ParamId, Params};
    use hhra::review::Metric;
    use proptest::prelude::*;

    /// A line of a review file: a section header or a key with a value, from the real
    /// names, near misses and extreme values.
    fn line() -> impl Strategy<Value = String> {
        let section = prop_oneof![
            Just("[tolerances]".to_string()),
            Just("[requirements]".to_string()),
            Just("[monte-carlo]".to_string()),
            Just("[requirements.condition-9]".to_string()),
            Just("[requirements.condition-0]".to_string()),
            Just("[requirements.condition-x]".to_string()),
            Just("[tolerance]".to_string()),
            Just("[global]".to_string()),
            Just("[frequency]".to_string()),
        ];
        let key = prop_oneof![
            proptest::sample::select(
                ParamId::ALL
                    .iter()
                    .map(|p| p.info().key.to_string())
                    .collect::<Vec<_>>()
            ),
            proptest::sample::select(
                Metric::ALL
                    .iter()
                    .map(|m| m.key().to_string())
                    .collect::<Vec<_>>()
            ),
            Just("samples".to_string()),
            Just("seed".to_string()),
            Just("rtol".to_string()),
            Just("target_yield".to_string()),
            Just("horizon_s".to_string()),
            proptest::sample::select(vec![
                "dgsm-samples",
                "resamples",
                "groups",
                "amplitude_deg",
                "offset_deg",
                "load_nm",
                "freqs",
                "bandwidth_hz",
                "phase_90_hz",
                "peak_gain_db",
            ])
            .prop_map(str::to_string),
            "[a-z_]{1,8}",
        ];
        let number = prop_oneof![
            any::<f64>().prop_map(|v| format!("{v:e}")),
            any::<i64>().prop_map(|v| v.to_string()),
            Just("nan".to_string()),
            Just("-inf".to_string()),
            Just("1e308".to_string()),
        ];
        let value = prop_oneof![
            number.clone(),
            number.clone().prop_map(|v| format!("\"{v}%\"")),
            "\"[0-9.%a-z-]{0,6}\"",
            number
                .clone()
                .prop_map(|v| format!("{{ tol = \"{v}%\", dist = \"normal\", sigmas = {v} }}")),
            number
                .clone()
                .prop_map(|v| format!("{{ min = {v}, max = 1 }}")),
            number.prop_map(|v| format!("{{ max = {v} }}")),
            Just("{ tol = \"5%\", dist = \"cauchy\" }".to_string()),
            Just("true".to_string()),
            Just("[1, 2]".to_string()),
            Just("[[\"K_d\", \"K_axv\"]]".to_string()),
            Just("[[\"K_d\"], [\"nope\", \"K_p\"]]".to_string()),
            proptest::sample::select(vec![
                "\"0.5:200:40\"",
                "\"0:10:5\"",
                "\"5,2\"",
                "\"1,1e9\"",
                "\"1:2:100000\"",
                "\"0.01:1:3\"",
                "\"1,nan\"",
                "\"a:b:c\"",
            ])
            .prop_map(str::to_string),
        ];
        prop_oneof![
            section,
            (key, value).prop_map(|(k, v)| format!("{k} = {v}")),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// Every random review file is accepted with finite, physical bands or refused
        /// with a message, never a panic.
        #[test]
        fn random_review_files_never_panic(lines in proptest::collection::vec(line(), 0..12)) {
            let text = lines.join("\n");
            let params = Params::paper();
            match ReviewFile::from_toml_str(&text, &params) {
                Ok(r) => {
                    for (i, t) in r.spread.tolerances.0.iter().enumerate() {
                        if let Some(t) = t {
                            prop_assert!(t.half_width.is_finite() && t.half_width >= 0.0);
                            prop_assert!(t.sigma().is_finite(), "{} {t:?}", ParamId::ALL[i].info().key);
                        }
                    }
                    prop_assert!(r.spread.monte_carlo.samples >= 2);
                    let y = r.spread.monte_carlo.target_yield;
                    prop_assert!(y > 0.0 && y < 1.0, "target_yield {y}");
                    prop_assert!(r.spread.horizon_s.is_finite() && r.spread.horizon_s > 0.0);
                    prop_assert!(r.spread.monte_carlo.samples <= hhra::sampling::Spread::max_samples(r.spread.horizon_s));
                    prop_assert!(r.global.samples.is_power_of_two() && r.global.samples >= 2);
                    for g in &r.global.groups {
                        prop_assert!(g.len() >= 2);
                        prop_assert!(g.iter().all(|p| r.spread.tolerances[p.index()].is_some()));
                    }
                    if let Some(f) = &r.frequency {
                        prop_assert!(f.samples >= 2 && !f.freqs.is_empty());
                        prop_assert!(f.freqs.iter().all(|v| v.is_finite() && *v > 0.0));
                        prop_assert!(f.freqs.windows(2).all(|w| w[0] < w[1]));
                        prop_assert!(f.amplitude_deg.is_finite() && f.offset_deg.is_finite());
                        // a sine the plant then refuses by name, or measures: never a hang
                        let settings = hhra::frequency::review::settings_of(
                            f,
                            hhra::model::OrificeLaw::SignedRoot,
                        );
                        if let Err(e) = hhra::frequency::Plant::new(&params, settings) {
                            prop_assert!(!e.to_string().is_empty());
                        }
                    }
                }
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
        }
    }
}
