//! The symbolic engine of derive-riccati.
//!
//! It reads an arm's M, C, G in the arm language ([`parse`]), validates them
//! ([`model`]), builds the controller's equations on a hash-consed expression
//! DAG ([`expr`], [`system`]) and emits unrolled Rust ([`codegen`],
//! [`module`]). The proc macro `derive_riccati::arm!` and `cargo xtask
//! generate` are thin wrappers over [`expand`] and [`generate_from_file`].
//!
//! ```
//! let src = r#"
//!     derive_riccati::arm! {
//!         name: point_mass,
//!         joints: [q1],
//!         params: { m: 2.0 },
//!         mass: [[m]],
//!         gravity: [0],
//!         q_weight: [1, 1],
//!         r_weight: [0.5],
//!     }
//! "#;
//! let modules = riccati_core::generate_from_file(src).unwrap();
//! assert_eq!(modules[0].name, "point_mass");
//! assert!(modules[0].to_file_text("example.rs").contains("pub fn riccati_rhs"));
//! ```

// Index loops over small matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod codegen;
pub mod error;
pub mod expr;
pub mod model;
pub mod module;
pub mod parse;
pub mod rational;
pub mod system;

use proc_macro2::{Span, TokenStream};

pub use error::{Error, Errors};
pub use model::{build_model, Model};
pub use module::Module;

/// Parses, validates and generates one `arm!` block's body.
pub fn generate_block(body: TokenStream, span: Span) -> Result<Module, Errors> {
    let def = parse::parse_arm(body, span)?;
    let mut model = build_model(&def)?;
    Ok(module::generate(&mut model))
}

/// Parses and validates one `arm!` block's body into its symbolic model.
pub fn model_from_block(body: TokenStream, span: Span) -> Result<Model, Errors> {
    let def = parse::parse_arm(body, span)?;
    build_model(&def)
}

/// The proc macro's whole job: `arm! { ... }` body in, `pub mod name { ... }`
/// or spanned compile errors out.
pub fn expand(body: TokenStream) -> TokenStream {
    match generate_block(body, Span::call_site()) {
        Ok(m) => m.to_macro_tokens(),
        Err(e) => e.to_compile_errors(),
    }
}

/// The bodies of all `arm! { ... }` invocations in a Rust source file (at the
/// top level or in inline modules), with the span of each macro path.
pub fn find_arm_blocks(text: &str) -> Result<Vec<(TokenStream, Span)>, Errors> {
    let file = syn::parse_file(text).map_err(|e| {
        let mut out = Errors::default();
        for err in e {
            out.push(Error::new(err.span(), err.to_string()));
        }
        out
    })?;
    let mut blocks = Vec::new();
    collect_blocks(&file.items, &mut blocks);
    if blocks.is_empty() {
        return Err(Errors::one(Error::new(
            Span::call_site(),
            "no `arm! { ... }` block in this file",
        )));
    }
    Ok(blocks)
}

fn collect_blocks(items: &[syn::Item], out: &mut Vec<(TokenStream, Span)>) {
    for item in items {
        match item {
            syn::Item::Macro(m) if m.mac.path.segments.last().is_some_and(|s| s.ident == "arm") => {
                let span = m.mac.path.segments.last().map_or_else(Span::call_site, |s| s.ident.span());
                out.push((m.mac.tokens.clone(), span));
            }
            syn::Item::Mod(m) => {
                if let Some((_, inner)) = &m.content {
                    collect_blocks(inner, out);
                }
            }
            _ => {}
        }
    }
}

/// Parses every model of a source file; all errors of all blocks are reported.
pub fn models_from_file(text: &str) -> Result<Vec<Model>, Errors> {
    let mut errs = Errors::default();
    let mut models = Vec::new();
    for (body, span) in find_arm_blocks(text)? {
        match model_from_block(body, span) {
            Ok(m) => models.push(m),
            Err(e) => errs.extend(e),
        }
    }
    errs.check()?;
    Ok(models)
}

/// Generates every model of a source file; all errors of all blocks are
/// reported, and nothing is returned unless every block is valid.
pub fn generate_from_file(text: &str) -> Result<Vec<Module>, Errors> {
    let mut models = models_from_file(text)?;
    let mut names: Vec<String> = Vec::new();
    for m in &models {
        if names.contains(&m.name) {
            return Err(Errors::one(Error::new(
                Span::call_site(),
                format!("two arms are named `{}` in this file", m.name),
            )));
        }
        names.push(m.name.clone());
    }
    Ok(models.iter_mut().map(module::generate).collect())
}
