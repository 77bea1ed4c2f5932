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

use proc_macro2::{Delimiter, Span, TokenStream, TokenTree};

use super::expr::Value;
use super::record::{split_commas, Record};
use crate::error::{Error, Errors};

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
    /// `armature: a`: the rotor inertia reflected to the joint (kg m² or
    /// kg), added to M's diagonal; zero when left out.
    pub armature: Option<Value>,
    /// `damping: d`: viscous joint friction (N m s/rad or N s/m), τ = −d q̇;
    /// zero when left out.
    pub damping: Option<Value>,
    /// `friction: f`: Coulomb joint friction (N m or N), τ = −f q̇/√(q̇² + w²)
    /// (a sign function smoothed over `friction_width`); zero when left out.
    pub friction: Option<Value>,
    /// `friction_width: w`: the speed (rad/s or m/s) over which the Coulomb
    /// friction's sign is smoothed; [`DEFAULT_FRICTION_WIDTH`] when left out.
    pub friction_width: Option<Value>,
    /// The braces of the link.
    pub span: Span,
}

/// The smoothing width of the Coulomb friction's sign when a link gives
/// `friction` without `friction_width` (rad/s or m/s).
pub const DEFAULT_FRICTION_WIDTH: &str = "0.5";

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

/// Parses the value of `kinematics:` (the tokens after the colon).
pub fn parse_kinematics(tokens: &[TokenTree], vspan: Span) -> Result<KinDef, Errors> {
    let expected = "expected `{ gravity: .., convention: .., links: [..] }`";
    let (stream, span) = match tokens {
        [TokenTree::Group(g)] if g.delimiter() == Delimiter::Brace => (g.stream(), g.span()),
        [] => return Err(Errors::one(Error::new(vspan, expected))),
        [first, ..] => return Err(Errors::one(Error::new(first.span(), expected))),
    };
    let rec = Record::parse(
        stream.into_iter().collect(),
        span,
        &["gravity", "convention", "links"],
        Some("`kinematics`"),
    )?;
    let mut errs = Errors::default();
    let gravity = rec.value("gravity", true, &mut errs);
    let convention = rec
        .keyword(
            "convention",
            &["dh_standard", "dh_modified", "urdf"],
            "a convention",
            true,
            &mut errs,
        )
        .map(|f| {
            let c = match f.value.0.as_str() {
                "dh_standard" => Convention::DhStandard,
                "dh_modified" => Convention::DhModified,
                _ => Convention::Urdf,
            };
            (c, f.value.1)
        });
    let conv = convention.map(|c| c.0);
    let links = rec.field("links", true, &mut errs, |v, s| link_list(v, s, conv));
    match (gravity, convention, links) {
        (Some(gravity), Some(convention), Some(links)) if errs.is_empty() => Ok(KinDef {
            gravity: gravity.value,
            convention,
            links: links.value,
            span,
        }),
        _ => Err(errs),
    }
}

/// `links: [{ .. }, ..]`
fn link_list(
    v: &[TokenTree],
    s: Span,
    conv: Option<Convention>,
) -> Result<(Vec<LinkDef>, Span), Errors> {
    let expected = "expected a list of links `[{ .. }, ..]`";
    let g = match v {
        [TokenTree::Group(g)] if g.delimiter() == Delimiter::Bracket => g,
        [first, ..] => return Err(Errors::one(Error::new(first.span(), expected))),
        [] => return Err(Errors::one(Error::new(s, expected))),
    };
    let mut errs = Errors::default();
    let mut list = Vec::new();
    for (piece, end) in split_commas(g.stream().into_iter().collect(), g.span()) {
        match piece.as_slice() {
            [TokenTree::Group(lg)] if lg.delimiter() == Delimiter::Brace => {
                match parse_link(lg.stream(), lg.span(), conv) {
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
    errs.or_ok((list, g.span()))
}

const LINK_FIELDS: [&str; 14] = [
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
    "armature",
    "damping",
    "friction",
    "friction_width",
];

fn parse_link(
    stream: TokenStream,
    span: Span,
    conv: Option<Convention>,
) -> Result<LinkDef, Errors> {
    let rec = Record::parse(
        stream.into_iter().collect(),
        span,
        &LINK_FIELDS,
        Some("a link"),
    )?
    .owned_by("this link", span);
    let mut errs = Errors::default();
    let joint = rec
        .keyword(
            "joint",
            &["revolute", "prismatic"],
            "a joint type",
            true,
            &mut errs,
        )
        .map(|f| {
            let t = if f.value.0 == "revolute" {
                JointType::Revolute
            } else {
                JointType::Prismatic
            };
            (t, f.value.1)
        });
    let mut value = |k: &str| rec.value(k, false, &mut errs).map(|f| f.value);
    let (dh, xyz, rpy, axis) = (value("dh"), value("xyz"), value("rpy"), value("axis"));
    let (mass, com, inertia) = (value("mass"), value("com"), value("inertia"));
    let (armature, damping) = (value("armature"), value("damping"));
    let (friction, friction_width) = (value("friction"), value("friction_width"));
    let mut flag = |k: &str| {
        rec.flag(k, &mut errs)
            .and_then(|f| f.value.then(|| f.key.span()))
    };
    let allow_zero_mass = flag("allow_zero_mass");
    let allow_inconsistent_inertia = flag("allow_inconsistent_inertia");
    geometry_fields(&rec, conv, &mut errs);
    if !rec.has("mass") {
        rec.missing("`mass`", &mut errs);
    }
    match (joint, mass) {
        (Some(joint), Some(mass)) if errs.is_empty() => Ok(LinkDef {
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
            armature,
            damping,
            friction,
            friction_width,
            span,
        }),
        _ => Err(errs),
    }
}

/// The geometry fields of a link must be those of the block's convention.
fn geometry_fields(rec: &Record, conv: Option<Convention>, errs: &mut Errors) {
    match conv {
        Some(Convention::Urdf) => {
            if let Some(s) = rec.key_span("dh") {
                errs.push(Error::new(s, "`dh` belongs to the DH conventions; with `convention: urdf` give `xyz`, `rpy` and `axis`"));
            }
            if !rec.has("axis") {
                rec.missing("`axis` (URDF convention)", errs);
            }
        }
        Some(c) => {
            for k in ["xyz", "rpy", "axis"] {
                if let Some(s) = rec.key_span(k) {
                    errs.push(Error::new(
                        s,
                        format!("`{k}` belongs to `convention: urdf`; with `{}` give `dh: [a, alpha, d, theta]`", c.name()),
                    ));
                }
            }
            if !rec.has("dh") {
                rec.missing("`dh: [a, alpha, d, theta]`", errs);
            }
        }
        None => {}
    }
}
