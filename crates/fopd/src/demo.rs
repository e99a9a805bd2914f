//! Placeholder, filled in later.
