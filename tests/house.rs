//! The house's rule, read off the source: the step review, the global analysis and the
//! frequency review each take the [`hhra::sampling::Spread`] and their own section of the
//! review file, and none of the three imports another (`src/review_file.rs` composes them).
//! Nor do the modules below them (tolerances, sampling, statistics, verdicts, metrics)
//! import any of the three.

use std::path::{Path, PathBuf};

fn sources(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .unwrap()
        .flat_map(|e| sources(&e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .collect();
    files.sort();
    files
}

/// The lines of the module at `path` (a file or a folder) that name `crate::<other>` in
/// code, comments and doc links left out.
fn uses_of(path: &str, other: &str) -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let needle = format!("crate::{other}");
    sources(&root.join(path))
        .into_iter()
        .flat_map(|file| {
            let text = std::fs::read_to_string(&file).unwrap();
            text.lines()
                .enumerate()
                .filter(|(_, l)| !l.trim_start().starts_with("//"))
                .filter(|(_, l)| {
                    let code = l.split("//").next().unwrap_or("");
                    code.match_indices(&needle).any(|(i, _)| {
                        // `crate::review` must not match `crate::review_file`
                        !code[i + needle.len()..]
                            .starts_with(|c: char| c.is_alphanumeric() || c == '_')
                    })
                })
                .map(|(i, l)| format!("{}:{}: {}", file.display(), i + 1, l.trim()))
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn review_global_and_frequency_do_not_import_one_another() {
    let three = ["review", "global", "frequency"];
    let mut found = Vec::new();
    for a in three {
        for b in three.iter().filter(|b| **b != a) {
            found.extend(uses_of(a, b));
        }
    }
    assert!(
        found.is_empty(),
        "imports across the three:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_modules_below_do_not_import_the_three_or_the_file() {
    let below = [
        "tolerance.rs",
        "sampling.rs",
        "shard.rs",
        "stats.rs",
        "verdict.rs",
        "metrics",
        "section.rs",
        "format.rs",
        "condition.rs",
        "model",
        "command.rs",
    ];
    let mut found = Vec::new();
    for a in below {
        for b in ["review", "global", "frequency", "review_file"] {
            found.extend(uses_of(a, b));
        }
    }
    assert!(found.is_empty(), "imports upwards:\n{}", found.join("\n"));
}

/// The check itself finds an import where there is one (it would pass vacuously if it read
/// no files or matched nothing).
#[test]
fn the_check_sees_the_imports_that_exist() {
    assert!(!uses_of("review_file.rs", "global").is_empty());
    assert!(!uses_of("review_file.rs", "review").is_empty());
    assert!(
        uses_of("review_file.rs", "review")
            .iter()
            .all(|l| !l.contains("crate::review_file"))
    );
}
