//! No code. This package only depends on crates that several workspace packages share, with
//! the union of the features any README command turns on (`Cargo.toml` says which command
//! turns on which). fopd, the `fop` command and the usage examples depend on it, so that
//! `cargo run -p fopd`, `cargo run -p fop-cli`, `cargo run -p fop-examples --example …` and
//! `cargo test --workspace` resolve those crates with the same features and reuse one
//! build of them and of fop, fop-models and fop-log (the "workspace hack" pattern; cargo's
//! `resolver.feature-unification = "workspace"` would do the same, but is not stable).
