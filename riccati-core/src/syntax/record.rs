//! The record parser every block of the arm language shares: the arm's own
//! fields, the `kinematics` block and each of its links are all
//! `key: value` lists split at top-level commas.

use proc_macro2::{Delimiter, Ident, Span, TokenStream, TokenTree};

use super::expr::{parse_expr, parse_value, tokens_text, Expr, Value};
use crate::error::{Error, Errors};

/// Splits a token sequence at top-level commas. Each piece carries the span of
/// the comma that ends it (or of `end` for the last), for errors about empty pieces.
pub(crate) fn split_commas(tokens: Vec<TokenTree>, end: Span) -> Vec<(Vec<TokenTree>, Span)> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for tt in tokens {
        match &tt {
            TokenTree::Punct(p) if p.as_char() == ',' => {
                out.push((std::mem::take(&mut cur), p.span()));
            }
            _ => cur.push(tt),
        }
    }
    if !cur.is_empty() {
        out.push((cur, end));
    }
    out
}

/// One `key: value` field of a record, or of an arm block.
#[derive(Clone, Debug)]
pub struct Field<T> {
    /// The field name's token.
    pub key: Ident,
    /// The parsed value.
    pub value: T,
}

/// One field as written: its key, its value's tokens and the colon's span.
#[derive(Clone)]
struct Entry {
    key: Ident,
    value: Vec<TokenTree>,
    colon: Span,
}

/// The fields of a `key: value, ..` list, with unknown, repeated and
/// malformed fields already reported; the typed accessors below parse the
/// values and collect their errors.
pub(crate) struct Record {
    entries: Vec<Entry>,
    /// Who owns the fields, for "… is missing the field `k`" messages.
    owner: String,
    /// Where a missing field is reported.
    missing_at: Span,
}

impl Record {
    /// Splits `tokens` into fields. `allowed` lists the keys; `context`
    /// (e.g. "a link") is named in the errors of nested records.
    pub fn parse(
        tokens: Vec<TokenTree>,
        span: Span,
        allowed: &[&str],
        context: Option<&str>,
    ) -> Result<Record, Errors> {
        let mut errs = Errors::default();
        let mut entries: Vec<Entry> = Vec::new();
        let within = context.map_or(String::new(), |c| format!(" in {c}"));
        for (piece, end) in split_commas(tokens, span) {
            let key = match piece.first() {
                None => {
                    errs.push(Error::new(
                        end,
                        "expected a field `name: value` before this comma",
                    ));
                    continue;
                }
                Some(TokenTree::Ident(id)) => id.clone(),
                Some(other) => {
                    errs.push(Error::new(
                        other.span(),
                        format!("expected a field `name: value`{within}"),
                    ));
                    continue;
                }
            };
            let name = key.to_string();
            if !allowed.contains(&name.as_str()) {
                errs.push(Error::new(
                    key.span(),
                    format!(
                        "unknown field `{name}`{within}; expected one of {}",
                        allowed.join(", ")
                    ),
                ));
                continue;
            }
            let colon = match piece.get(1) {
                Some(TokenTree::Punct(p)) if p.as_char() == ':' => p.span(),
                Some(other) => {
                    errs.push(Error::new(
                        other.span(),
                        format!("expected `:` after `{name}`"),
                    ));
                    continue;
                }
                None => {
                    errs.push(Error::new(
                        key.span(),
                        format!("expected `:` and a value after `{name}`"),
                    ));
                    continue;
                }
            };
            if entries.iter().any(|e| e.key == name) {
                errs.push(Error::new(
                    key.span(),
                    format!("field `{name}` is given twice{within}"),
                ));
                continue;
            }
            if piece.len() == 2 {
                errs.push(Error::new(
                    colon,
                    format!("expected a value after `{name}:`"),
                ));
                continue;
            }
            entries.push(Entry {
                key,
                value: piece[2..].to_vec(),
                colon,
            });
        }
        if !errs.is_empty() {
            return Err(errs);
        }
        Ok(Record {
            entries,
            owner: context.unwrap_or("this block").to_string(),
            missing_at: span,
        })
    }

    /// Names the record's owner and where its missing fields are reported.
    pub fn owned_by(mut self, owner: impl Into<String>, at: Span) -> Record {
        self.owner = owner.into();
        self.missing_at = at;
        self
    }

    fn get(&self, key: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.key == key)
    }

    /// Whether `key` was given.
    pub fn has(&self, key: &str) -> bool {
        self.get(key).is_some()
    }

    /// The span of `key`'s name token, when given.
    pub fn key_span(&self, key: &str) -> Option<Span> {
        self.get(key).map(|e| e.key.span())
    }

    /// Reports `key` as missing.
    pub fn missing(&self, key: &str, errs: &mut Errors) {
        errs.push(Error::new(
            self.missing_at,
            format!("{} is missing the field {key}", self.owner),
        ));
    }

    /// `key`'s value parsed by `parse`, its error collected; `None` when
    /// absent (reported when `required`) or malformed.
    pub fn field<T>(
        &self,
        key: &str,
        required: bool,
        errs: &mut Errors,
        parse: impl FnOnce(&[TokenTree], Span) -> Result<T, Errors>,
    ) -> Option<Field<T>> {
        let Some(e) = self.get(key) else {
            if required {
                self.missing(&format!("`{key}`"), errs);
            }
            return None;
        };
        match parse(&e.value, e.colon) {
            Ok(value) => Some(Field {
                key: e.key.clone(),
                value,
            }),
            Err(err) => {
                errs.extend(err);
                None
            }
        }
    }

    /// A value field: an expression or a (nested) list.
    pub fn value(&self, key: &str, required: bool, errs: &mut Errors) -> Option<Field<Value>> {
        self.field(key, required, errs, |v, s| Ok(parse_value(v, s)?))
    }

    /// A scalar expression with its source text.
    pub fn expr(&self, key: &str, errs: &mut Errors) -> Option<Field<(Expr, String)>> {
        self.field(key, false, errs, |v, s| {
            Ok((parse_expr(v, s)?, tokens_text(v)))
        })
    }

    /// One identifier out of `options`; `what` describes it in errors.
    pub fn keyword(
        &self,
        key: &str,
        options: &[&str],
        what: &str,
        required: bool,
        errs: &mut Errors,
    ) -> Option<Field<(String, Span)>> {
        self.field(key, required, errs, |v, s| {
            Ok(keyword(v, options, what, s)?)
        })
    }

    /// `true` or `false`.
    pub fn flag(&self, key: &str, errs: &mut Errors) -> Option<Field<bool>> {
        let what = format!("`true` or `false` after `{key}:`");
        let f = self.keyword(key, &["true", "false"], &what, false, errs)?;
        Some(Field {
            key: f.key,
            value: f.value.0 == "true",
        })
    }
}

/// One identifier out of `options`.
pub(crate) fn keyword(
    tokens: &[TokenTree],
    options: &[&str],
    what: &str,
    at: Span,
) -> Result<(String, Span), Error> {
    match tokens {
        [TokenTree::Ident(id)] if options.contains(&id.to_string().as_str()) => {
            Ok((id.to_string(), id.span()))
        }
        [] => Err(Error::new(at, format!("expected {what}"))),
        [first, ..] => Err(Error::new(
            first.span(),
            format!("expected {what}: one of {}", options.join(", ")),
        )),
    }
}

/// The contents of a single `delim` group, or an error saying `what` was expected.
pub(crate) fn single_group(
    v: &[TokenTree],
    delim: Delimiter,
    vspan: Span,
    what: &str,
) -> Result<(TokenStream, Span), Error> {
    match v {
        [TokenTree::Group(g)] if g.delimiter() == delim => Ok((g.stream(), g.span())),
        [] => Err(Error::new(vspan, format!("expected {what}"))),
        [_, second, ..] if matches!(&v[0], TokenTree::Group(g) if g.delimiter() == delim) => {
            Err(Error::new(
                second.span(),
                "unexpected token after the list; missing comma?",
            ))
        }
        [first, ..] => Err(Error::new(first.span(), format!("expected {what}"))),
    }
}

/// The text of a `#[doc = "..."]` attribute's contents.
pub(crate) fn parse_doc(stream: TokenStream) -> Option<String> {
    let toks: Vec<TokenTree> = stream.into_iter().collect();
    match toks.as_slice() {
        [TokenTree::Ident(id), TokenTree::Punct(eq), TokenTree::Literal(lit)]
            if id == "doc" && eq.as_char() == '=' =>
        {
            let s = lit.to_string();
            let lit: syn::LitStr = syn::parse_str(&s).ok()?;
            Some(lit.value())
        }
        _ => None,
    }
}
