//! Spanned errors shared by the macro (compile errors) and the xtask
//! (`file:line:col: message`).

use proc_macro2::{Span, TokenStream};
use std::fmt;

/// One mistake in an arm definition, located at the offending token.
#[derive(Clone, Debug)]
pub struct Error {
    /// Where the mistake is.
    pub span: Span,
    /// What is wrong, in one sentence.
    pub message: String,
    /// A text location (1-based line and column) for errors found before
    /// tokenising, where there is no span.
    pub location: Option<(usize, usize)>,
    /// The joint (0-based) the error shows at, when it is one joint's (the
    /// pivot of M that fails): tools that read the arm from elsewhere (the
    /// URDF importer) point at that joint's own source.
    pub joint: Option<usize>,
}

impl Error {
    /// A new error at `span`.
    pub fn new(span: Span, message: impl Into<String>) -> Error {
        Error {
            span,
            message: message.into(),
            location: None,
            joint: None,
        }
    }

    /// The same error, marked as showing at joint `k` (0-based).
    pub fn at_joint(mut self, k: usize) -> Error {
        self.joint = Some(k);
        self
    }

    /// A new error at a 1-based text location.
    pub fn at(line: usize, column: usize, message: impl Into<String>) -> Error {
        Error {
            span: Span::call_site(),
            message: message.into(),
            location: Some((line, column)),
            joint: None,
        }
    }

    /// `line:col` (1-based) of the error's start, when spans carry locations
    /// (always outside a proc macro; `proc-macro2`'s `span-locations` feature).
    pub fn line_col(&self) -> (usize, usize) {
        if let Some(loc) = self.location {
            return loc;
        }
        let lc = self.span.start();
        (lc.line, lc.column + 1)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

/// All mistakes found in one pass, in source order of discovery.
#[derive(Clone, Debug, Default)]
pub struct Errors(pub Vec<Error>);

impl Errors {
    /// A list of one error.
    pub fn one(e: Error) -> Errors {
        Errors(vec![e])
    }

    /// Adds an error.
    pub fn push(&mut self, e: Error) {
        self.0.push(e);
    }

    /// Whether no error was found.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Appends all of `other`.
    pub fn extend(&mut self, other: Errors) {
        self.0.extend(other.0);
    }

    /// `Err(self)` unless empty.
    pub fn check(self) -> Result<(), Errors> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(self)
        }
    }

    /// `Ok(value)` when empty, `Err(self)` otherwise.
    pub fn or_ok<T>(self, value: T) -> Result<T, Errors> {
        self.check().map(|()| value)
    }

    /// The errors as `compile_error!` invocations at their spans.
    pub fn to_compile_errors(&self) -> TokenStream {
        let mut it = self.0.iter().map(|e| syn::Error::new(e.span, &e.message));
        let Some(mut first) = it.next() else {
            return TokenStream::new();
        };
        for e in it {
            first.combine(e);
        }
        first.to_compile_error()
    }

    /// The errors as `file:line:col: message` lines.
    pub fn render(&self, file: &str) -> String {
        self.0
            .iter()
            .map(|e| {
                let (l, c) = e.line_col();
                format!("{file}:{l}:{c}: {}", e.message)
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl From<Error> for Errors {
    fn from(e: Error) -> Errors {
        Errors::one(e)
    }
}
