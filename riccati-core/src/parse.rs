//! Parser for the arm language over `proc_macro2` token trees.
//!
//! The macro and the xtask both call [`parse_arm`] on the tokens inside
//! `arm! { ... }`, so they accept exactly the same text and report errors at
//! the same tokens. Expressions use mathematical precedence (`^` binds
//! tighter than unary minus and `*`), which `syn::Expr` cannot parse, so this
//! is a small precedence-climbing parser:
//!
//! ```text
//! expr  := term (('+' | '-') term)*
//! term  := unary (('*' | '/') unary)*
//! unary := '-' unary | power
//! power := atom ('^' exponent)?
//! exponent := ['-'] INT | '(' ['-'] INT ')'
//! atom  := NUMBER | IDENT | FUNC '(' expr ')' | '(' expr ')'
//! ```

use proc_macro2::{Delimiter, Ident, Span, TokenStream, TokenTree};

use crate::error::{Error, Errors};
use crate::expr::{Func, MAX_EXPONENT};
use crate::kinematics::{parse_kinematics, KinDef};
use crate::rational::Rational;

/// A parsed expression of the arm language, with the span of its token.
#[derive(Clone, Debug)]
pub enum Expr {
    /// An exact number.
    Num(Rational, Span),
    /// A number with more digits than exact arithmetic holds (as written):
    /// allowed as a parameter value or weight, not in a model expression.
    Float(f64, String, Span),
    /// A joint, velocity or parameter name (resolved later).
    Ident(Ident),
    /// `-e`
    Neg(Box<Expr>, Span),
    /// `a op b` with op one of `+ - * /`
    Bin(char, Box<Expr>, Box<Expr>, Span),
    /// `e ^ k`
    Pow(Box<Expr>, i32, Span),
    /// `f(e)`
    Call(Func, Box<Expr>, Span),
}

impl Expr {
    /// The span of the expression's main token.
    pub fn span(&self) -> Span {
        match self {
            Expr::Num(_, s)
            | Expr::Float(_, _, s)
            | Expr::Neg(_, s)
            | Expr::Bin(_, _, _, s)
            | Expr::Pow(_, _, s)
            | Expr::Call(_, _, s) => *s,
            Expr::Ident(i) => i.span(),
        }
    }

    /// The expression as plain text in the arm language (for exports and reports).
    pub fn to_text(&self) -> String {
        match self {
            Expr::Num(r, _) => {
                if r.is_integer() {
                    r.to_string()
                } else {
                    format!("({r})")
                }
            }
            Expr::Float(_, t, _) => t.clone(),
            Expr::Ident(i) => i.to_string(),
            Expr::Neg(e, _) => format!("(-{})", e.to_text()),
            Expr::Bin(op, a, b, _) => format!("({} {op} {})", a.to_text(), b.to_text()),
            Expr::Pow(e, k, _) => format!("({}^({k}))", e.to_text()),
            Expr::Call(f, e, _) => format!("{}({})", f.name(), e.to_text()),
        }
    }
}

/// A value of a field: an expression, or a bracketed list of values.
#[derive(Clone, Debug)]
pub enum Value {
    /// A scalar expression, with its source text (its tokens as written,
    /// space-separated).
    Expr(Expr, String),
    /// `[a, b, ...]` with the span of the brackets.
    List(Vec<Value>, Span),
}

impl Value {
    /// The span of the value.
    pub fn span(&self) -> Span {
        match self {
            Value::Expr(e, _) => e.span(),
            Value::List(_, s) => *s,
        }
    }
}

/// One `name: value` field of an arm block.
#[derive(Clone, Debug)]
pub struct Field<T> {
    /// The field name's token.
    pub key: Ident,
    /// The parsed value.
    pub value: T,
}

/// The parsed (not yet validated) contents of an `arm! { ... }` block.
#[derive(Clone, Debug)]
pub struct ArmDef {
    /// Doc comments written before the fields.
    pub docs: Vec<String>,
    /// `name: ident`
    pub name: Field<Ident>,
    /// `joints: [..]`, with the span of the list
    pub joints: Field<(Vec<Ident>, Span)>,
    /// `params: { name: number, .. }`
    pub params: Option<Field<Vec<(Ident, Expr)>>>,
    /// `mass: [[..], ..]` (or `kinematics`)
    pub mass: Option<Field<Value>>,
    /// `kinematics: { .. }`: M and V derived from the chain (instead of
    /// `mass`, `coriolis`, `gravity`, `potential`)
    pub kinematics: Option<Field<KinDef>>,
    /// `coriolis: [[..], ..]` (optional: derived by Christoffel symbols)
    pub coriolis: Option<Field<Value>>,
    /// `gravity: [..]`
    pub gravity: Option<Field<Value>>,
    /// `potential: expr`, with its source text
    pub potential: Option<Field<(Expr, String)>>,
    /// `q_weight: [..]` or `[[..], ..]`
    pub q_weight: Field<Value>,
    /// `r_weight: [..]` or `[[..], ..]`
    pub r_weight: Field<Value>,
    /// `jacobians: true | false` (default true): whether to emit the four
    /// Jacobian functions (they dominate size and compile time of large arms)
    pub jacobians: Option<Field<bool>>,
    /// `split_above: N` (default [`crate::model::SPLIT_ABOVE`]): a
    /// matrix-valued Jacobian function with more operations than this is
    /// emitted as one helper per column (see `codegen::emit_split_fn`)
    pub split_above: Option<Field<usize>>,
    /// `math: std | libm` (default std): emit `x.sin()` or `libm::sin(x)`
    /// (the latter for `#![no_std]` crates)
    pub math: Option<Field<bool>>,
    /// `joint_names: ["..", ..]`: the joints' names outside the arm language
    /// (a URDF's), one string per joint, each with its span
    pub joint_names: Option<Field<Vec<(String, Span)>>>,
    /// Span of the whole block (for errors about missing fields).
    pub span: Span,
}

const FIELDS: [&str; 14] = [
    "name",
    "joints",
    "params",
    "mass",
    "kinematics",
    "coriolis",
    "gravity",
    "potential",
    "q_weight",
    "r_weight",
    "jacobians",
    "split_above",
    "math",
    "joint_names",
];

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

/// Parses the body of an `arm! { ... }` invocation.
pub fn parse_arm(input: TokenStream, block_span: Span) -> Result<ArmDef, Errors> {
    let mut errs = Errors::default();
    let tokens: Vec<TokenTree> = input.into_iter().collect();
    let mut docs = Vec::new();
    let mut i = 0;
    // Leading doc comments: `# [doc = "..."]`.
    while i + 1 < tokens.len() {
        match (&tokens[i], &tokens[i + 1]) {
            (TokenTree::Punct(p), TokenTree::Group(g))
                if p.as_char() == '#' && g.delimiter() == Delimiter::Bracket =>
            {
                match parse_doc(g.stream()) {
                    Some(d) => docs.push(d),
                    None => errs.push(Error::new(
                        g.span(),
                        "only doc comments (`/// ...`) are allowed here",
                    )),
                }
                i += 2;
            }
            _ => break,
        }
    }
    let rest: Vec<TokenTree> = tokens[i..].to_vec();
    let mut seen: Vec<(String, Ident, Vec<TokenTree>, Span)> = Vec::new();
    for (piece, end) in split_commas(rest, block_span) {
        if piece.is_empty() {
            errs.push(Error::new(
                end,
                "expected a field `name: value` before this comma",
            ));
            continue;
        }
        let key = match &piece[0] {
            TokenTree::Ident(id) => id.clone(),
            other => {
                errs.push(Error::new(other.span(), "expected a field name"));
                continue;
            }
        };
        let name = key.to_string();
        if !FIELDS.contains(&name.as_str()) {
            errs.push(Error::new(
                key.span(),
                format!(
                    "unknown field `{name}`; expected one of {}",
                    FIELDS.join(", ")
                ),
            ));
            continue;
        }
        match piece.get(1) {
            Some(TokenTree::Punct(p)) if p.as_char() == ':' => {}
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
        }
        if let Some((_, first, ..)) = seen.iter().find(|(n, ..)| *n == name) {
            let _ = first;
            errs.push(Error::new(
                key.span(),
                format!("field `{name}` is given twice"),
            ));
            continue;
        }
        let value = piece[2..].to_vec();
        let vspan = piece.get(1).map_or(key.span(), TokenTree::span);
        seen.push((name, key, value, vspan));
    }
    if !errs.is_empty() {
        return Err(errs);
    }
    let take = |n: &str| seen.iter().find(|(k, ..)| k == n).cloned();
    // Missing fields are reported at the arm's name when it has one.
    let (what, missing_span) = match take("name").map(|(_, _, v, _)| v) {
        Some(v) => match v.as_slice() {
            [TokenTree::Ident(id)] => (format!("arm `{id}`"), id.span()),
            _ => ("this arm".to_string(), block_span),
        },
        None => ("this arm".to_string(), block_span),
    };
    let missing = |n: &str, errs: &mut Errors| {
        errs.push(Error::new(
            missing_span,
            format!("{what} is missing the field {n}"),
        ));
    };

    let name = match take("name") {
        Some((_, key, v, vspan)) => match v.as_slice() {
            [TokenTree::Ident(id)] => Some(Field {
                key,
                value: id.clone(),
            }),
            [] => {
                errs.push(Error::new(vspan, "expected the arm's name after `name:`"));
                None
            }
            [_, second, ..] => {
                errs.push(Error::new(
                    second.span(),
                    "the arm's name must be a single identifier",
                ));
                None
            }
            [other] => {
                errs.push(Error::new(
                    other.span(),
                    "the arm's name must be an identifier",
                ));
                None
            }
        },
        None => {
            missing("`name`", &mut errs);
            None
        }
    };
    let joints = match take("joints") {
        Some((_, key, v, vspan)) => match single_group(
            &v,
            Delimiter::Bracket,
            vspan,
            "a list of joint names `[q1, q2]`",
        ) {
            Ok((stream, span)) => {
                let mut list = Vec::new();
                for (piece, end) in split_commas(stream.into_iter().collect(), span) {
                    match piece.as_slice() {
                        [TokenTree::Ident(id)] => list.push(id.clone()),
                        [] => errs.push(Error::new(end, "expected a joint name before this comma")),
                        [first, ..] => errs.push(Error::new(
                            first.span(),
                            "a joint must be a single identifier",
                        )),
                    }
                }
                Some(Field {
                    key,
                    value: (list, span),
                })
            }
            Err(e) => {
                errs.push(e);
                None
            }
        },
        None => {
            missing("`joints`", &mut errs);
            None
        }
    };
    let params = match take("params") {
        Some((_, key, v, vspan)) => {
            match single_group(&v, Delimiter::Brace, vspan, "`{ name: value, .. }`") {
                Ok((stream, span)) => {
                    let mut list = Vec::new();
                    for (piece, end) in split_commas(stream.into_iter().collect(), span) {
                        match piece.as_slice() {
                            [TokenTree::Ident(id), TokenTree::Punct(c), rest @ ..]
                                if c.as_char() == ':' =>
                            {
                                match parse_expr(rest, c.span()) {
                                    Ok(e) => list.push((id.clone(), e)),
                                    Err(e) => errs.push(e),
                                }
                            }
                            [] => errs
                                .push(Error::new(end, "expected `name: value` before this comma")),
                            [first, ..] => {
                                errs.push(Error::new(first.span(), "expected `name: value`"))
                            }
                        }
                    }
                    Some(Field { key, value: list })
                }
                Err(e) => {
                    errs.push(e);
                    None
                }
            }
        }
        None => None,
    };
    let value_field = |n: &str, required: bool, errs: &mut Errors| -> Option<Field<Value>> {
        match take(n) {
            Some((_, key, v, vspan)) => match parse_value(&v, vspan) {
                Ok(value) => Some(Field { key, value }),
                Err(e) => {
                    errs.push(e);
                    None
                }
            },
            None => {
                if required {
                    missing(&format!("`{n}`"), errs);
                }
                None
            }
        }
    };
    let kinematics = match take("kinematics") {
        Some((_, key, v, vspan)) => match parse_kinematics(&v, vspan) {
            Ok(value) => Some(Field { key, value }),
            Err(e) => {
                errs.extend(e);
                None
            }
        },
        None => None,
    };
    let joint_names = match take("joint_names") {
        Some((_, key, v, vspan)) => match v.as_slice() {
            [TokenTree::Group(g)] if g.delimiter() == Delimiter::Bracket => {
                let mut names = Vec::new();
                for (piece, end) in split_commas(g.stream().into_iter().collect(), g.span()) {
                    let lit = match piece.as_slice() {
                        [TokenTree::Literal(l)] => syn::parse2::<syn::LitStr>(TokenStream::from(
                            TokenTree::Literal(l.clone()),
                        ))
                        .ok()
                        .map(|s| (s.value(), l.span())),
                        _ => None,
                    };
                    match lit {
                        Some(n) => names.push(n),
                        None => errs.push(Error::new(
                            piece.first().map_or(end, TokenTree::span),
                            "expected a string literal (a joint's name)",
                        )),
                    }
                }
                Some(Field { key, value: names })
            }
            _ => {
                errs.push(Error::new(
                    vspan,
                    "expected a list of strings, e.g. `joint_names: [\"shoulder\", \"elbow\"]`",
                ));
                None
            }
        },
        None => None,
    };
    let math = match take("math") {
        Some((_, key, v, vspan)) => match v.as_slice() {
            [TokenTree::Ident(id)] if id == "std" || id == "libm" => Some(Field {
                key,
                value: id == "libm",
            }),
            [] => {
                errs.push(Error::new(vspan, "expected `std` or `libm` after `math:`"));
                None
            }
            [first, ..] => {
                errs.push(Error::new(
                    first.span(),
                    "expected `std` (x.sin()) or `libm` (libm::sin(x), for no_std)",
                ));
                None
            }
        },
        None => None,
    };
    let jacobians = match take("jacobians") {
        Some((_, key, v, vspan)) => match v.as_slice() {
            [TokenTree::Ident(id)] if id == "true" || id == "false" => Some(Field {
                key,
                value: id == "true",
            }),
            [] => {
                errs.push(Error::new(
                    vspan,
                    "expected `true` or `false` after `jacobians:`",
                ));
                None
            }
            [first, ..] => {
                errs.push(Error::new(first.span(), "expected `true` or `false`"));
                None
            }
        },
        None => None,
    };
    let has_kin = take("kinematics").is_some();
    let mass = value_field("mass", !has_kin, &mut errs);
    if has_kin {
        for other in ["mass", "coriolis", "gravity", "potential"] {
            if let Some((_, key, ..)) = take(other) {
                errs.push(Error::new(
                    key.span(),
                    format!("`{other}` is derived from `kinematics`; give one or the other"),
                ));
            }
        }
    }
    let coriolis = value_field("coriolis", false, &mut errs);
    let gravity = value_field("gravity", false, &mut errs);
    let q_weight = value_field("q_weight", true, &mut errs);
    let r_weight = value_field("r_weight", true, &mut errs);
    let potential = match take("potential") {
        Some((_, key, v, vspan)) => match parse_expr(&v, vspan) {
            Ok(value) => Some(Field {
                key,
                value: (value, tokens_text(&v)),
            }),
            Err(e) => {
                errs.push(e);
                None
            }
        },
        None => None,
    };
    match (&gravity, &potential) {
        (Some(_), Some(p)) => errs.push(Error::new(
            p.key.span(),
            "give either `gravity` or `potential`, not both",
        )),
        (None, None) if !has_kin && take("gravity").is_none() && take("potential").is_none() => {
            missing("`gravity` (or `potential`)", &mut errs)
        }
        _ => {}
    }
    if !errs.is_empty() {
        return Err(errs);
    }
    let split_above = match take("split_above") {
        Some((_, key, v, vspan)) => match v.as_slice() {
            [TokenTree::Literal(lit)] => match lit.to_string().replace('_', "").parse::<usize>() {
                Ok(value) => Some(Field { key, value }),
                Err(_) => {
                    errs.push(Error::new(
                        lit.span(),
                        "expected a whole number of operations, e.g. `split_above: 10000`",
                    ));
                    None
                }
            },
            [] => {
                errs.push(Error::new(
                    vspan,
                    "expected a whole number after `split_above:`",
                ));
                None
            }
            [first, ..] => {
                errs.push(Error::new(
                    first.span(),
                    "expected a whole number of operations, e.g. `split_above: 10000`",
                ));
                None
            }
        },
        None => None,
    };
    if !errs.is_empty() {
        return Err(errs);
    }
    match (name, joints, q_weight, r_weight) {
        (Some(name), Some(joints), Some(q_weight), Some(r_weight)) => Ok(ArmDef {
            docs,
            name,
            joints,
            params,
            mass,
            kinematics,
            coriolis,
            gravity,
            potential,
            q_weight,
            r_weight,
            jacobians,
            split_above,
            math,
            joint_names,
            span: block_span,
        }),
        _ => Err(Errors::one(Error::new(
            block_span,
            "invalid arm definition",
        ))),
    }
}

fn parse_doc(stream: TokenStream) -> Option<String> {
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

fn single_group(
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

/// Deepest nesting of parentheses, calls and unary minuses in one
/// expression: bounds the parser's and every later walk's recursion (the
/// macro runs on the compiler's thread stack).
pub const MAX_NESTING: usize = 128;

/// Deepest nesting of `[ ]` lists in a field value (a matrix needs 2).
pub const MAX_LIST_NESTING: usize = 8;

/// Parses a field value: a bracketed (possibly nested) list or an expression.
pub fn parse_value(v: &[TokenTree], vspan: Span) -> Result<Value, Error> {
    parse_value_at(v, vspan, 0)
}

fn parse_value_at(v: &[TokenTree], vspan: Span, depth: usize) -> Result<Value, Error> {
    match v {
        [TokenTree::Group(g)] if g.delimiter() == Delimiter::Bracket => {
            if depth >= MAX_LIST_NESTING {
                return Err(Error::new(
                    g.span(),
                    format!("lists nested deeper than {MAX_LIST_NESTING} levels"),
                ));
            }
            let mut items = Vec::new();
            for (piece, end) in split_commas(g.stream().into_iter().collect(), g.span()) {
                if piece.is_empty() {
                    return Err(Error::new(end, "empty expression before this comma"));
                }
                items.push(parse_value_at(&piece, end, depth + 1)?);
            }
            Ok(Value::List(items, g.span()))
        }
        [TokenTree::Group(g), second, ..] if g.delimiter() == Delimiter::Bracket => {
            Err(Error::new(
                second.span(),
                "unexpected token after a list; missing comma?",
            ))
        }
        _ => parse_expr(v, vspan).map(|e| Value::Expr(e, tokens_text(v))),
    }
}

/// The source text of a token sequence: its tokens as written, separated by
/// single spaces (groups keep their delimiters).
pub fn tokens_text(tokens: &[TokenTree]) -> String {
    tokens
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(" ")
}

/// Parses one expression from a token slice; `end` locates errors about a
/// missing expression.
pub fn parse_expr(tokens: &[TokenTree], end: Span) -> Result<Expr, Error> {
    parse_expr_at(tokens, end, 0)
}

fn parse_expr_at(tokens: &[TokenTree], end: Span, depth: usize) -> Result<Expr, Error> {
    if tokens.is_empty() {
        return Err(Error::new(end, "empty expression"));
    }
    let mut p = ExprParser {
        toks: tokens,
        pos: 0,
        end,
        depth,
    };
    let e = p.sum()?;
    if let Some(t) = p.peek() {
        return Err(Error::new(
            t.span(),
            format!("expected an operator (`+ - * / ^`) before `{t}`"),
        ));
    }
    Ok(e)
}

struct ExprParser<'a> {
    toks: &'a [TokenTree],
    pos: usize,
    end: Span,
    /// nesting depth of this parser's tokens (parentheses, calls, minuses)
    depth: usize,
}

/// Chains longer than this are built as balanced trees (same value, exact
/// arithmetic), so a flat sum of n terms nests log₂ n deep, not n.
const BALANCE_ABOVE: usize = 16;

/// `items[0] op₁ items[1] op₂ …` (left-associative, `ops[0]` unused) as a
/// tree: left-nested when short, balanced when long. `neutral` is the
/// operator's `+` or `*`; an item whose operator is the inverse (`-`, `/`)
/// stays its inverse inside the balanced halves.
fn chain(mut items: Vec<(char, Expr, Span)>, neutral: char) -> Expr {
    if items.len() <= BALANCE_ABOVE {
        let mut it = items.into_iter();
        let (_, mut lhs, _) = it.next().expect("a chain has an item");
        for (op, rhs, span) in it {
            lhs = Expr::Bin(op, Box::new(lhs), Box::new(rhs), span);
        }
        return lhs;
    }
    fn build(items: &mut Vec<(char, Expr, Span)>, neutral: char) -> Expr {
        if items.len() == 1 {
            let (op, e, span) = items.pop().expect("one item");
            return if op == neutral {
                e
            } else if neutral == '+' {
                Expr::Neg(Box::new(e), span)
            } else {
                Expr::Bin(
                    '/',
                    Box::new(Expr::Num(Rational::ONE, span)),
                    Box::new(e),
                    span,
                )
            };
        }
        let mut right = items.split_off(items.len() / 2);
        let span = right[0].2;
        let l = build(items, neutral);
        let r = build(&mut right, neutral);
        Expr::Bin(neutral, Box::new(l), Box::new(r), span)
    }
    items[0].0 = neutral;
    build(&mut items, neutral)
}

fn punct(t: Option<&TokenTree>) -> Option<char> {
    match t {
        Some(TokenTree::Punct(p)) => Some(p.as_char()),
        _ => None,
    }
}

impl ExprParser<'_> {
    fn peek(&self) -> Option<&TokenTree> {
        self.toks.get(self.pos)
    }

    fn next(&mut self) -> Option<TokenTree> {
        let t = self.toks.get(self.pos).cloned();
        self.pos += 1;
        t
    }

    fn missing_operand(&self, after: Span, op: char) -> Error {
        let _ = self.end;
        Error::new(after, format!("expected an expression after `{op}`"))
    }

    fn sum(&mut self) -> Result<Expr, Error> {
        let first = self.term()?;
        let first_span = first.span();
        let mut items = vec![('+', first, first_span)];
        while let Some(op @ ('+' | '-')) = punct(self.peek()) {
            let span = self.next().map(|t| t.span()).unwrap_or(self.end);
            if self.peek().is_none() {
                return Err(self.missing_operand(span, op));
            }
            items.push((op, self.term()?, span));
        }
        Ok(chain(items, '+'))
    }

    fn term(&mut self) -> Result<Expr, Error> {
        let first = self.unary()?;
        let first_span = first.span();
        let mut items = vec![('*', first, first_span)];
        while let Some(op @ ('*' | '/')) = punct(self.peek()) {
            let span = self.next().map(|t| t.span()).unwrap_or(self.end);
            if self.peek().is_none() {
                return Err(self.missing_operand(span, op));
            }
            items.push((op, self.unary()?, span));
        }
        Ok(chain(items, '*'))
    }

    fn deeper(&self, span: Span) -> Result<usize, Error> {
        if self.depth >= MAX_NESTING {
            Err(Error::new(
                span,
                format!("expression nested deeper than {MAX_NESTING} levels (parentheses, calls and unary minuses)"),
            ))
        } else {
            Ok(self.depth + 1)
        }
    }

    fn unary(&mut self) -> Result<Expr, Error> {
        if punct(self.peek()) == Some('-') {
            let span = self.next().map(|t| t.span()).unwrap_or(self.end);
            if self.peek().is_none() {
                return Err(self.missing_operand(span, '-'));
            }
            let outer = self.depth;
            self.depth = self.deeper(span)?;
            let e = self.unary();
            self.depth = outer;
            return Ok(Expr::Neg(Box::new(e?), span));
        }
        self.power()
    }

    fn power(&mut self) -> Result<Expr, Error> {
        let base = self.atom()?;
        if punct(self.peek()) == Some('^') {
            let caret = self.next().map(|t| t.span()).unwrap_or(self.end);
            let k = self.exponent(caret)?;
            if punct(self.peek()) == Some('^') {
                let t = self.peek().map(TokenTree::span).unwrap_or(self.end);
                return Err(Error::new(t, "chained `^` is ambiguous; use parentheses"));
            }
            return Ok(Expr::Pow(Box::new(base), k, caret));
        }
        Ok(base)
    }

    fn exponent(&mut self, caret: Span) -> Result<i32, Error> {
        let tok = self
            .next()
            .ok_or_else(|| self.missing_operand(caret, '^'))?;
        let (neg, lit_tok) = match &tok {
            TokenTree::Punct(p) if p.as_char() == '-' => (
                true,
                self.next().ok_or_else(|| {
                    Error::new(p.span(), "expected an integer exponent after `-`")
                })?,
            ),
            TokenTree::Group(g) if g.delimiter() == Delimiter::Parenthesis => {
                let inner: Vec<TokenTree> = g.stream().into_iter().collect();
                return match inner.as_slice() {
                    [TokenTree::Punct(p), lit] if p.as_char() == '-' => int_exponent(lit, true),
                    [lit] => int_exponent(lit, false),
                    _ => Err(Error::new(
                        g.span(),
                        "the exponent must be an integer constant",
                    )),
                };
            }
            _ => (false, tok.clone()),
        };
        int_exponent(&lit_tok, neg)
    }

    fn atom(&mut self) -> Result<Expr, Error> {
        let Some(tok) = self.next() else {
            return Err(Error::new(self.end, "expected an expression"));
        };
        match tok {
            TokenTree::Literal(lit) => {
                let text = lit.to_string();
                let float = text
                    .replace('_', "")
                    .strip_suffix("f64")
                    .map_or_else(|| text.replace('_', ""), str::to_string)
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && text.starts_with(|c: char| c.is_ascii_digit()));
                match (Rational::parse_decimal(&text), float) {
                    (Some(r), _) => Ok(Expr::Num(r, lit.span())),
                    (None, Some(v)) => Ok(Expr::Float(v, text, lit.span())),
                    (None, None) => Err(Error::new(
                        lit.span(),
                        format!("`{text}` is not a number this language accepts (decimal digits, `.`, exponent; at most 30 digits)"),
                    )),
                }
            }
            TokenTree::Ident(id) => {
                if let Some(TokenTree::Group(g)) = self.peek() {
                    if g.delimiter() == Delimiter::Parenthesis {
                        let g = g.clone();
                        self.pos += 1;
                        let name = id.to_string();
                        let Some(f) = Func::from_name(&name) else {
                            let names: Vec<&str> = Func::ALL.iter().map(|f| f.name()).collect();
                            return Err(Error::new(
                                id.span(),
                                format!(
                                    "unknown function `{name}`; expected one of {}",
                                    names.join(", ")
                                ),
                            ));
                        };
                        let inner: Vec<TokenTree> = g.stream().into_iter().collect();
                        let arg = parse_expr_at(&inner, g.span(), self.deeper(g.span())?)?;
                        return Ok(Expr::Call(f, Box::new(arg), id.span()));
                    }
                }
                Ok(Expr::Ident(id))
            }
            TokenTree::Group(g) if g.delimiter() == Delimiter::Parenthesis => {
                let inner: Vec<TokenTree> = g.stream().into_iter().collect();
                parse_expr_at(&inner, g.span(), self.deeper(g.span())?)
            }
            TokenTree::Group(g) => {
                Err(Error::new(g.span(), "expected an expression, found a list"))
            }
            TokenTree::Punct(p) => Err(Error::new(
                p.span(),
                format!("expected an expression, found `{}`", p.as_char()),
            )),
        }
    }
}

fn int_exponent(tok: &TokenTree, neg: bool) -> Result<i32, Error> {
    let TokenTree::Literal(lit) = tok else {
        return Err(Error::new(
            tok.span(),
            "the exponent must be an integer constant",
        ));
    };
    let text = lit.to_string();
    if !text.chars().all(|c| c.is_ascii_digit()) {
        return Err(Error::new(
            lit.span(),
            format!("the exponent `{text}` must be an integer (use sqrt for a half power)"),
        ));
    }
    match text.parse::<i32>() {
        Ok(k) if k <= MAX_EXPONENT => Ok(if neg { -k } else { k }),
        _ => Err(Error::new(
            lit.span(),
            format!(
                "the exponent `{text}` is absurd: its magnitude must be at most {MAX_EXPONENT}"
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(src: &str) -> String {
        let ts: TokenStream = src.parse().unwrap();
        let toks: Vec<TokenTree> = ts.into_iter().collect();
        parse_expr(&toks, Span::call_site()).unwrap().to_text()
    }

    fn err(src: &str) -> String {
        let ts: TokenStream = src.parse().unwrap();
        let toks: Vec<TokenTree> = ts.into_iter().collect();
        parse_expr(&toks, Span::call_site()).unwrap_err().message
    }

    #[test]
    fn caret_binds_tighter_than_times_and_unary_minus() {
        assert_eq!(text("a + b*c^2"), "(a + (b * (c^(2))))");
        assert_eq!(text("-x^2"), "(-(x^(2)))");
        assert_eq!(text("a*-b"), "(a * (-b))");
        assert_eq!(text("x^-1"), "(x^(-1))");
        assert_eq!(text("x^(-2)"), "(x^(-2))");
        assert_eq!(text("(a + b)^2/c"), "(((a + b)^(2)) / c)");
        assert_eq!(text("a - b - c"), "((a - b) - c)");
        assert_eq!(text("2*sin(q1)^2"), "(2 * (sin(q1)^(2)))");
    }

    #[test]
    fn rejects_malformed_expressions() {
        assert!(err("a +").contains("after `+`"));
        assert!(err("a b").contains("expected an operator"));
        assert!(err("x^2.5").contains("must be an integer"));
        assert!(err("x^1000").contains("absurd"));
        assert!(err("x^q").contains("integer constant"));
        assert!(err("foo(x)").contains("unknown function `foo`"));
        assert!(err("x^2^2").contains("chained"));
        assert!(err("()").contains("empty expression"));
        assert!(err("* x").contains("found `*`"));
    }
}
