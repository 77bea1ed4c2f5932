//! The emission IR: what a generated function body computes, between the
//! DAG and text. [`super::codegen`] lowers a function's outputs into it
//! once (CSE `let`s, fused multiply-adds, the evaluation order and every
//! parenthesis decided there); the renderings only spell it: Rust
//! ([`Expr::to_rust`], in the module's scalar, `f64` or `f32`, see
//! [`Rust`]) and C99 ([`Expr::to_c`]).
//!
//! An expression keeps the shape of its text: a [`Expr::Sum`] or
//! [`Expr::Prod`] is one flat chain of operators (as `a * b / c` is), and a
//! [`Expr::Paren`] is where the text has parentheses, so every rendering
//! evaluates the same operations in the same order.

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::expr::Func;
use crate::rational::Rational;
use crate::syntax::Scalar;

/// How the Rust rendering spells a module: its scalar type and whether
/// elementary functions are `libm` calls.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rust {
    /// `libm::sin(x)` (`libm::sinf` in f32) instead of `x.sin()`.
    pub libm: bool,
    /// The floating-point type.
    pub scalar: Scalar,
}

impl Rust {
    /// The scalar type's tokens (`f64`, `f32`).
    pub fn ty(self) -> TokenStream {
        let t = format_ident!("{}", self.scalar.name());
        quote!(#t)
    }

    /// An exact constant, rounded once to the scalar (`suffixed`: `2f64`).
    fn constant(self, r: Rational, suffixed: bool) -> Literal {
        match (self.scalar, suffixed) {
            (Scalar::F64, false) => Literal::f64_unsuffixed(r.to_f64()),
            (Scalar::F64, true) => Literal::f64_suffixed(r.to_f64()),
            (Scalar::F32, false) => Literal::f32_unsuffixed(r.to_f32()),
            (Scalar::F32, true) => Literal::f32_suffixed(r.to_f32()),
        }
    }

    /// A finite non-negative run-time value (a parameter's default, a
    /// weight), unsuffixed: the `f64` itself, or rounded once to `f32`.
    pub fn value(self, v: f64) -> TokenStream {
        let l = match self.scalar {
            Scalar::F64 => Literal::f64_unsuffixed(v),
            Scalar::F32 => Literal::f32_unsuffixed(v as f32),
        };
        quote!(#l)
    }

    /// [`Rust::value`] with its sign (`-0.0` keeps it).
    pub fn signed_value(self, v: f64) -> TokenStream {
        if v < 0.0 || (v == 0.0 && v.is_sign_negative()) {
            let l = self.value(-v);
            quote!(-#l)
        } else {
            self.value(v)
        }
    }

    /// The `libm` crate's name of an elementary function in this scalar
    /// (`sin`, `sinf`; ln is `log`).
    fn libm_fn(self, base: &str) -> proc_macro2::Ident {
        match self.scalar {
            Scalar::F64 => format_ident!("{}", base),
            Scalar::F32 => format_ident!("{}f", base),
        }
    }
}

/// Where a value is read from.
#[derive(Clone, Debug, PartialEq)]
pub enum Place {
    /// A local of the body: an input bound once (`q1`), a temporary (`t3`,
    /// `t0_f`).
    Local(String),
    /// A field of the parameters (`p.m23`), with indices for an array field
    /// (`p.q_weight[0]`, `p.r_weight[0][1]`).
    Param(String, Vec<usize>),
    /// An entry of an array argument or result (`x[3]`, `w[5]`, `p0[2]`).
    Index(String, usize),
}

/// One expression.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A non-negative exact constant, typed by its context.
    Lit(Rational),
    /// A constant of the scalar type itself (a method's receiver: `2f64`).
    Typed(Rational),
    /// A value read from a place.
    Place(Place),
    /// `-e`.
    Neg(Box<Expr>),
    /// `(e)`.
    Paren(Box<Expr>),
    /// `first ± term ± …`: each term with whether it is subtracted.
    Sum(Box<Expr>, Vec<(bool, Expr)>),
    /// `first */ factor …`: each factor with whether it divides.
    Prod(Box<Expr>, Vec<(bool, Expr)>),
    /// `fma(a, b, c)`, the module's helper: a·b + c.
    Fma(Box<Expr>, Box<Expr>, Box<Expr>),
    /// An elementary function of `arg`; `paren` when `arg` as a method
    /// receiver needs parentheses (`(a + b).sin()`).
    Call {
        /// The function.
        f: Func,
        /// Its argument.
        arg: Box<Expr>,
        /// Whether the argument is parenthesised as a receiver.
        paren: bool,
    },
    /// `e^k` by the library (k > 4); `e` is an atom.
    Powi(Box<Expr>, i32),
}

impl Expr {
    /// `e` without the parentheses around all of it.
    pub fn unparen(self) -> Expr {
        match self {
            Expr::Paren(e) => *e,
            e => e,
        }
    }

    /// `self * rhs` as one flat chain (a product on the left is extended,
    /// as its text would be).
    pub fn times(self, divide: bool, rhs: Expr) -> Expr {
        match self {
            Expr::Prod(first, mut rest) => {
                rest.push((divide, rhs));
                Expr::Prod(first, rest)
            }
            e => Expr::Prod(Box::new(e), vec![(divide, rhs)]),
        }
    }

    /// `self ± term` as one flat chain.
    pub fn plus(self, minus: bool, term: Expr) -> Expr {
        match self {
            Expr::Sum(first, mut rest) => {
                rest.push((minus, term));
                Expr::Sum(first, rest)
            }
            e => Expr::Sum(Box::new(e), vec![(minus, term)]),
        }
    }

    /// A product split at its last `*` as `(lhs, rhs)`, so that `lhs * rhs`
    /// is the product with the same evaluation order; `None` when its last
    /// operator divides or it is no product. Parentheses around either
    /// side are dropped (a call's argument needs none).
    pub fn split_product(&self) -> Option<(Expr, Expr)> {
        let Expr::Prod(first, rest) = self else {
            return None;
        };
        let (last, init) = rest.split_last()?;
        if last.0 {
            return None;
        }
        let lhs = if init.is_empty() {
            (**first).clone()
        } else {
            Expr::Prod(first.clone(), init.to_vec())
        };
        Some((lhs.unparen(), last.1.clone().unparen()))
    }

    /// The Rust tokens, spelled as `how` says.
    pub fn to_rust(&self, how: Rust) -> TokenStream {
        let r = |e: &Expr| e.to_rust(how);
        match self {
            Expr::Lit(v) => {
                let l = how.constant(*v, false);
                quote!(#l)
            }
            Expr::Typed(v) => {
                let l = how.constant(*v, true);
                quote!(#l)
            }
            Expr::Place(p) => p.to_rust(),
            Expr::Neg(e) => {
                let e = r(e);
                quote!(-#e)
            }
            Expr::Paren(e) => {
                let e = r(e);
                quote!((#e))
            }
            Expr::Sum(first, rest) => {
                let mut out = r(first);
                for (minus, t) in rest {
                    let t = r(t);
                    out.extend(if *minus { quote!(- #t) } else { quote!(+ #t) });
                }
                out
            }
            Expr::Prod(first, rest) => {
                let mut out = r(first);
                for (divide, f) in rest {
                    let f = r(f);
                    out.extend(if *divide { quote!(/ #f) } else { quote!(* #f) });
                }
                out
            }
            Expr::Fma(a, b, c) => {
                let (a, b, c) = (r(a), r(b), r(c));
                quote!(fma(#a, #b, #c))
            }
            Expr::Call { f, arg, paren } => {
                let a = r(arg);
                if how.libm {
                    // libm names ln `log`; the argument needs no parentheses
                    let m = how.libm_fn(libm_name(*f));
                    quote!(libm::#m(#a))
                } else {
                    let m = format_ident!("{}", f.name());
                    if *paren {
                        quote!((#a).#m())
                    } else {
                        quote!(#a.#m())
                    }
                }
            }
            Expr::Powi(e, k) => {
                let e = r(e);
                if how.libm {
                    let kl = how.constant(Rational::int(i64::from(*k)), false);
                    let pow = how.libm_fn("pow");
                    quote!(libm::#pow(#e, #kl))
                } else {
                    let kl = Literal::i32_unsuffixed(*k);
                    quote!(#e.powi(#kl))
                }
            }
        }
    }

    /// The C99 text (`double` arithmetic; `drc_fma`, `drc_powi` and
    /// `<math.h>` functions; parameters through the pointer `p`).
    pub fn to_c(&self) -> String {
        match self {
            Expr::Lit(v) | Expr::Typed(v) => c_literal(v.to_f64()),
            Expr::Place(p) => p.to_c(),
            Expr::Neg(e) => format!("-{}", e.to_c()),
            Expr::Paren(e) => format!("({})", e.to_c()),
            Expr::Sum(first, rest) => {
                let mut out = first.to_c();
                for (minus, t) in rest {
                    out.push_str(if *minus { " - " } else { " + " });
                    out.push_str(&t.to_c());
                }
                out
            }
            Expr::Prod(first, rest) => {
                let mut out = first.to_c();
                for (divide, f) in rest {
                    out.push_str(if *divide { " / " } else { " * " });
                    out.push_str(&f.to_c());
                }
                out
            }
            Expr::Fma(a, b, c) => format!("drc_fma({}, {}, {})", a.to_c(), b.to_c(), c.to_c()),
            Expr::Call { f, arg, .. } => format!("{}({})", libm_name(*f), arg.to_c()),
            Expr::Powi(e, k) => format!("drc_powi({}, {k})", e.to_c()),
        }
    }
}

/// The C / libm name of an elementary function (`ln` is `log`).
pub fn libm_name(f: Func) -> &'static str {
    if f.name() == "ln" {
        "log"
    } else {
        f.name()
    }
}

/// A C `double` literal with the same value: Rust's shortest round-trip
/// text, with a `.0` or exponent so that C reads it as a double.
pub fn c_literal(v: f64) -> String {
    let t = format!("{v:?}");
    if t.contains(['.', 'e', 'E']) || t.contains("inf") || t.contains("NaN") {
        t
    } else {
        format!("{t}.0")
    }
}

impl Place {
    /// The Rust tokens.
    pub fn to_rust(&self) -> TokenStream {
        match self {
            Place::Local(n) => {
                let n = format_ident!("{}", n);
                quote!(#n)
            }
            Place::Param(f, idx) => {
                let f = format_ident!("{}", f);
                let idx = idx.iter().map(|i| Literal::usize_unsuffixed(*i));
                quote!(p.#f #([#idx])*)
            }
            Place::Index(a, i) => {
                let a = format_ident!("{}", a);
                let i = Literal::usize_unsuffixed(*i);
                quote!(#a[#i])
            }
        }
    }

    /// The C text (parameters through the pointer `p`).
    pub fn to_c(&self) -> String {
        match self {
            Place::Local(n) => n.clone(),
            Place::Param(f, idx) => {
                let mut s = format!("p->{f}");
                for i in idx {
                    s.push_str(&format!("[{i}]"));
                }
                s
            }
            Place::Index(a, i) => format!("{a}[{i}]"),
        }
    }
}

/// One statement of a body: `let name = value;`.
#[derive(Clone, Debug, PartialEq)]
pub struct Let {
    /// The local's name.
    pub name: String,
    /// Its value.
    pub value: Expr,
}

impl Let {
    /// The Rust statement.
    pub fn to_rust(&self, how: Rust) -> TokenStream {
        let n = format_ident!("{}", self.name);
        let v = self.value.to_rust(how);
        quote!(let #n = #v;)
    }
}
