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
pub mod export;
pub mod expr;
pub mod kinematics;
pub mod model;
pub mod module;
pub mod parse;
pub mod progress;
pub mod rational;
pub mod rng;
pub mod simplify;
pub mod system;

use proc_macro2::{Span, TokenStream};

pub use error::{Error, Errors};
pub use model::{build_model, Model};
pub use module::Module;

/// Parses, validates and generates one `arm!` block's body.
pub fn generate_block(body: TokenStream, span: Span) -> Result<Module, Errors> {
    let def = parse::parse_arm(body, span)?;
    let mut model = build_model(&def)?;
    generate_checked(&mut model)
}

/// [`module::generate`], refusing the result when exact arithmetic faulted
/// while building the controller's equations (a division by an exact zero
/// would otherwise have been carried on as 1).
fn generate_checked(model: &mut Model) -> Result<Module, Errors> {
    let module = module::generate(model);
    match model.ctx.take_fault() {
        Some(f) => Err(Errors::one(Error::new(
            model.span,
            format!(
                "`{}`: building the controller's equations met an exact fault: {f}",
                model.name
            ),
        ))),
        None => Ok(module),
    }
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
    if let Some(e) = delimiter_error(text) {
        return Err(Errors::one(e));
    }
    // (delimiters are balanced here: the scan above found no error)
    let file = syn::parse_file(text).map_err(|e| {
        let mut out = Errors::default();
        for err in e {
            let (start, end) = (err.span().start(), err.span().end());
            let site = Span::call_site().start();
            if start == end && start.line == site.line && start.column == site.column {
                // syn reports the end of the input without a location: point
                // after the last character, where the input stops
                let line = text.lines().count().max(1);
                let col = text.lines().last().map_or(0, |l| l.chars().count()) + 1;
                out.push(Error::at(line, col, err.to_string()));
            } else {
                out.push(Error::new(err.span(), err.to_string()));
            }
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

/// Space-like characters that are not Rust whitespace (no-break, en, em,
/// zero-width spaces, …).
fn is_unicode_space(c: char) -> bool {
    matches!(
        c,
        '\u{a0}' | '\u{1680}' | '\u{2000}'
            ..='\u{200d}' | '\u{202f}' | '\u{205f}' | '\u{3000}' | '\u{feff}'
    )
}

/// Deepest nesting of `( [ {` in a model file: the token trees of a deeper
/// file would overflow the stack while they are parsed and dropped.
pub const MAX_DELIMITER_NESTING: usize = 256;

/// The first unbalanced delimiter of a source text, located like rustc does
/// (at the unclosed opener), skipping comments, strings and char literals.
fn delimiter_error(text: &str) -> Option<Error> {
    let chars: Vec<char> = text.chars().collect();
    let (mut line, mut col) = (1usize, 1usize);
    let mut stack: Vec<(char, usize, usize)> = Vec::new();
    let mut i = 0;
    let advance = |c: char, line: &mut usize, col: &mut usize| {
        if c == '\n' {
            *line += 1;
            *col = 1;
        } else {
            *col += 1;
        }
    };
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                advance(chars[i], &mut line, &mut col);
                i += 1;
            }
            continue;
        }
        if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    if depth == 0 {
                        advance('*', &mut line, &mut col);
                        advance('/', &mut line, &mut col);
                        i += 2;
                        break;
                    }
                }
                advance(chars[i], &mut line, &mut col);
                i += 1;
            }
            continue;
        }
        if c == '"' {
            advance(c, &mut line, &mut col);
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' {
                    advance(chars[i], &mut line, &mut col);
                    i += 1;
                }
                if i < chars.len() {
                    advance(chars[i], &mut line, &mut col);
                    i += 1;
                }
            }
            advance('"', &mut line, &mut col);
            i += 1;
            continue;
        }
        if c == '\'' && (chars.get(i + 2) == Some(&'\'') || next == Some('\\')) {
            // a char literal: skip to its closing quote
            advance(c, &mut line, &mut col);
            i += 1;
            while i < chars.len() && chars[i] != '\'' {
                if chars[i] == '\\' {
                    advance(chars[i], &mut line, &mut col);
                    i += 1;
                }
                advance(chars[i], &mut line, &mut col);
                i += 1;
            }
            advance('\'', &mut line, &mut col);
            i += 1;
            continue;
        }
        if is_unicode_space(c) && !(c == '\u{feff}' && i == 0) {
            // rustc rejects these outside strings and comments; so must the
            // xtask route, or the two would disagree
            return Some(Error::at(
                line,
                col,
                format!("unknown start of token: {}", c.escape_unicode()),
            ));
        }
        match c {
            '(' | '[' | '{' => {
                stack.push((c, line, col));
                if stack.len() > MAX_DELIMITER_NESTING {
                    return Some(Error::at(
                        line,
                        col,
                        format!("delimiters nested deeper than {MAX_DELIMITER_NESTING} levels"),
                    ));
                }
            }
            ')' | ']' | '}' => {
                let open = match c {
                    ')' => '(',
                    ']' => '[',
                    _ => '{',
                };
                match stack.pop() {
                    Some((o, _, _)) if o == open => {}
                    Some((o, l, cl)) => {
                        return Some(Error::at(
                            l,
                            cl,
                            format!("mismatched closing delimiter: `{c}` at {line}:{col} closes this unclosed `{o}`"),
                        ))
                    }
                    None => return Some(Error::at(line, col, format!("unexpected closing delimiter: `{c}`"))),
                }
            }
            _ => {}
        }
        advance(c, &mut line, &mut col);
        i += 1;
    }
    stack
        .pop()
        .map(|(o, l, c)| Error::at(l, c, format!("this `{o}` is never closed")))
}

fn collect_blocks(items: &[syn::Item], out: &mut Vec<(TokenStream, Span)>) {
    for item in items {
        match item {
            syn::Item::Macro(m) if m.mac.path.segments.last().is_some_and(|s| s.ident == "arm") => {
                let span = m
                    .mac
                    .path
                    .segments
                    .last()
                    .map_or_else(Span::call_site, |s| s.ident.span());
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
    generate_from_file_with(text, None)
}

/// [`generate_from_file`], with `libm` (when given) overriding every block's
/// `math:` field (`cargo xtask generate --math libm|std`).
pub fn generate_from_file_with(text: &str, libm: Option<bool>) -> Result<Vec<Module>, Errors> {
    let mut models = models_from_file(text)?;
    if let Some(l) = libm {
        for m in &mut models {
            m.libm = l;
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
        match generate_checked(m) {
            Ok(g) => out.push(g),
            Err(e) => errs.extend(e),
        }
    }
    errs.check()?;
    Ok(out)
}
