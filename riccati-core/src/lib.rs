//! The symbolic engine of derive-riccati.
//!
//! A pipeline of passes over a hash-consed expression DAG ([`expr`]):
//! [`source`] finds the `arm!` blocks of a file, [`syntax`] parses one,
//! [`resolve`] lowers its expressions, [`model`] validates it as written,
//! [`opt`] puts M, C, G in their cheapest form, [`system`] builds the
//! controller's equations and [`emit`] writes unrolled Rust. The proc macro `derive_riccati::arm!` and `cargo xtask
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

// The engine: the expression DAG and its exact arithmetic.
pub mod angles;
pub mod expand;
pub mod expr;
pub mod rational;
pub mod rng;
pub mod spatial;

// The passes, in pipeline order.
pub mod emit;
pub mod model;
pub mod opt;
pub mod resolve;
pub mod source;
pub mod syntax;
pub mod system;

// Shared by the passes and their callers.
pub mod error;
pub mod export;
pub mod progress;

use proc_macro2::{Span, TokenStream};

pub use emit::Module;
pub use error::{Error, Errors};
pub use model::{build_model, Model};
pub use opt::Dynamics;
pub use source::find_arm_blocks;

/// Parses, validates and generates one `arm!` block's body.
pub fn generate_block(body: TokenStream, span: Span) -> Result<Module, Errors> {
    let mut model = model_from_block(body, span)?;
    generate_model(&mut model)
}

/// The passes after validation, in order: [`opt`], [`system`] (every
/// equation), [`emit`] (rendering only); refusing the
/// result when exact arithmetic faulted while building the controller's
/// equations (a division by an exact zero would otherwise have been carried
/// on as 1).
pub fn generate_model(model: &mut Model) -> Result<Module, Errors> {
    let sys = equations(model)?;
    Ok(emit::generate(model, &sys))
}

/// The C99 rendering of a model (`NAME.h`, `NAME.c`; see [`emit::c`]),
/// after the same passes as [`generate_model`]; `source` names the arm file
/// in the files' first lines.
pub fn generate_c(model: &mut Model, source: &str) -> Result<(String, String), Errors> {
    if model.scalar == model::Scalar::F32 {
        return Err(Errors::one(Error::new(
            model.span,
            format!(
                "`{}`: the C rendering computes in `double` only; `scalar: f32` is for the Rust module",
                model.name
            ),
        )));
    }
    let sys = equations(model)?;
    emit::c::render(model, &sys, source).map_err(|m| Errors::one(Error::new(model.span, m)))
}

/// [`opt`] then [`system`]: every equation of the controller, refused when
/// exact arithmetic faulted while building them (only these passes build
/// equations; emission reads them).
fn equations(model: &mut Model) -> Result<system::System, Errors> {
    let dynamics = opt::optimize(model)?;
    progress::stage(
        &model.name,
        "the controller's equations (A, B, ẋ, Ṡ, u and their Jacobians)",
    );
    let sys = system::System::build(model, &dynamics);
    // at the written expression the faulting operand came from, when known
    let at = model.ctx.fault_span();
    match model.ctx.take_fault() {
        Some(f) => Err(Errors::one(Error::new(
            at.unwrap_or(model.span),
            format!(
                "`{}`: building the controller's equations met an exact fault{}: {f}",
                model.name,
                if at.is_some() {
                    " while deriving from this expression"
                } else {
                    ""
                }
            ),
        ))),
        // an exact constant is a fraction of two i64, so between 1e-19
        // and 1e19 in magnitude: f32 carries every one
        None => match sys.not_finite(model) {
            Some(e) => Err(Errors::one(e)),
            None => Ok(sys),
        },
    }
}

/// Parses and validates one `arm!` block's body into its model, as written.
pub fn model_from_block(body: TokenStream, span: Span) -> Result<Model, Errors> {
    let def = syntax::parse_arm(body, span)?;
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

/// Every model of a source file, as written, with its optimised dynamics.
pub fn dynamics_from_file(text: &str) -> Result<Vec<(Model, Dynamics)>, Errors> {
    let mut out = Vec::new();
    for mut m in models_from_file(text)? {
        let d = opt::optimize(&mut m)?;
        out.push((m, d));
    }
    Ok(out)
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
    generate_from_file_with(text, Overrides::default())
}

/// What the command line sets for every block of a file, over the blocks'
/// own fields.
#[derive(Clone, Copy, Debug, Default)]
pub struct Overrides {
    /// The `math:` field (`cargo xtask generate --math libm|std`).
    pub libm: Option<bool>,
    /// The `scalar:` field (`--scalar f32|f64`).
    pub scalar: Option<model::Scalar>,
}

/// [`generate_from_file`], with `over` overriding every block's `math:`
/// and `scalar:` fields where it gives them.
pub fn generate_from_file_with(text: &str, over: Overrides) -> Result<Vec<Module>, Errors> {
    let mut models = models_from_file(text)?;
    for m in &mut models {
        if let Some(l) = over.libm {
            m.libm = l;
        }
        if let Some(s) = over.scalar {
            m.scalar = s;
            m.check_scalar()?;
        }
    }
    let mut names: Vec<String> = Vec::new();
    for m in &models {
        if names.contains(&m.name) {
            return Err(Errors::one(Error::new(
                m.span,
                format!("two arms are named `{}` in this file", m.name),
            )));
        }
        names.push(m.name.clone());
    }
    let mut out = Vec::new();
    let mut errs = Errors::default();
    for m in &mut models {
        match generate_model(m) {
            Ok(g) => out.push(g),
            Err(e) => errs.extend(e),
        }
    }
    errs.check()?;
    Ok(out)
}
