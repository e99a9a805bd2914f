//! Workspace-level helpers shared by the integration tests, benchmarks and examples:
//! locating and reading the reference corpora in `tests/data/`.

#![warn(missing_docs)]

pub mod check;
pub mod clarabel_ref;
pub mod corpus;
pub mod finite_diff;
pub mod random_grasp;
pub mod stress;

/// The value after command-line flag `name` (`--fops 100`), or `default` when the flag is
/// absent or its value does not parse; for the measurement examples.
pub fn arg<T: std::str::FromStr>(name: &str, default: T) -> T {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The README's Rust example, compiled and run by `cargo test` as a doctest (the other code
/// blocks of the README are shell commands and are not run).
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
