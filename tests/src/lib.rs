//! End-to-end tests of hexad live in `tests/`: they launch the real stage executables
//! (built by `cargo build --release`) through the supervisor and check what a user sees.
