//! No code: see this crate's Cargo.toml. It exists so that `cargo build --workspace` and
//! `cargo test --workspace` resolve the same features for every normal dependency, and the
//! second reuses what the first compiled.
