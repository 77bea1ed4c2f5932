//! Arm definitions in the arm language, one file per arm, each compiled here
//! through the `derive_riccati::arm!` macro (the macro route) and read as
//! text by `cargo xtask generate` (the file route) into `generated/`.
//!
//! This crate does no I/O; its modules are the macro expansions, so tests can
//! check that both routes produce the same functions.

include!("cylindrical.rs");
include!("planar2.rs");
include!("scara.rs");
include!("puma560.rs");
include!("ur5.rs");
include!("panda.rs");
include!("z1.rs");
include!("tilted2.rs");
