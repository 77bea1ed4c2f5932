//! Expressions and field values of the arm language.
//!
//! Expressions use mathematical precedence (`^` binds tighter than unary
//! minus and `*`), which `syn::Expr` cannot parse, so this is a small
//! precedence-climbing parser over `proc_macro2` token trees:
//!
//! ```text
//! expr  := term (('+' | '-') term)*
//! term  := unary (('*' | '/') unary)*
//! unary := '-' unary | power
//! power := atom ('^' exponent)?
//! exponent := ['-'] INT | '(' ['-'] INT ')'
//! atom  := NUMBER | IDENT | FUNC '(' expr ')' | '(' expr ')'
//! ```

use proc_macro2::{Delimiter, Ident, Span, TokenTree};

use super::record::split_commas;
use crate::error::Error;
use crate::expr::{Func, MAX_EXPONENT};
use crate::rational::Rational;

/// A binary operator of the arm language.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    /// `a + b`
    Add,
    /// `a - b`
    Sub,
    /// `a * b`
    Mul,
    /// `a / b`
    Div,
}

impl BinOp {
    /// The operator as written.
    pub fn symbol(self) -> char {
        match self {
            BinOp::Add => '+',
            BinOp::Sub => '-',
            BinOp::Mul => '*',
            BinOp::Div => '/',
        }
    }

    /// The operator of a punctuation character, if it is one.
    fn from_char(c: char) -> Option<BinOp> {
        Some(match c {
            '+' => BinOp::Add,
            '-' => BinOp::Sub,
            '*' => BinOp::Mul,
            '/' => BinOp::Div,
            _ => return None,
        })
    }

    /// The operator applied to two numbers.
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            BinOp::Add => a + b,
            BinOp::Sub => a - b,
            BinOp::Mul => a * b,
            BinOp::Div => a / b,
        }
    }
}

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
    /// `a op b`
    Bin(BinOp, Box<Expr>, Box<Expr>, Span),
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
            Expr::Bin(op, a, b, _) => {
                format!("({} {} {})", a.to_text(), op.symbol(), b.to_text())
            }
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

/// A token as an error message shows it: a group by its delimiters with an
/// ellipsis (printing its contents would recurse as deep as the input nests
/// and could run to megabytes), anything else as written, cut at 40
/// characters.
pub fn token_summary(t: &TokenTree) -> String {
    let text = match t {
        TokenTree::Group(g) => match g.delimiter() {
            proc_macro2::Delimiter::Parenthesis => "(…)".to_string(),
            proc_macro2::Delimiter::Bracket => "[…]".to_string(),
            proc_macro2::Delimiter::Brace => "{…}".to_string(),
            proc_macro2::Delimiter::None => "…".to_string(),
        },
        t => t.to_string(),
    };
    if text.chars().count() > 40 {
        format!("{}…", text.chars().take(40).collect::<String>())
    } else {
        text
    }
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
            format!(
                "expected an operator (`+ - * / ^`) before `{}`",
                token_summary(t)
            ),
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
/// tree: left-nested when short, balanced when long. `neutral` is
/// [`BinOp::Add`] or [`BinOp::Mul`]; an item whose operator is the inverse
/// (`-`, `/`) stays its inverse inside the balanced halves.
fn chain(mut items: Vec<(BinOp, Expr, Span)>, neutral: BinOp) -> Expr {
    if items.len() <= BALANCE_ABOVE {
        let mut it = items.into_iter();
        let (_, mut lhs, _) = it.next().expect("a chain has an item");
        for (op, rhs, span) in it {
            lhs = Expr::Bin(op, Box::new(lhs), Box::new(rhs), span);
        }
        return lhs;
    }
    fn build(items: &mut Vec<(BinOp, Expr, Span)>, neutral: BinOp) -> Expr {
        if items.len() == 1 {
            let (op, e, span) = items.pop().expect("one item");
            return if op == neutral {
                e
            } else if neutral == BinOp::Add {
                Expr::Neg(Box::new(e), span)
            } else {
                Expr::Bin(
                    BinOp::Div,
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

    fn peek_op(&self) -> Option<BinOp> {
        punct(self.peek()).and_then(BinOp::from_char)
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
        let mut items = vec![(BinOp::Add, first, first_span)];
        while let Some(op @ (BinOp::Add | BinOp::Sub)) = self.peek_op() {
            let span = self.next().map(|t| t.span()).unwrap_or(self.end);
            if self.peek().is_none() {
                return Err(self.missing_operand(span, op.symbol()));
            }
            items.push((op, self.term()?, span));
        }
        Ok(chain(items, BinOp::Add))
    }

    fn term(&mut self) -> Result<Expr, Error> {
        let first = self.unary()?;
        let first_span = first.span();
        let mut items = vec![(BinOp::Mul, first, first_span)];
        while let Some(op @ (BinOp::Mul | BinOp::Div)) = self.peek_op() {
            let span = self.next().map(|t| t.span()).unwrap_or(self.end);
            if self.peek().is_none() {
                return Err(self.missing_operand(span, op.symbol()));
            }
            items.push((op, self.unary()?, span));
        }
        Ok(chain(items, BinOp::Mul))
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
    use proc_macro2::TokenStream;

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
