//! Workspace-level helpers shared by the integration tests, benchmarks and examples:
//! locating and reading the reference corpora in `../shared/cases/`.

pub mod clarabel_ref;
pub mod corpus;
pub mod random_grasp;
