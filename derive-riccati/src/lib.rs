//! `derive_riccati::arm! { ... }`: expands an arm definition, at compile
//! time, to exactly the module that `cargo xtask generate` writes for the
//! same text. All logic lives in `riccati-core`; this crate only adapts
//! token types.

use proc_macro::TokenStream;

/// Generates `pub mod <name> { ... }` with the arm's unrolled Riccati
/// right-hand side, control law, dynamics and model matrices. See the
/// workspace README for the arm language.
#[proc_macro]
pub fn arm(input: TokenStream) -> TokenStream {
    riccati_core::expand(input.into()).into()
}
