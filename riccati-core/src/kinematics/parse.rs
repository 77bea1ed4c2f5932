//! Parsing of the `kinematics: { .. }` block.
//!
//! ```text
//! kinematics: {
//!     gravity: [gx, gy, gz],                  // world frame, m/s²
//!     convention: dh_standard | dh_modified | urdf,
//!     links: [
//!         { joint: revolute | prismatic,
//!           dh: [a, alpha, d, theta],         // dh_* conventions
//!           xyz: [x, y, z], rpy: [r, p, y], axis: [ax, ay, az],   // urdf
//!           mass: m, com: [cx, cy, cz],
//!           inertia: [ixx, ixy, ixz, iyy, iyz, izz] },
//!         ..
//!     ],
//! }
//! ```

use proc_macro2::{Delimiter, Ident, Span, TokenStream, TokenTree};

use crate::error::{Error, Errors};
use crate::parse::{parse_value, split_commas, Value};

/// How each link's geometry is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Convention {
    /// Standard (distal) Denavit–Hartenberg: frame i = frame i−1 · Rz(θᵢ) Tz(dᵢ) Tx(aᵢ) Rx(αᵢ);
    /// joint i turns about (or slides along) z of frame i−1; link i's
    /// centre of mass and inertia are given in frame i.
    DhStandard,
    /// Modified (proximal, Craig) DH: frame i = frame i−1 · Rx(αᵢ₋₁) Tx(aᵢ₋₁) Rz(θᵢ) Tz(dᵢ),
    /// with `dh: [a_{i-1}, alpha_{i-1}, d_i, theta_i]` on link i; joint i acts along z of frame i.
    DhModified,
    /// URDF: frame i = frame i−1 · Trans(xyz) · Rot(rpy) · Joint(axis, qᵢ), with
    /// Rot(rpy) = Rz(y) Ry(p) Rx(r); the axis is in frame i.
    Urdf,
}

impl Convention {
    /// The name used in the arm language.
    pub fn name(self) -> &'static str {
        match self {
            Convention::DhStandard => "dh_standard",
            Convention::DhModified => "dh_modified",
            Convention::Urdf => "urdf",
        }
    }
}

/// Revolute or prismatic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// turns about its axis by qᵢ (rad)
    Revolute,
    /// slides along its axis by qᵢ (m)
    Prismatic,
}

/// One link of the chain, as written.
#[derive(Clone, Debug)]
pub struct LinkDef {
    /// The joint type and the span of its token.
    pub joint: (JointType, Span),
    /// `dh: [a, alpha, d, theta]` (DH conventions).
    pub dh: Option<Value>,
    /// `xyz`, `rpy`, `axis` (URDF convention).
    pub xyz: Option<Value>,
    /// see `xyz`
    pub rpy: Option<Value>,
    /// see `xyz`
    pub axis: Option<Value>,
    /// `mass: m`
    pub mass: Value,
    /// `com: [x, y, z]` (zero when left out)
    pub com: Option<Value>,
    /// `inertia: [ixx, ixy, ixz, iyy, iyz, izz]` about the centre of mass
    /// (zero, a point mass, when left out)
    pub inertia: Option<Value>,
    /// `allow_zero_mass: true`: a link of zero mass is intended (it is an
    /// error otherwise), with the span of the key.
    pub allow_zero_mass: Option<Span>,
    /// `allow_inconsistent_inertia: true`: an inertia tensor that is not
    /// positive semi-definite or breaks the triangle inequality is intended
    /// (published data sets sometimes do); an error otherwise.
    pub allow_inconsistent_inertia: Option<Span>,
    /// The braces of the link.
    pub span: Span,
}

/// The whole `kinematics` block, as written.
#[derive(Clone, Debug)]
pub struct KinDef {
    /// `gravity: [gx, gy, gz]`
    pub gravity: Value,
    /// `convention: ..`
    pub convention: (Convention, Span),
    /// `links: [..]`, with the span of the list
    pub links: (Vec<LinkDef>, Span),
    /// The braces of the block.
    pub span: Span,
}

type Record = Vec<(Ident, Vec<TokenTree>, Span)>;

/// Splits `{ key: value, .. }` into its fields, reporting unknown and
/// repeated keys.
fn record(stream: TokenStream, span: Span, allowed: &[&str], what: &str) -> Result<Record, Errors> {
    let mut errs = Errors::default();
    let mut out: Record = Vec::new();
    for (piece, end) in split_commas(stream.into_iter().collect(), span) {
        match piece.as_slice() {
            [TokenTree::Ident(id), TokenTree::Punct(c), rest @ ..] if c.as_char() == ':' => {
                let name = id.to_string();
                if !allowed.contains(&name.as_str()) {
                    errs.push(Error::new(
                        id.span(),
                        format!(
                            "unknown field `{name}` in {what}; expected one of {}",
                            allowed.join(", ")
                        ),
                    ));
                } else if out.iter().any(|(k, ..)| *k == name) {
                    errs.push(Error::new(
                        id.span(),
                        format!("field `{name}` is given twice in {what}"),
                    ));
                } else if rest.is_empty() {
                    errs.push(Error::new(
                        c.span(),
                        format!("expected a value after `{name}:`"),
                    ));
                } else {
                    out.push((id.clone(), rest.to_vec(), c.span()));
                }
            }
            [] => errs.push(Error::new(end, "expected `name: value` before this comma")),
            [first, ..] => errs.push(Error::new(
                first.span(),
                format!("expected `name: value` in {what}"),
            )),
        }
    }
    if errs.is_empty() {
        Ok(out)
    } else {
        Err(errs)
    }
}

fn take(rec: &Record, key: &str) -> Option<(Ident, Vec<TokenTree>, Span)> {
    rec.iter().find(|(k, ..)| k == key).cloned()
}

fn keyword(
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

/// Parses the value of `kinematics:` (the tokens after the colon).
pub fn parse_kinematics(tokens: &[TokenTree], vspan: Span) -> Result<KinDef, Errors> {
    let (stream, span) = match tokens {
        [TokenTree::Group(g)] if g.delimiter() == Delimiter::Brace => (g.stream(), g.span()),
        [] => {
            return Err(Errors::one(Error::new(
                vspan,
                "expected `{ gravity: .., convention: .., links: [..] }`",
            )))
        }
        [first, ..] => {
            return Err(Errors::one(Error::new(
                first.span(),
                "expected `{ gravity: .., convention: .., links: [..] }`",
            )))
        }
    };
    let rec = record(
        stream,
        span,
        &["gravity", "convention", "links"],
        "`kinematics`",
    )?;
    let mut errs = Errors::default();
    let missing = |k: &str, errs: &mut Errors| {
        errs.push(Error::new(
            span,
            format!("`kinematics` is missing the field `{k}`"),
        ));
    };
    let gravity = match take(&rec, "gravity") {
        Some((_, v, s)) => match parse_value(&v, s) {
            Ok(v) => Some(v),
            Err(e) => {
                errs.push(e);
                None
            }
        },
        None => {
            missing("gravity", &mut errs);
            None
        }
    };
    let convention = match take(&rec, "convention") {
        Some((_, v, s)) => {
            match keyword(
                &v,
                &["dh_standard", "dh_modified", "urdf"],
                "a convention",
                s,
            ) {
                Ok((name, sp)) => Some((
                    match name.as_str() {
                        "dh_standard" => Convention::DhStandard,
                        "dh_modified" => Convention::DhModified,
                        _ => Convention::Urdf,
                    },
                    sp,
                )),
                Err(e) => {
                    errs.push(e);
                    None
                }
            }
        }
        None => {
            missing("convention", &mut errs);
            None
        }
    };
    let mut links = None;
    match take(&rec, "links") {
        Some((_, v, s)) => match v.as_slice() {
            [TokenTree::Group(g)] if g.delimiter() == Delimiter::Bracket => {
                let mut list = Vec::new();
                for (piece, end) in split_commas(g.stream().into_iter().collect(), g.span()) {
                    match piece.as_slice() {
                        [TokenTree::Group(lg)] if lg.delimiter() == Delimiter::Brace => {
                            match parse_link(lg.stream(), lg.span(), convention.map(|c| c.0)) {
                                Ok(l) => list.push(l),
                                Err(e) => errs.extend(e),
                            }
                        }
                        [] => errs.push(Error::new(
                            end,
                            "expected a link `{ .. }` before this comma",
                        )),
                        [first, ..] => errs.push(Error::new(
                            first.span(),
                            "expected a link `{ joint: .., mass: .., .. }`",
                        )),
                    }
                }
                links = Some((list, g.span()));
            }
            [first, ..] => errs.push(Error::new(
                first.span(),
                "expected a list of links `[{ .. }, ..]`",
            )),
            [] => errs.push(Error::new(s, "expected a list of links `[{ .. }, ..]`")),
        },
        None => missing("links", &mut errs),
    }
    if !errs.is_empty() {
        return Err(errs);
    }
    match (gravity, convention, links) {
        (Some(gravity), Some(convention), Some(links)) => Ok(KinDef {
            gravity,
            convention,
            links,
            span,
        }),
        _ => Err(Errors::one(Error::new(span, "invalid `kinematics` block"))),
    }
}

fn parse_link(
    stream: TokenStream,
    span: Span,
    conv: Option<Convention>,
) -> Result<LinkDef, Errors> {
    let rec = record(
        stream,
        span,
        &[
            "joint",
            "dh",
            "xyz",
            "rpy",
            "axis",
            "mass",
            "com",
            "inertia",
            "allow_zero_mass",
            "allow_inconsistent_inertia",
        ],
        "a link",
    )?;
    let mut errs = Errors::default();
    let joint = match take(&rec, "joint") {
        Some((_, v, s)) => match keyword(&v, &["revolute", "prismatic"], "a joint type", s) {
            Ok((n, sp)) => Some((
                if n == "revolute" {
                    JointType::Revolute
                } else {
                    JointType::Prismatic
                },
                sp,
            )),
            Err(e) => {
                errs.push(e);
                None
            }
        },
        None => {
            errs.push(Error::new(span, "this link is missing the field `joint`"));
            None
        }
    };
    let value = |k: &str, errs: &mut Errors| -> Option<Value> {
        let (_, v, s) = take(&rec, k)?;
        match parse_value(&v, s) {
            Ok(v) => Some(v),
            Err(e) => {
                errs.push(e);
                None
            }
        }
    };
    let dh = value("dh", &mut errs);
    let xyz = value("xyz", &mut errs);
    let rpy = value("rpy", &mut errs);
    let axis = value("axis", &mut errs);
    let mass = value("mass", &mut errs);
    let com = value("com", &mut errs);
    let inertia = value("inertia", &mut errs);
    let key_span = |k: &str| take(&rec, k).map(|(id, ..)| id.span());
    let mut flag = |k: &str| {
        let (id, v, s) = take(&rec, k)?;
        match keyword(
            &v,
            &["true", "false"],
            &format!("`true` or `false` after `{k}:`"),
            s,
        ) {
            Ok((b, _)) => (b == "true").then(|| id.span()),
            Err(e) => {
                errs.push(e);
                None
            }
        }
    };
    let allow_zero_mass = flag("allow_zero_mass");
    let allow_inconsistent_inertia = flag("allow_inconsistent_inertia");
    match conv {
        Some(Convention::Urdf) => {
            if let Some(s) = key_span("dh") {
                errs.push(Error::new(s, "`dh` belongs to the DH conventions; with `convention: urdf` give `xyz`, `rpy` and `axis`"));
            }
            if key_span("axis").is_none() {
                errs.push(Error::new(
                    span,
                    "this link is missing the field `axis` (URDF convention)",
                ));
            }
        }
        Some(c) => {
            for k in ["xyz", "rpy", "axis"] {
                if let Some(s) = key_span(k) {
                    errs.push(Error::new(
                        s,
                        format!("`{k}` belongs to `convention: urdf`; with `{}` give `dh: [a, alpha, d, theta]`", c.name()),
                    ));
                }
            }
            if key_span("dh").is_none() {
                errs.push(Error::new(
                    span,
                    "this link is missing the field `dh: [a, alpha, d, theta]`",
                ));
            }
        }
        None => {}
    }
    if key_span("mass").is_none() {
        errs.push(Error::new(span, "this link is missing the field `mass`"));
    }
    if !errs.is_empty() {
        return Err(errs);
    }
    match (joint, mass) {
        (Some(joint), Some(mass)) => Ok(LinkDef {
            joint,
            dh,
            xyz,
            rpy,
            axis,
            mass,
            com,
            inertia,
            allow_zero_mass,
            allow_inconsistent_inertia,
            span,
        }),
        _ => Err(Errors::one(Error::new(span, "invalid link"))),
    }
}
