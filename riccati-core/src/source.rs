//! `source`: a Rust source file to the bodies of its `arm! { ... }` blocks.
//!
//! Before `syn` parses the file, a scanner locates what would make the
//! token trees unusable (an unbalanced or over-deep delimiter, a space
//! character rustc rejects) and reports it where rustc does.

use proc_macro2::{Span, TokenStream};

use crate::error::{Error, Errors};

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

/// A cursor over a source text that keeps rustc's line and column.
struct Scanner {
    chars: Vec<char>,
    i: usize,
    line: usize,
    col: usize,
}

impl Scanner {
    fn peek(&self, k: usize) -> Option<char> {
        self.chars.get(self.i + k).copied()
    }

    fn bump(&mut self) {
        if let Some(c) = self.peek(0) {
            if c == '\n' {
                self.line += 1;
                self.col = 1;
            } else {
                self.col += 1;
            }
            self.i += 1;
        }
    }

    /// Skips a raw string (`r"…"`, `r#"…"#`, and the `br`, `cr` forms) at the
    /// cursor, which has no escapes and ends at `"` and as many `#` as it
    /// opened with; whether there was one.
    fn skip_raw_string(&mut self) -> bool {
        let prev = self
            .i
            .checked_sub(1)
            .and_then(|k| self.chars.get(k))
            .copied();
        if prev.is_some_and(|p| p.is_alphanumeric() || p == '_') {
            return false; // inside an identifier, like `bar"`
        }
        let prefix = match (self.peek(0), self.peek(1)) {
            (Some('r'), _) => 1,
            (Some('b' | 'c'), Some('r')) => 2,
            _ => return false,
        };
        let mut hashes = 0;
        while self.peek(prefix + hashes) == Some('#') {
            hashes += 1;
        }
        if self.peek(prefix + hashes) != Some('"') {
            return false;
        }
        for _ in 0..prefix + hashes + 1 {
            self.bump();
        }
        while let Some(c) = self.peek(0) {
            if c == '"' && (1..=hashes).all(|k| self.peek(k) == Some('#')) {
                for _ in 0..hashes + 1 {
                    self.bump();
                }
                return true;
            }
            self.bump();
        }
        true
    }

    /// Skips a comment, string or char literal at the cursor; whether it did.
    fn skip_literal_or_comment(&mut self) -> bool {
        if self.skip_raw_string() {
            return true;
        }
        let (c, next) = (self.peek(0), self.peek(1));
        match (c, next) {
            (Some('/'), Some('/')) => {
                while self.peek(0).is_some_and(|c| c != '\n') {
                    self.bump();
                }
            }
            (Some('/'), Some('*')) => self.skip_block_comment(),
            (Some('"'), _) => self.skip_quoted('"'),
            (Some('\''), _) if self.peek(2) == Some('\'') || next == Some('\\') => {
                self.skip_quoted('\'')
            }
            _ => return false,
        }
        true
    }

    fn skip_block_comment(&mut self) {
        let mut depth = 0;
        while let Some(c) = self.peek(0) {
            if c == '/' && self.peek(1) == Some('*') {
                depth += 1;
            } else if c == '*' && self.peek(1) == Some('/') {
                depth -= 1;
                if depth == 0 {
                    self.bump();
                    self.bump();
                    return;
                }
            }
            self.bump();
        }
    }

    /// A string or char literal: to the closing quote, escapes skipped.
    fn skip_quoted(&mut self, quote: char) {
        self.bump();
        while let Some(c) = self.peek(0) {
            if c == quote {
                break;
            }
            if c == '\\' {
                self.bump();
            }
            self.bump();
        }
        self.bump();
    }
}

/// The first unbalanced delimiter of a source text, located like rustc does
/// (at the unclosed opener), skipping comments, strings and char literals;
/// or the first space character that rustc rejects.
fn delimiter_error(text: &str) -> Option<Error> {
    let mut sc = Scanner {
        chars: text.chars().collect(),
        i: 0,
        line: 1,
        col: 1,
    };
    let mut stack: Vec<(char, usize, usize)> = Vec::new();
    while let Some(c) = sc.peek(0) {
        if sc.skip_literal_or_comment() {
            continue;
        }
        let (line, col) = (sc.line, sc.col);
        if is_unicode_space(c) && !(c == '\u{feff}' && sc.i == 0) {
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
        sc.bump();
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The scanner and rustc's lexer (proc-macro2's, here) agree on which
    /// texts balance, for every kind of string literal around delimiters.
    #[test]
    fn the_scanner_reads_strings_like_the_lexer() {
        let snippets = [
            r###"const A: &str = r"\"; fn f() {}"###,
            r###"const A: &str = r#"a "quoted" ( [ {"#; fn f() {}"###,
            r###"const A: &[u8] = br##"}"#"##; fn f() {}"###,
            r###"const A: &core::ffi::CStr = cr"(("; fn f() {}"###,
            r###"const A: &str = "\\"; fn f() { let c = '"'; let d = '\''; }"###,
            r###"fn f<'a>(x: &'a str) -> &'a str { x } const B: u8 = b'('; "###,
            r###"const A: &str = r"}"; fn f() {"###,
            r###"fn bar() { let r = 1; let br = r; } const A: &str = "("; "###,
            r###"/* ( /* nested ) */ { */ fn f() {}"###,
        ];
        for s in snippets {
            let lexer_ok = s.parse::<proc_macro2::TokenStream>().is_ok();
            let scanner_ok = delimiter_error(s).is_none();
            assert_eq!(
                scanner_ok, lexer_ok,
                "{s}: scanner {scanner_ok}, lexer {lexer_ok}"
            );
        }
    }

    /// A raw string ending in a backslash no longer hides what follows: deep
    /// nesting after it is refused by the scanner, before syn recurses.
    #[test]
    fn deep_nesting_after_a_raw_string_is_refused() {
        let deep = format!(
            "const A: &str = r\"\\\";\nfn f() {{ {}{} }}\n",
            "(".repeat(100_000),
            ")".repeat(100_000)
        );
        let e = find_arm_blocks(&deep).unwrap_err();
        assert!(
            e.0[0].message.contains("nested deeper than"),
            "{:?}",
            e.0[0].message
        );
    }
}
