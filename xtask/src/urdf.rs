//! `cargo xtask import-urdf FILE [--tip LINK] [--name NAME] --out arm-models/src/NAME.rs`:
//! an arm file in the arm language (`kinematics` block, `convention: urdf`)
//! from the serial chain of a URDF.
//!
//! - The chain runs from the root link to the tip (`--tip`, or the one link
//!   where the moving joints end when they lie on a single path).
//! - Links attached by fixed joints are merged into the moving body they hang
//!   on (mass, centre of mass, and inertia by the parallel-axis theorem);
//!   fixed joints between two moving joints are folded into the next joint's
//!   origin. Moving joints off the chain (a gripper's fingers) are locked at
//!   zero and merged the same way; the file says which.
//! - Joint origins and axes of any orientation are kept in the URDF frame
//!   convention (`xyz`, `rpy`, `axis`); angles within 1e-9 of a multiple of
//!   π/2 are written exactly (`pi/2`), so the zeros of the rotation are exact.
//! - Every non-zero length, mass, centre-of-mass coordinate and inertia entry
//!   becomes a parameter with the URDF's value as its default (run-time
//!   values: a payload can be changed without regenerating); exact zeros stay
//!   literal zeros, which is what keeps the derived expressions small.
//! - Gravity is −9.81 m/s² along the root frame's z (parameter `g`).

use std::collections::{BTreeSet, HashMap};
use std::f64::consts::FRAC_PI_2;
use std::fmt::Write as _;
use std::path::Path;

use crate::{write_atomic, TaskError};

type M3 = [[f64; 3]; 3];
type V3 = [f64; 3];

#[derive(Clone, Copy)]
struct Tf {
    r: M3,
    p: V3,
}

const I3: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn mm(a: &M3, b: &M3) -> M3 {
    let mut o = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            o[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    o
}

fn mv(a: &M3, v: &V3) -> V3 {
    let mut o = [0.0; 3];
    for i in 0..3 {
        o[i] = (0..3).map(|k| a[i][k] * v[k]).sum();
    }
    o
}

fn transpose(a: &M3) -> M3 {
    let mut o = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            o[i][j] = a[j][i];
        }
    }
    o
}

impl Tf {
    const ID: Tf = Tf { r: I3, p: [0.0; 3] };

    fn compose(&self, b: &Tf) -> Tf {
        let rp = mv(&self.r, &b.p);
        Tf {
            r: mm(&self.r, &b.r),
            p: [rp[0] + self.p[0], rp[1] + self.p[1], rp[2] + self.p[2]],
        }
    }

    fn from_pose(pose: &urdf_rs::Pose) -> Tf {
        Tf {
            r: rpy_matrix(&pose.rpy.0),
            p: pose.xyz.0,
        }
    }
}

/// Rz(y) Ry(p) Rx(r).
fn rpy_matrix(rpy: &V3) -> M3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
    let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
    let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
    mm(&rz, &mm(&ry, &rx))
}

/// Roll, pitch, yaw with R = Rz(y) Ry(p) Rx(r).
fn matrix_rpy(r: &M3) -> V3 {
    let cp = (r[0][0] * r[0][0] + r[1][0] * r[1][0]).sqrt();
    let p = (-r[2][0]).atan2(cp);
    if cp < 1e-12 {
        [(-r[1][2]).atan2(r[1][1]), p, 0.0]
    } else {
        [r[2][1].atan2(r[2][2]), p, r[1][0].atan2(r[0][0])]
    }
}

/// Mass, centre of mass and inertia about the centre of mass, in one frame.
#[derive(Clone, Copy)]
struct Body {
    m: f64,
    c: V3,
    i: M3,
}

impl Body {
    const EMPTY: Body = Body {
        m: 0.0,
        c: [0.0; 3],
        i: [[0.0; 3]; 3],
    };

    /// The link's inertial, seen from a frame in which the link frame is `t`.
    fn from_inertial(inertial: &urdf_rs::Inertial, t: &Tf) -> Body {
        let tin = t.compose(&Tf::from_pose(&inertial.origin));
        let ii = &inertial.inertia;
        let i = [
            [ii.ixx, ii.ixy, ii.ixz],
            [ii.ixy, ii.iyy, ii.iyz],
            [ii.ixz, ii.iyz, ii.izz],
        ];
        Body {
            m: inertial.mass.value,
            c: tin.p,
            i: mm(&tin.r, &mm(&i, &transpose(&tin.r))),
        }
    }

    /// Two rigidly joined bodies as one (parallel-axis theorem).
    fn merge(&self, o: &Body) -> Body {
        let m = self.m + o.m;
        if m == 0.0 {
            return Body::EMPTY;
        }
        let c: V3 = std::array::from_fn(|k| (self.m * self.c[k] + o.m * o.c[k]) / m);
        let mut i = [[0.0; 3]; 3];
        for b in [self, o] {
            let d: V3 = std::array::from_fn(|k| b.c[k] - c[k]);
            let dd: f64 = d.iter().map(|x| x * x).sum();
            for r in 0..3 {
                for s in 0..3 {
                    let delta = if r == s { 1.0 } else { 0.0 };
                    i[r][s] += b.i[r][s] + b.m * (dd * delta - d[r] * d[s]);
                }
            }
        }
        Body { m, c, i }
    }
}

/// 1-based line and column of the first occurrence of `needle` in `text`.
/// A needle `[<tag ]attr="value"` also finds the attribute written with
/// single quotes or with space around its `=` (both are XML): at the
/// attribute, or at the tag when the needle names it.
fn locate(text: &str, needle: &str) -> (usize, usize) {
    if let Some(off) = text.find(needle) {
        return line_col(text, off);
    }
    let Some((head, value)) = needle.strip_suffix('"').and_then(|n| n.split_once("=\"")) else {
        return (1, 1);
    };
    let (tag, attr) = match head.rsplit_once(' ') {
        Some((t, a)) => (Some(t.trim_start_matches('<')), a),
        None => (None, head),
    };
    for (at, full) in xml_tags(text, 0) {
        if tag.is_some_and(|t| tag_name(full) != t) {
            continue;
        }
        if let Some(k) = attribute_offset(full, attr, value) {
            return line_col(text, if tag.is_some() { at } else { at + k });
        }
    }
    (1, 1)
}

/// Offset in `tag` of its attribute `attr` with the value `value`, in
/// either quotes, with or without space around `=`.
fn attribute_offset(tag: &str, attr: &str, value: &str) -> Option<usize> {
    tag.match_indices(attr).find_map(|(k, _)| {
        let before = tag[..k].chars().last()?;
        if !before.is_whitespace() {
            return None;
        }
        let rest = tag[k + attr.len()..]
            .trim_start()
            .strip_prefix('=')?
            .trim_start();
        let q = rest.chars().next().filter(|c| *c == '"' || *c == '\'')?;
        rest[1..].strip_prefix(value)?.starts_with(q).then_some(k)
    })
}

/// The Euclidean norm of `a`, scaled so that it neither overflows nor
/// underflows (an axis of (0, 0, 1e308) has norm 1e308, not inf).
fn norm3(a: [f64; 3]) -> f64 {
    let s = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if s == 0.0 || !s.is_finite() {
        return s;
    }
    s * a.iter().map(|v| (v / s) * (v / s)).sum::<f64>().sqrt()
}

/// 1-based line and column (in bytes) of byte offset `off` of `text`.
fn line_col(text: &str, off: usize) -> (usize, usize) {
    crate::line_col_after(&text.as_bytes()[..off])
}

/// The tags `<…>` of an XML text from byte `from` on, each with its offset
/// (the last one runs to the end of the text when its `>` is missing);
/// comments and CDATA sections are skipped.
fn xml_tags(text: &str, from: usize) -> impl Iterator<Item = (usize, &str)> + '_ {
    let mut i = from;
    std::iter::from_fn(move || loop {
        let at = i + text.get(i..)?.find('<')?;
        let rest = &text[at..];
        if let Some((_, close)) = [("<!--", "-->"), ("<![CDATA[", "]]>")]
            .into_iter()
            .find(|(open, _)| rest.starts_with(open))
        {
            i = at + rest.find(close).map_or(rest.len(), |k| k + close.len());
            continue;
        }
        let end = rest.find('>').map_or(rest.len(), |k| k + 1);
        i = at + end;
        return Some((at, &rest[..end]));
    })
}

/// Elements URDF itself defines as children of `<robot>`; everything else
/// there (`<ros2_control>`, `<gazebo>`, `<transmission>`, a vendor's own)
/// is an extension, skipped with its whole content as urdfdom skips it.
const URDF_ELEMENTS: &[&str] = &["link", "joint", "material"];

/// The element name of a start or end tag (`<vendor:ext a="1">` →
/// `vendor:ext`, `</link>` → `link`).
fn tag_name(tag: &str) -> String {
    tag.trim_start_matches(['<', '/'])
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':' || *c == '-')
        .collect()
}

/// The tags of [`xml_tags`], each with whether it lies inside an extension
/// element of `<robot>` (the extension's own start and end tags included).
fn urdf_tags(text: &str) -> impl Iterator<Item = (usize, &str, bool)> + '_ {
    let mut depth = 0usize;
    // depth at which the current extension element was opened
    let mut extension: Option<usize> = None;
    xml_tags(text, 0).map(move |(at, tag)| {
        let closing = tag.starts_with("</");
        let decl = tag.starts_with("<?") || tag.starts_with("<!");
        let self_closing = tag.ends_with("/>");
        let name = tag_name(tag);
        if decl {
            return (at, tag, extension.is_some());
        }
        if closing {
            depth = depth.saturating_sub(1);
            let inside = extension.is_some();
            if extension == Some(depth) {
                extension = None;
            }
            return (at, tag, inside);
        }
        // a start tag at depth 1 is a child of <robot>
        if extension.is_none() && depth == 1 && !URDF_ELEMENTS.contains(&name.as_str()) {
            extension = Some(depth);
        }
        let inside = extension.is_some();
        if self_closing {
            if extension == Some(depth) {
                extension = None;
            }
        } else {
            depth += 1;
        }
        (at, tag, inside)
    })
}

/// The extension elements of the file (children of `<robot>` that URDF
/// does not define), by name, with the number of each.
pub fn extension_elements(text: &str) -> Vec<(String, usize)> {
    let mut found: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    for (_, tag) in xml_tags(text, 0) {
        if tag.starts_with("<?") || tag.starts_with("<!") {
            continue;
        }
        if tag.starts_with("</") {
            depth = depth.saturating_sub(1);
            continue;
        }
        let name = tag_name(tag);
        if depth == 1 && !URDF_ELEMENTS.contains(&name.as_str()) {
            match found.iter_mut().find(|(n, _)| *n == name) {
                Some((_, k)) => *k += 1,
                None => found.push((name, 1)),
            }
        }
        if !tag.ends_with("/>") {
            depth += 1;
        }
    }
    found
}

/// `text` with every element named in `names` (start tag to matching end
/// tag, or a self-closing tag) replaced by spaces, line breaks kept, so
/// every other byte keeps its offset, line and column.
fn blank_elements(text: &str, names: &[&str]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    // (offset of the start tag, name, nesting depth of that name)
    let mut open: Option<(usize, String, usize)> = None;
    for (at, tag) in xml_tags(text, 0) {
        if tag.starts_with("<?") || tag.starts_with("<!") {
            continue;
        }
        let name = tag_name(tag);
        let closing = tag.starts_with("</");
        match &mut open {
            None if !closing && names.contains(&name.as_str()) => {
                if tag.ends_with("/>") {
                    blank(&mut bytes, at, at + tag.len());
                } else {
                    open = Some((at, name, 1));
                }
            }
            Some((start, n, depth)) if *n == name => {
                if closing {
                    *depth -= 1;
                    if *depth == 0 {
                        let start = *start;
                        open = None;
                        blank(&mut bytes, start, at + tag.len());
                    }
                } else if !tag.ends_with("/>") {
                    *depth += 1;
                }
            }
            _ => {}
        }
    }
    fn blank(bytes: &mut [u8], from: usize, to: usize) {
        let to = to.min(bytes.len());
        for b in &mut bytes[from..to] {
            if *b != b'\n' && *b != b'\r' {
                *b = b' ';
            }
        }
    }
    // A blanked range starts at `<` and ends after `>`, so every multi-byte
    // character is blanked whole or not at all: the bytes stay UTF-8.
    String::from_utf8(bytes).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned())
}

/// Bad input at the first place `needle` stands in the text.
fn bad(file: &str, text: &str, needle: &str, msg: String) -> TaskError {
    bad_at(file, locate(text, needle), msg)
}

/// Bad input at a 1-based line and column: `file:line:col: message`.
fn bad_at(file: &str, (l, c): (usize, usize), msg: impl std::fmt::Display) -> TaskError {
    TaskError::BadInput(format!("{file}:{l}:{c}: {msg}"))
}

/// Deepest element nesting accepted (a URDF needs about 5); the XML parser
/// recurses per level.
const MAX_XML_DEPTH: usize = 64;

/// The first nesting problem of the XML text, located: an element nested
/// deeper than [`MAX_XML_DEPTH`], a closing tag that does not match the open
/// element, or an element never closed (the XML parser says these without a
/// position).
fn xml_structure_error(text: &str) -> Option<(usize, usize, String)> {
    let pos = |at: usize| line_col(text, at);
    if let Some((at, msg)) = xml_lexical_error(text) {
        let (l, c) = pos(at);
        return Some((l, c, msg));
    }
    let mut stack: Vec<(String, usize)> = Vec::new();
    // where the root element ended, once it has
    let mut root_end: Option<usize> = None;
    for (at, tag) in xml_tags(text, 0) {
        let name: String = tag
            .trim_start_matches(['<', '/'])
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '>' && *c != '/')
            .collect();
        if tag.starts_with("<?xml") && !text[..at].trim_start_matches('\u{feff}').trim().is_empty()
        {
            let (l, c) = pos(at);
            return Some((
                l,
                c,
                "an XML declaration after the start of the file (a second one, or text before it)"
                    .into(),
            ));
        }
        let element = !(tag.starts_with("</") || tag.starts_with("<?") || tag.starts_with("<!"));
        if element && root_end.is_some() {
            let (l, c) = pos(at);
            return Some((
                l,
                c,
                format!("`<{name}>` after the root element ends: a URDF is one `<robot>` element"),
            ));
        }
        if tag.starts_with("</") {
            match stack.pop() {
                Some((open, _)) if open == name => {
                    if stack.is_empty() {
                        root_end = Some(at + tag.len());
                    }
                }
                Some((open, o)) => {
                    let (l, c) = pos(at);
                    let (ol, oc) = pos(o);
                    return Some((l, c, format!("`</{name}>` closes `<{open}>` (opened at {ol}:{oc}); the elements are not properly nested")));
                }
                None => {
                    let (l, c) = pos(at);
                    return Some((l, c, format!("`</{name}>` closes no open element")));
                }
            }
        } else if element && tag.ends_with("/>") && stack.is_empty() {
            root_end = Some(at + tag.len());
        } else if !(tag.starts_with("<?") || tag.starts_with("<!") || tag.ends_with("/>")) {
            stack.push((name, at));
            if stack.len() > MAX_XML_DEPTH {
                let (l, c) = pos(at);
                return Some((
                    l,
                    c,
                    format!("XML elements nested deeper than {MAX_XML_DEPTH} levels"),
                ));
            }
        }
    }
    if let Some((open, o)) = stack.pop() {
        let (l, c) = pos(o);
        return Some((
            l,
            c,
            format!("`<{open}>` is never closed (is the file truncated?)"),
        ));
    }
    // text after the root element (comments and processing instructions
    // may follow it)
    let end = root_end?;
    let mut rest = &text[end..];
    loop {
        rest = rest.trim_start();
        let close = if rest.starts_with("<!--") {
            "-->"
        } else if rest.starts_with("<?") {
            "?>"
        } else if rest.is_empty() {
            return None;
        } else {
            let (l, c) = pos(text.len() - rest.len());
            return Some((
                l,
                c,
                "text after the root element ends: a URDF is one `<robot>` element".into(),
            ));
        };
        match rest.find(close) {
            Some(k) => rest = &rest[k + close.len()..],
            None => {
                let (l, c) = pos(text.len() - rest.len());
                return Some((l, c, format!("this is never closed by `{close}`")));
            }
        }
    }
}

/// The first lexical error of the XML text, at its byte offset: a
/// character XML does not allow (a control character, raw or as a
/// character reference like `&#0;`), or a comment, CDATA section or
/// processing instruction that is never closed. The parsers report these
/// at a position in urdf-rs's re-serialised text, or as an element never
/// closed.
fn xml_lexical_error(text: &str) -> Option<(usize, String)> {
    let allowed = |c: char| {
        matches!(c, '\t' | '\n' | '\r') || (c >= ' ' && c != '\u{fffe}' && c != '\u{ffff}')
    };
    if let Some((at, c)) = text.char_indices().find(|&(_, c)| !allowed(c)) {
        return Some((
            at,
            format!("the character {} is not allowed in XML", c.escape_unicode()),
        ));
    }
    let mut i = 0;
    'scan: while let Some(k) = text[i..].find(['<', '&']) {
        let at = i + k;
        let rest = &text[at..];
        i = at + 1;
        if rest.starts_with('<') {
            for (open, close, what) in [
                ("<!--", "-->", "comment"),
                ("<![CDATA[", "]]>", "CDATA section"),
                ("<?", "?>", "processing instruction"),
            ] {
                if let Some(body) = rest.strip_prefix(open) {
                    let Some(e) = body.find(close) else {
                        return Some((at, format!("this {what} is never closed by `{close}`")));
                    };
                    i = at + open.len() + e + close.len();
                    continue 'scan;
                }
            }
        } else if let Some(r) = rest.strip_prefix("&#") {
            let body = &r[..r.find(';').unwrap_or(0)];
            let code = match body.strip_prefix('x') {
                Some(h) => u32::from_str_radix(h, 16).ok(),
                None => body.parse::<u32>().ok(),
            };
            if !code.and_then(char::from_u32).is_some_and(allowed) || body.is_empty() {
                return Some((
                    at,
                    format!(
                        "`&#{};` is not a character XML allows (a control character, or not a number)",
                        body.escape_debug()
                    ),
                ));
            }
        }
    }
    None
}

/// Where a parse error without a position lies: the first top-level element
/// of `<robot>` that fails to parse on its own (urdf-rs does not check
/// references between elements, so each parses alone when it is well formed).
fn failing_element(text: &str) -> Option<(usize, usize)> {
    let body_start = text.find("<robot")?;
    let open_end = body_start + text[body_start..].find('>')? + 1;
    let mut depth = 0usize;
    let mut start = None;
    for (at, tag) in xml_tags(text, open_end) {
        if tag.starts_with("</") {
            if depth == 0 {
                break; // </robot>
            }
            depth -= 1;
        } else if !(tag.starts_with("<?") || tag.starts_with("<!")) {
            if depth == 0 {
                start = Some(at);
            }
            if !tag.ends_with("/>") {
                depth += 1;
            }
        }
        if depth == 0 {
            if let Some(st) = start.take() {
                let doc = format!(
                    "<robot name=\"probe\">{}</robot>",
                    &text[st..at + tag.len()]
                );
                if urdf_rs::read_from_string(&doc).is_err() {
                    return Some(line_col(text, st));
                }
            }
        }
    }
    None
}

/// The first element of the URDF's serial-chain vocabulary that lacks an
/// attribute urdf-rs requires (its own message carries no location), or a
/// file that ends before `</robot>`.
fn missing_attribute(text: &str) -> Option<(usize, usize, String)> {
    const REQUIRED: &[(&str, &[&str])] = &[
        ("robot", &["name"]),
        ("link", &["name"]),
        ("joint", &["name", "type"]),
        ("parent", &["link"]),
        ("child", &["link"]),
        ("mass", &["value"]),
        ("inertia", &["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]),
    ];
    let pos = |at: usize| line_col(text, at);
    for (at, full, extension) in urdf_tags(text) {
        if extension {
            continue;
        }
        // the tag without its `<` and `>`
        let tag = full.strip_prefix('<').unwrap_or(full);
        let tag = tag.strip_suffix('>').unwrap_or(tag);
        let name: String = tag
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // numeric attributes: urdf-rs reports a bad number without a location
        // (the position only for an error: computing it for every tag made
        // a file of many links quadratic)
        if let Some(msg) = numeric_attribute_problem(tag, &name) {
            let (l, c) = pos(at);
            return Some((l, c, msg));
        }
        if name == "origin" {
            if let Some(msg) = quaternion_problem(tag) {
                let (l, c) = pos(at);
                return Some((l, c, msg));
            }
        }
        let children: &[&str] = match name.as_str() {
            "inertial" => &["mass", "inertia"],
            "joint" => &["parent", "child"],
            _ => &[],
        };
        if !children.is_empty() && !tag.ends_with('/') {
            let body = &text[at + full.len()..];
            let close = format!("</{name}>");
            let body = &body[..body.find(&close).unwrap_or(body.len())];
            for child in children {
                if !body.contains(&format!("<{child}")) {
                    let (l, c) = pos(at);
                    return Some((l, c, format!("<{name}> lacks its <{child}> element")));
                }
            }
        }
        if let Some((_, attrs)) = REQUIRED.iter().find(|(t, _)| *t == name) {
            for a in attrs.iter() {
                let present = attribute_start(tag, a).is_some();
                if !present {
                    let (l, c) = pos(at);
                    return Some((l, c, format!("<{name}> lacks the attribute `{a}`")));
                }
            }
        }
    }
    if !text.contains("<robot") {
        let (l, c) = pos(text.len());
        return Some((l, c, "no <robot> element in the file".into()));
    }
    if !text.contains("</robot>") && !text.trim_end().ends_with("/>") {
        let (l, c) = pos(text.len());
        return Some((l, c, "the file ends before `</robot>` (truncated?)".into()));
    }
    None
}

/// A numeric attribute of the tag `tag` (element `name`) with the wrong
/// count of numbers or a word that is not one.
fn numeric_attribute_problem(tag: &str, name: &str) -> Option<String> {
    for key in [
        "xyz",
        "rpy",
        "value",
        "ixx",
        "ixy",
        "ixz",
        "iyy",
        "iyz",
        "izz",
        "lower",
        "upper",
        "effort",
        "velocity",
        "quat_xyzw",
    ] {
        let Some(k) = attribute_start(tag, key) else {
            continue;
        };
        if key == "value" && name != "mass" {
            continue;
        }
        let v = tag[k + key.len()..].trim_start();
        let v = v.strip_prefix('=').unwrap_or(v).trim_start();
        let q = v.chars().next().unwrap_or('"');
        let inner = v
            .get(q.len_utf8()..)
            .and_then(|r| r.split(q).next())
            .unwrap_or("");
        let words: Vec<&str> = inner.split_whitespace().collect();
        let want = match key {
            "xyz" | "rpy" => 3,
            "quat_xyzw" => 4,
            _ => 1,
        };
        if words.len() != want {
            return Some(format!(
                "<{name}> attribute `{key}` needs {want} number(s), found {}",
                words.len()
            ));
        }
        if let Some(w) = words.iter().find(|w| w.parse::<f64>().is_err()) {
            return Some(format!(
                "<{name}> attribute `{key}`: `{}` is not a number",
                w.escape_debug()
            ));
        }
    }
    None
}

/// What is wrong with an `<origin>`'s URDF 1.1 `quat_xyzw` (its four
/// numbers already checked): given together with `rpy`, or not a rotation
/// (zero, or not finite). urdf-rs would turn either silently into the
/// identity. A non-unit quaternion is normalised, as urdfdom does.
fn quaternion_problem(tag: &str) -> Option<String> {
    let value = |key: &str| {
        let k = attribute_start(tag, key)?;
        let v = tag[k + key.len()..]
            .trim_start()
            .strip_prefix('=')?
            .trim_start();
        let q = v.chars().next()?;
        v.get(1..)?.split(q).next()
    };
    let quat = value("quat_xyzw")?;
    if value("rpy").is_some() {
        return Some("<origin> has both `rpy` and `quat_xyzw`; give one orientation".into());
    }
    let q: Vec<f64> = quat
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    let s = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !q.iter().all(|v| v.is_finite()) || s == 0.0 {
        return Some(format!(
            "<origin> `quat_xyzw=\"{}\"` is not a rotation (a quaternion must be finite and non-zero)",
            quat.escape_debug()
        ));
    }
    None
}

/// Offset in `tag` of the attribute `key` (preceded by white space).
fn attribute_start(tag: &str, key: &str) -> Option<usize> {
    tag.match_indices(key).map(|(k, _)| k).find(|&k| {
        tag[..k].ends_with(char::is_whitespace)
            && tag[k + key.len()..].trim_start().starts_with('=')
    })
}

/// Whether a URDF name can appear in the arm file (in comments and docs)
/// as it is: letters, digits and `_ - . / :` only, at most 128 characters.
fn safe_name(n: &str) -> bool {
    !n.is_empty()
        && n.len() <= 128
        && n.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./:".contains(c))
}

/// 1-based line and column of the `k`-th (0-based) match of `pred` among
/// the start tags named `tag` (`<joint` …), or 1:1.
fn nth_tag(text: &str, tag: &str, k: usize, pred: impl Fn(&str) -> bool) -> (usize, usize) {
    let mut seen = 0;
    for (at, full, extension) in urdf_tags(text) {
        if extension || !full.starts_with(tag) {
            continue;
        }
        let rest = &full[tag.len()..];
        let rest = rest.strip_suffix('>').unwrap_or(rest);
        if rest.starts_with(|c: char| c.is_whitespace()) && pred(rest) {
            if seen == k {
                return line_col(text, at);
            }
            seen += 1;
        }
    }
    (1, 1)
}

/// Most links a URDF may have.
const MAX_LINKS: usize = 2000;

/// Names, uniqueness, numbers and the tree structure of a parsed URDF, each
/// refused at its element's line: unsafe or repeated names, non-finite
/// numbers, a joint whose parent is its child, a link that is the child of
/// two joints, and cycles (which would otherwise loop forever).
fn check_structure(robot: &urdf_rs::Robot, file: &str, text: &str) -> Result<(), TaskError> {
    let at = |lc: (usize, usize), msg: String| bad_at(file, lc, msg);
    let joint_tag = |k: usize| joint_tag(text, k);
    let link_tag = |k: usize| nth_tag(text, "<link", k, |_| true);
    // the walks over the tree are not linear in its size; a robot
    // description has a few hundred links at most
    if robot.links.len() > MAX_LINKS {
        return Err(at(
            link_tag(MAX_LINKS),
            format!(
                "the URDF has {} links; at most {MAX_LINKS} are read (a robot's description has a few hundred)",
                robot.links.len()
            ),
        ));
    }
    if !safe_name(&robot.name) {
        return Err(at(
            nth_tag(text, "<robot", 0, |_| true),
            format!(
                "robot name {:?}: names may hold only letters, digits and `_ - . / :`",
                robot.name
            ),
        ));
    }
    // names: safe to print into the arm file, and unique
    let names = |kind: &str, names: Vec<&str>, tag: &dyn Fn(usize) -> (usize, usize)| {
        let mut seen: HashMap<&str, usize> = HashMap::new();
        for (k, n) in names.into_iter().enumerate() {
            if !safe_name(n) {
                return Err(at(
                    tag(k),
                    format!(
                        "{kind} name {n:?}: names may hold only letters, digits and `_ - . / :`"
                    ),
                ));
            }
            if let Some(first) = seen.insert(n, k) {
                let (l1, _) = tag(first);
                return Err(at(
                    tag(k),
                    format!("{kind} `{n}` is declared twice (also on line {l1})"),
                ));
            }
        }
        Ok(())
    };
    names(
        "link",
        robot.links.iter().map(|l| l.name.as_str()).collect(),
        &link_tag,
    )?;
    names(
        "joint",
        robot.joints.iter().map(|j| j.name.as_str()).collect(),
        &joint_tag,
    )?;
    let parent_of = check_joint_tree(robot, file, text)?;
    // every link reaches the root in at most as many steps as there are joints
    for l in &robot.links {
        let mut cur = l.name.as_str();
        for _ in 0..=robot.joints.len() {
            match parent_of.get(cur) {
                Some(&k) => cur = robot.joints[k].parent.link.as_str(),
                None => break,
            }
        }
        if let Some(&k) = parent_of.get(cur) {
            return Err(at(
                joint_tag(k),
                format!(
                    "the joints form a cycle through joint `{}` (link `{cur}` is its own ancestor)",
                    robot.joints[k].name
                ),
            ));
        }
    }
    Ok(())
}

/// The joint tag of joint `k` (transmissions hold `<joint name=..>`
/// elements too; the chain's have a type).
fn joint_tag(text: &str, k: usize) -> (usize, usize) {
    nth_tag(text, "<joint", k, |t| t.contains("type="))
}

/// Link `k`'s `<inertial>`: finite and a non-negative mass (else `Err`),
/// and `Ok(Some(why))` when its inertia tensor is not a rigid body's.
/// Checked for the links that move with the chain (merged into a moving
/// body); links fixed to the base never enter the dynamics.
fn check_inertial(
    robot: &urdf_rs::Robot,
    k: usize,
    file: &str,
    text: &str,
) -> Result<Option<String>, TaskError> {
    let at = |lc: (usize, usize), msg: String| bad_at(file, lc, msg);
    let link_tag = |k: usize| nth_tag(text, "<link", k, |_| true);
    let l = &robot.links[k];
    let i = &l.inertial;
    let nums = [
        i.mass.value,
        i.inertia.ixx,
        i.inertia.ixy,
        i.inertia.ixz,
        i.inertia.iyy,
        i.inertia.iyz,
        i.inertia.izz,
    ]
    .into_iter()
    .chain(i.origin.xyz.0)
    .chain(i.origin.rpy.0);
    if nums.into_iter().any(|v| !v.is_finite()) {
        return Err(at(link_tag(k), format!("link `{}`: its <inertial> has a number that is not finite (NaN, inf, or beyond ±1.8e308)", l.name)));
    }
    if i.mass.value < 0.0 {
        return Err(at(
            link_tag(k),
            format!("link `{}`: its mass is negative ({})", l.name, i.mass.value),
        ));
    }
    let t = [
        [i.inertia.ixx, i.inertia.ixy, i.inertia.ixz],
        [i.inertia.ixy, i.inertia.iyy, i.inertia.iyz],
        [i.inertia.ixz, i.inertia.iyz, i.inertia.izz],
    ];
    // A component's inertia tensor that is not a rigid body's is judged
    // with the body it is merged into (see `Chain::bodies`).
    Ok(riccati_core::model::inertia_problem(t).map(|why| format!("link `{}`: {why}", l.name)))
}

/// Every joint: finite numbers, a non-zero axis when it moves, distinct
/// parent and child, one parent per link. Returns each child link's joint.
fn check_joint_tree<'r>(
    robot: &'r urdf_rs::Robot,
    file: &str,
    text: &str,
) -> Result<HashMap<&'r str, usize>, TaskError> {
    let at = |lc: (usize, usize), msg: String| bad_at(file, lc, msg);
    let joint_tag = |k: usize| joint_tag(text, k);
    let mut parent_of: HashMap<&str, usize> = HashMap::new();
    for (k, j) in robot.joints.iter().enumerate() {
        let nums = j
            .origin
            .xyz
            .0
            .into_iter()
            .chain(j.origin.rpy.0)
            .chain(j.axis.xyz.0);
        if nums.into_iter().any(|v| !v.is_finite()) {
            return Err(at(joint_tag(k), format!("joint `{}`: its <origin> or <axis> has a number that is not finite (NaN, inf, or beyond ±1.8e308)", j.name)));
        }
        if is_moving(&j.joint_type) {
            let norm = norm3(j.axis.xyz.0);
            if norm < 1e-12 {
                return Err(at(
                    joint_tag(k),
                    format!("joint `{}`: its <axis> is zero", j.name),
                ));
            }
        }
        if j.parent.link == j.child.link {
            return Err(at(
                joint_tag(k),
                format!(
                    "joint `{}`: its parent and child are the same link `{}`",
                    j.name, j.child.link
                ),
            ));
        }
        if let Some(first) = parent_of.insert(j.child.link.as_str(), k) {
            let (l1, _) = joint_tag(first);
            return Err(at(
                joint_tag(k),
                format!(
                    "link `{}` is the child of two joints, `{}` (line {l1}) and `{}`; a serial chain is a tree",
                    j.child.link, robot.joints[first].name, j.name
                ),
            ));
        }
    }
    Ok(parent_of)
}

fn is_moving(t: &urdf_rs::JointType) -> bool {
    matches!(
        t,
        urdf_rs::JointType::Revolute
            | urdf_rs::JointType::Continuous
            | urdf_rs::JointType::Prismatic
    )
}

/// Angles within this of a multiple of π/2 are written exactly by default.
pub const SNAP_TOL: f64 = 1e-9;

/// How the angles of an import were snapped.
#[derive(Clone, Copy, Debug, Default)]
pub struct Snapping {
    /// angles written as exact multiples of π/2
    pub snapped: usize,
    /// the largest change that made, rad
    pub largest_change: f64,
    /// angles within 1e-3 of a multiple of π/2 but outside the tolerance
    /// (they stay run-time parameters, which costs operations)
    pub near_misses: usize,
}

/// An angle as arm-language text: a multiple of π/2 when within `tol` of
/// one (exact), else the number.
fn angle_text(a: f64, tol: f64, stats: &mut Snapping) -> (String, bool) {
    let k = (a / FRAC_PI_2).round();
    let off = (a - k * FRAC_PI_2).abs();
    if off >= tol && off < 1e-3 {
        stats.near_misses += 1;
    }
    if off < tol {
        if off > 0.0 {
            stats.snapped += 1;
            stats.largest_change = stats.largest_change.max(off);
        }
        let t = match k as i64 {
            0 => "0".to_string(),
            1 => "pi/2".to_string(),
            -1 => "-pi/2".to_string(),
            2 => "pi".to_string(),
            -2 => "-pi".to_string(),
            k if k % 2 == 0 => format!("{}*pi", k / 2),
            k => format!("{k}*pi/2"),
        };
        (t, true)
    } else {
        (format!("{a:?}"), false)
    }
}

struct Params {
    list: Vec<(String, f64)>,
}

impl Params {
    /// A new parameter holding `v` ([`tidy`]), even when it is zero: for the
    /// payload body, whose mass, centre of mass and inertia change at run time.
    fn kept(&mut self, name: String, v: f64) -> String {
        self.list.push((name.clone(), tidy(v)));
        name
    }

    /// `0` for an exact zero, else a new parameter holding `v` ([`tidy`]).
    fn value(&mut self, name: String, v: f64) -> String {
        if v == 0.0 {
            "0".into()
        } else {
            self.list.push((name.clone(), tidy(v)));
            name
        }
    }
}

/// What an import produced (for the command's summary).
pub struct Imported {
    /// how the angles were snapped to multiples of π/2
    pub snapping: Snapping,
    /// The arm file's text.
    pub text: String,
    /// The URDF names of the chain's moving joints.
    pub joints: Vec<String>,
    /// Moving joints off the chain, locked at zero.
    pub locked: Vec<String>,
    /// Links that do not move with the chain (fixed to the base), ignored.
    pub ignored: Vec<String>,
    /// Extension elements skipped, by name, with their number.
    pub extensions: Vec<(String, usize)>,
    /// Chain joints whose `<dynamics>` has a Coulomb friction (modelled,
    /// smoothed; a note on stderr says how).
    pub friction: Vec<(String, f64)>,
    /// Other notes for stderr (a merged component that is not a rigid body
    /// on its own).
    pub notes: Vec<String>,
}

/// Builds the arm file for `file`'s chain (nothing is written).
pub fn import(urdf_path: &Path, tip: Option<&str>, name: &str) -> Result<Imported, TaskError> {
    let options = ImportOptions {
        tip: tip.map(str::to_string),
        ..ImportOptions::default()
    };
    import_with(urdf_path, name, &options)
}

/// The options of an import (the command's flags).
#[derive(Clone, Debug, PartialEq)]
pub struct ImportOptions {
    /// `--tip LINK`
    pub tip: Option<String>,
    /// `--snap-tol RAD`: angles this near a multiple of π/2 are written exactly
    pub snap_tol: f64,
    /// `--armature a1,a2,..` (one value for every joint, or one per joint)
    pub armature: Option<Vec<f64>>,
    /// `--gravity gx,gy,gz`: the gravity vector in the root frame (a wall-
    /// or ceiling-mounted arm), written as the parameters `gx`, `gy`, `gz`;
    /// without it gravity is `[0, 0, -g]` with the parameter `g`
    pub gravity: Option<[f64; 3]>,
    /// `--payload LINK`: the body (moved by a chain joint) that LINK is part
    /// of keeps its mass, centre of mass and inertia as parameters, zeros
    /// included (default: the last body)
    pub payload: Option<String>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            tip: None,
            snap_tol: SNAP_TOL,
            armature: None,
            gravity: None,
            payload: None,
        }
    }
}

impl ImportOptions {
    /// The flags as the arm file's header records them (only those given).
    fn flags(&self) -> String {
        let mut out = String::new();
        if let Some(t) = &self.tip {
            let _ = write!(out, " --tip {t}");
        }
        if self.snap_tol != SNAP_TOL {
            let _ = write!(out, " --snap-tol {:e}", self.snap_tol);
        }
        if let Some(a) = &self.armature {
            let v: Vec<String> = a.iter().map(|x| format!("{x}")).collect();
            let _ = write!(out, " --armature {}", v.join(","));
        }
        if let Some(p) = &self.payload {
            let _ = write!(out, " --payload {p}");
        }
        if let Some(g) = &self.gravity {
            let v: Vec<String> = g.iter().map(|x| format!("{x}")).collect();
            let _ = write!(out, " --gravity {}", v.join(","));
        }
        out
    }
}

/// [`import`] with every option.
pub fn import_with(
    urdf_path: &Path,
    name: &str,
    options: &ImportOptions,
) -> Result<Imported, TaskError> {
    let tip = options.tip.as_deref();
    let snap_tol = options.snap_tol;
    let mut snapping = Snapping::default();
    let file = urdf_path.display().to_string();
    let (text, robot) = read_urdf(urdf_path, &file)?;
    check_joints(&robot, &file, &text)?;
    let chain = Chain::find(&robot, tip, &file, &text)?;
    // a mimic joint depends on another: on the chain it is not a degree of
    // freedom of its own (off the chain it is locked like any other)
    if let Some(j) = chain.moving.iter().find(|j| j.mimic.is_some()) {
        let m = j.mimic.as_ref().map_or("", |m| m.joint.as_str());
        return Err(bad(
            &file,
            &text,
            &format!("name=\"{}\"", j.name),
            format!(
                "joint `{}` on the chain mimics joint `{m}` (<mimic>): a dependent joint is not a degree of freedom of its own, and dependent joints are not modelled; end the chain before it with --tip",
                j.name
            ),
        ));
    }
    let (bodies, merged_names, locked, notes) = chain.bodies(&robot, &file, &text)?;
    let moved: BTreeSet<&str> = merged_names.iter().flatten().map(String::as_str).collect();
    let ignored: Vec<String> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !moved.contains(l))
        .map(str::to_string)
        .collect();
    let origins = chain.origins();
    let mut params = Params { list: Vec::new() };
    let armature = match &options.armature {
        None => Vec::new(),
        Some(a) if a.len() == 1 => vec![a[0]; chain.moving.len()],
        Some(a) if a.len() == chain.moving.len() => a.clone(),
        Some(a) => {
            return Err(TaskError::BadInput(format!(
                "import-urdf: --armature has {} value(s); the chain has {} moving joints ({}): give one value for all or one per joint",
                a.len(),
                chain.moving.len(),
                chain.moving.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ")
            )))
        }
    };
    // the body that keeps all its inertial data as parameters (the payload's)
    let payload = match &options.payload {
        None => chain.moving.len() - 1,
        Some(link) => merged_names
            .iter()
            .position(|names| names.iter().any(|n| n == link))
            .ok_or_else(|| {
                let moving: Vec<&str> = merged_names.iter().flatten().map(String::as_str).collect();
                TaskError::BadInput(format!(
                    "import-urdf: --payload `{link}` is not a link that moves with the chain of {file}; those are {}",
                    moving.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
                ))
            })?,
    };
    let links_text = chain.links_text(
        payload,
        &armature,
        &bodies,
        &merged_names,
        &origins,
        &mut params,
        snap_tol,
        &mut snapping,
        &file,
        &text,
    )?;
    let urdf_names: Vec<String> = chain.moving.iter().map(|j| j.name.clone()).collect();
    let source = urdf_path
        .file_name()
        .map_or(file.clone(), |f| f.to_string_lossy().to_string());
    let out = arm_text(
        &robot,
        &chain,
        name,
        &source,
        &options.flags(),
        &params,
        &links_text,
        &locked,
        options.gravity,
    );
    let out = with_bandwidth_r(out, &chain, &file, &text)?;
    Ok(Imported {
        text: out,
        joints: urdf_names,
        locked,
        ignored,
        extensions: extension_elements(&text),
        friction: chain
            .moving
            .iter()
            .filter_map(|j| {
                let f = j.dynamics.as_ref().map_or(0.0, |d| d.friction);
                (f != 0.0).then(|| (j.name.clone(), f))
            })
            .collect(),
        notes,
        snapping,
    })
}

/// The URDF's text, checked as text (UTF-8, XML structure, required
/// attributes) before urdf-rs parses it, and the parsed robot.
fn read_urdf(urdf_path: &Path, file: &str) -> Result<(String, urdf_rs::Robot), TaskError> {
    let bytes = crate::read_bounded(urdf_path, file)?;
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let b = e.as_bytes();
            let (line, col) = crate::line_col_after(&b[..e.utf8_error().valid_up_to()]);
            let hint = if b.starts_with(&[0xff, 0xfe]) || b.starts_with(&[0xfe, 0xff]) {
                " (it looks like UTF-16)"
            } else {
                ""
            };
            return Err(TaskError::BadInput(format!(
                "{file}:{line}:{col}: the URDF is not UTF-8 text{hint}; save it as UTF-8"
            )));
        }
    };
    if let Some((l, c, msg)) = xml_structure_error(&text) {
        return Err(bad_at(file, (l, c), msg));
    }
    // What a link looks like and how it collides does not enter the
    // dynamics: <visual> and <collision> are blanked (same offsets, so
    // positions stay right) before the attribute check and the parse, so a
    // `<texture/>` without a file name (iCub) or an exotic geometry cannot
    // refuse a file whose dynamics are fine.
    let parsed = blank_elements(&text, &["visual", "collision"]);
    if let Some((l, c, msg)) = missing_attribute(&parsed) {
        return Err(bad_at(file, (l, c), msg));
    }
    let robot = urdf_rs::read_from_string(&parsed).map_err(|e| {
        let msg = e.to_string();
        // The XML parsers say "Line: L, Column: C" (0- or 1-based by parser); point there.
        let num = |key: &str| -> Option<usize> {
            let rest = &msg[msg.find(key)? + key.len()..];
            rest.trim_start()
                .split(|c: char| !c.is_ascii_digit())
                .next()?
                .parse()
                .ok()
        };
        // "Syntax: L:C ..." (xml parser) or "Line: L, Column: C"
        let syntax = msg.find("Syntax: ").and_then(|k| {
            let rest = &msg[k + 8..];
            let mut it = rest
                .split(|c: char| !c.is_ascii_digit())
                .filter(|w| !w.is_empty());
            Some((
                it.next()?.parse::<usize>().ok()?,
                it.next()?.parse::<usize>().ok()?,
            ))
        });
        let (l, c) = syntax
            .or_else(|| Some((num("Line:")?.max(1), num("Column:")?.max(1))))
            .or_else(|| failing_element(&text))
            .unwrap_or((1, 1));
        bad_at(
            file,
            (l, c),
            format!("malformed URDF: {}", msg.replace(['\n', '\r'], " ")),
        )
    })?;
    if robot.links.is_empty() {
        return Err(bad(file, &text, "<robot", "the URDF has no links".into()));
    }
    Ok((text, robot))
}

/// Joint kinds a serial arm can have, the tree structure, and that every
/// joint names existing links.
fn check_joints(robot: &urdf_rs::Robot, file: &str, text: &str) -> Result<(), TaskError> {
    for j in &robot.joints {
        let kind = match j.joint_type {
            urdf_rs::JointType::Floating => Some("floating"),
            urdf_rs::JointType::Planar => Some("planar"),
            urdf_rs::JointType::Spherical => Some("spherical"),
            _ => None,
        };
        if let Some(kind) = kind {
            return Err(bad(
                file,
                text,
                &format!("name=\"{}\"", j.name),
                format!(
                    "joint `{}` is {kind}; only revolute, continuous, prismatic and fixed joints make a serial arm",
                    j.name
                ),
            ));
        }
    }
    check_structure(robot, file, text)?;
    let link_names: BTreeSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    for j in &robot.joints {
        for l in [&j.parent.link, &j.child.link] {
            if !link_names.contains(l.as_str()) {
                return Err(bad(
                    file,
                    text,
                    &format!("name=\"{}\"", j.name),
                    format!("joint `{}` refers to the unknown link {l:?}", j.name),
                ));
            }
        }
    }
    Ok(())
}

/// The serial chain root → tip: the joints on the path, and the moving ones.
struct Chain<'r> {
    root: &'r str,
    tip: String,
    path: Vec<&'r urdf_rs::Joint>,
    moving: Vec<&'r urdf_rs::Joint>,
    children: HashMap<&'r str, Vec<&'r urdf_rs::Joint>>,
}

impl<'r> Chain<'r> {
    /// The chain to `tip`, or to the unique tip of the moving joints.
    fn find(
        robot: &'r urdf_rs::Robot,
        tip: Option<&str>,
        file: &str,
        text: &str,
    ) -> Result<Chain<'r>, TaskError> {
        let link_names: BTreeSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        let by_child: HashMap<&str, &urdf_rs::Joint> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &robot.joints {
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !by_child.contains_key(l))
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            _ => {
                // point at the second root: the first link that nothing attaches
                let (l, c) = roots
                    .get(1)
                    .map_or((1, 1), |r| locate(text, &format!("name=\"{r}\"")));
                return Err(bad_at(file, (l, c), format!(
                    "the links do not form one tree (roots: {}); attach every link but one by a joint",
                    roots.join(", ")
                )));
            }
        };
        let tip: String = match tip {
            Some(t) => {
                if !link_names.contains(t) {
                    // the ends of the moving chains: links moved by a joint
                    // with no moving joint below them
                    let mut ends: Vec<&str> = robot
                        .joints
                        .iter()
                        .filter(|j| is_moving(&j.joint_type))
                        .map(|j| j.child.link.as_str())
                        .filter(|l| !moving_below(l, &children))
                        .collect();
                    ends.sort_unstable();
                    let shown = ends.len().min(12);
                    return Err(TaskError::BadInput(format!(
                        "import-urdf: --tip `{}` is not a link of {file}; the ends of its moving chains are {}{}",
                        t.escape_debug(),
                        ends[..shown].iter().map(|e| format!("`{e}`")).collect::<Vec<_>>().join(", "),
                        if ends.len() > shown {
                            format!(" and {} more", ends.len() - shown)
                        } else {
                            String::new()
                        }
                    )));
                }
                t.to_string()
            }
            None => default_tip(root, &children, file, text)?,
        };
        // The path root → tip.
        let mut path: Vec<&urdf_rs::Joint> = Vec::new();
        let mut at = tip.as_str();
        while let Some(j) = by_child.get(at) {
            path.push(j);
            at = j.parent.link.as_str();
        }
        path.reverse();
        let moving: Vec<&urdf_rs::Joint> = path
            .iter()
            .copied()
            .filter(|j| is_moving(&j.joint_type))
            .collect();
        if moving.is_empty() {
            return Err(bad(
                file,
                text,
                &format!("name=\"{tip}\""),
                format!("no moving joint between the root `{root}` and the tip `{tip}`"),
            ));
        }
        Ok(Chain {
            root,
            tip,
            path,
            moving,
            children,
        })
    }

    /// The rigid body moved by each moving joint (its child link and
    /// everything fixed to it, merged numerically), the names merged into
    /// each, the moving joints off the chain (locked at zero), and notes on
    /// components that are not rigid bodies on their own.
    #[allow(clippy::type_complexity)]
    fn bodies(
        &self,
        robot: &urdf_rs::Robot,
        file: &str,
        text: &str,
    ) -> Result<(Vec<Body>, Vec<Vec<String>>, Vec<String>, Vec<String>), TaskError> {
        let mut notes = Vec::new();
        let links_by_name: HashMap<&str, &urdf_rs::Link> =
            robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        let index_of: HashMap<&str, usize> = robot
            .links
            .iter()
            .enumerate()
            .map(|(k, l)| (l.name.as_str(), k))
            .collect();
        let on_path: BTreeSet<&str> = self.path.iter().map(|j| j.name.as_str()).collect();
        let mut locked = Vec::new();
        let mut merged_names: Vec<Vec<String>> = Vec::new();
        let mut bodies = Vec::new();
        for (k, j) in self.moving.iter().enumerate() {
            let next_moving = self.moving.get(k + 1).map(|n| n.name.as_str());
            let mut body = Body::EMPTY;
            let mut names = Vec::new();
            let mut stack: Vec<(&str, Tf)> = vec![(j.child.link.as_str(), Tf::ID)];
            // components whose own inertia is not a rigid body's: (link, why)
            let mut soft: Vec<(usize, String)> = Vec::new();
            while let Some((l, t)) = stack.pop() {
                if let Some(why) = check_inertial(robot, index_of[l], file, text)? {
                    soft.push((index_of[l], why));
                }
                // a link without <inertial> (a tool or flange frame) adds no mass;
                // only a moving body whose total mass is zero is refused below
                body = body.merge(&Body::from_inertial(&links_by_name[l].inertial, &t));
                names.push(l.to_string());
                for c in self.children.get(l).into_iter().flatten() {
                    if Some(c.name.as_str()) == next_moving {
                        continue;
                    }
                    if on_path.contains(c.name.as_str()) && is_moving(&c.joint_type) {
                        continue;
                    }
                    if is_moving(&c.joint_type) {
                        locked.push(c.name.clone());
                    }
                    // A fixed joint on the path towards the next moving joint is
                    // part of this body as well.
                    stack.push((c.child.link.as_str(), t.compose(&Tf::from_pose(&c.origin))));
                }
            }
            if body.m <= 0.0 {
                return Err(bad(
                    file,
                    text,
                    &format!("<link name=\"{}\"", j.child.link),
                    format!(
                        "the body moved by joint `{}` (link `{}`) has no mass",
                        j.name, j.child.link
                    ),
                ));
            }
            // What moves is the merged body: it must be a rigid body. A
            // component that is not one on its own (a sensor mount's rounded
            // inertia, as PR2 and Romeo ship) is named in a note when the
            // merged body is valid, and refused when it is alone or the
            // merged body is not valid either.
            let merged_problem = riccati_core::model::inertia_problem(body.i);
            match (merged_problem, soft.first()) {
                (_, Some((k, why))) if names.len() == 1 => {
                    return Err(bad_at(file, nth_tag(text, "<link", *k, |_| true), why));
                }
                (Some(_), Some((k, why))) => {
                    return Err(bad_at(
                        file,
                        nth_tag(text, "<link", *k, |_| true),
                        format!("{why}, and the body it is merged into (joint `{}`: {}) is not a rigid body either", j.name, names.join(", ")),
                    ));
                }
                (Some(why), None) => {
                    return Err(bad(
                        file,
                        text,
                        &format!("<link name=\"{}\"", j.child.link),
                        format!(
                            "the body moved by joint `{}` (links {}): {why}",
                            j.name,
                            names.join(", ")
                        ),
                    ));
                }
                (None, _) => {
                    for (_, why) in &soft {
                        notes.push(format!(
                            "{why}; it is merged with {} other link(s) into the body moved by joint `{}`, which is a valid rigid body, so the import goes on",
                            names.len() - 1,
                            j.name
                        ));
                    }
                }
            }
            bodies.push(body);
            merged_names.push(names);
        }
        Ok((bodies, merged_names, locked, notes))
    }

    /// Each moving joint's origin with the fixed joints before it folded
    /// in, and its rpy as written when nothing was folded.
    fn origins(&self) -> Vec<(Tf, Option<[f64; 3]>)> {
        let mut origins = Vec::new();
        let mut acc = Tf::ID;
        let mut folded = false;
        for j in &self.path {
            let t = acc.compose(&Tf::from_pose(&j.origin));
            if is_moving(&j.joint_type) {
                origins.push((t, if folded { None } else { Some(j.origin.rpy.0) }));
                acc = Tf::ID;
                folded = false;
            } else {
                acc = t;
                folded = true;
            }
        }
        origins
    }

    /// The `links: [..]` entries of the arm file; every non-trivial number
    /// becomes a parameter of `params`.
    #[allow(clippy::too_many_arguments)]
    fn links_text(
        &self,
        payload_body: usize,
        armature: &[f64],
        bodies: &[Body],
        merged_names: &[Vec<String>],
        origins: &[(Tf, Option<[f64; 3]>)],
        params: &mut Params,
        snap_tol: f64,
        snapping: &mut Snapping,
        file: &str,
        text: &str,
    ) -> Result<String, TaskError> {
        let mut links_text = String::new();
        for (k, j) in self.moving.iter().enumerate() {
            let i = k + 1;
            let (t, rpy_given) = origins[k];
            let rpy = rpy_given.unwrap_or_else(|| matrix_rpy(&t.r));
            let xyz: Vec<String> = ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(|(a, n)| params.value(format!("o{i}{n}"), t.p[a]))
                .collect();
            let rpy_t: Vec<String> = ["roll", "pitch", "yaw"]
                .iter()
                .enumerate()
                .map(|(a, n)| match angle_text(rpy[a], snap_tol, snapping) {
                    (s, true) => s,
                    _ => params.value(format!("{n}{i}"), rpy[a]),
                })
                .collect();
            let ax = j.axis.xyz.0;
            let norm = norm3(ax);
            if norm.is_nan() || norm <= 0.0 {
                return Err(bad(
                    file,
                    text,
                    &format!("name=\"{}\"", j.name),
                    format!("joint `{}` has a zero axis", j.name),
                ));
            }
            let axis: Vec<String> = ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(|(a, n)| {
                    let v = ax[a] / norm;
                    if v == 1.0 || v == -1.0 || v == 0.0 {
                        format!("{}", v as i64)
                    } else {
                        params.value(format!("a{i}{n}"), v)
                    }
                })
                .collect();
            let b = &bodies[k];
            // the body that carries the payload (the last, or --payload's):
            // all of its inertial data stay parameters, zeros included
            let payload = k == payload_body;
            let value = |params: &mut Params, name: String, v: f64| {
                if payload {
                    params.kept(name, v)
                } else {
                    params.value(name, v)
                }
            };
            let mass = value(params, format!("m{i}"), b.m);
            let com: Vec<String> = ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(|(a, n)| value(params, format!("c{i}{n}"), clean(b.c[a])))
                .collect();
            let inertia: Vec<String> = [
                ("xx", 0, 0),
                ("xy", 0, 1),
                ("xz", 0, 2),
                ("yy", 1, 1),
                ("yz", 1, 2),
                ("zz", 2, 2),
            ]
            .iter()
            .map(|(n, r, s)| value(params, format!("i{i}{n}"), clean(b.i[*r][*s])))
            .collect();
            let joint_terms = joint_terms(j, i, armature.get(k).copied(), params, (file, text))?;
            let kind = if matches!(j.joint_type, urdf_rs::JointType::Prismatic) {
                "prismatic"
            } else {
                "revolute"
            };
            let _ = writeln!(
                links_text,
                "            // {i}: joint `{}` moves link `{}`{}\n            {{ joint: {kind}, xyz: [{}], rpy: [{}], axis: [{}],\n              mass: {mass}, com: [{}],\n              inertia: [{}]{} }},",
                j.name,
                j.child.link,
                if merged_names[k].len() > 1 {
                    format!(" (merged: {})", merged_names[k][1..].join(", "))
                } else {
                    String::new()
                },
                xyz.join(", "),
                rpy_t.join(", "),
                axis.join(", "),
                com.join(", "),
                inertia.join(", "),
                joint_terms,
            );
        }
        Ok(links_text)
    }
}

/// The arm file's terms of chain joint `i` (`j`) beyond its geometry:
/// viscous damping and Coulomb friction from `<dynamics>`, the armature
/// from `--armature` (URDF has no field for it), each a parameter; refused
/// when `<dynamics>` is not finite and non-negative (`file`, `text`: where).
fn joint_terms(
    j: &urdf_rs::Joint,
    i: usize,
    armature: Option<f64>,
    params: &mut Params,
    (file, text): (&str, &str),
) -> Result<String, TaskError> {
    // a <dynamics> value (0 when absent), refused unless finite and ≥ 0
    let dynamics = |field: &str, value: Option<f64>| {
        let v = value.unwrap_or(0.0);
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(bad(
                file,
                text,
                &format!("name=\"{}\"", j.name),
                format!(
                    "joint `{}`: its <dynamics> {field} {v} is not a finite non-negative number",
                    j.name
                ),
            ))
        }
    };
    // the joint's own terms: viscous damping from <dynamics>, the
    // armature from --armature (URDF has no field for it)
    let damping = dynamics("damping", j.dynamics.as_ref().map(|d| d.damping))?;
    let mut joint_terms = String::new();
    if damping > 0.0 {
        let d = params.value(format!("damping{i}"), damping);
        let _ = write!(joint_terms, ",\n              damping: {d}");
    }
    if let Some(a) = armature.filter(|&a| a > 0.0) {
        let a = params.value(format!("armature{i}"), a);
        let _ = write!(joint_terms, ",\n              armature: {a}");
    }
    // Coulomb friction from <dynamics>, its sign smoothed over the
    // speed `fw` (one parameter for all joints)
    let friction = dynamics("friction", j.dynamics.as_ref().map(|d| d.friction))?;
    if friction > 0.0 {
        if !params.list.iter().any(|(n, _)| n == "fw") {
            params.kept("fw".into(), FRICTION_WIDTH);
        }
        let f = params.value(format!("friction{i}"), friction);
        let _ = write!(
            joint_terms,
            ",\n              friction: {f}, friction_width: fw"
        );
    }
    Ok(joint_terms)
}

/// Joints by their parent link.
type Children<'r> = HashMap<&'r str, Vec<&'r urdf_rs::Joint>>;

/// Whether a link's subtree (with the joint into it) holds a moving joint.
fn moving_below(l: &str, children: &Children) -> bool {
    children.get(l).is_some_and(|cs| {
        cs.iter()
            .any(|j| is_moving(&j.joint_type) || moving_below(&j.child.link, children))
    })
}

/// The tip when none was given: from the root, down the one child that
/// leads to moving joints, to the last link; refused where two do.
fn default_tip(
    root: &str,
    children: &Children,
    file: &str,
    text: &str,
) -> Result<String, TaskError> {
    let mut at = root;
    loop {
        let next: Vec<&urdf_rs::Joint> = children
            .get(at)
            .map(|cs| {
                cs.iter()
                    .copied()
                    .filter(|j| is_moving(&j.joint_type) || moving_below(&j.child.link, children))
                    .collect()
            })
            .unwrap_or_default();
        match next.as_slice() {
            [] => break Ok(at.to_string()),
            [j] => at = j.child.link.as_str(),
            [a, b, ..] => {
                return Err(bad(
                    file,
                    text,
                    &format!("<link name=\"{at}\""),
                    format!(
                        "the chain branches at link `{at}`: `{}` and `{}` both lead to moving joints; choose the tip with --tip LINK",
                        a.child.link, b.child.link
                    ),
                ))
            }
        }
    }
}

/// The speed (rad/s or m/s) over which an imported Coulomb friction's sign
/// is smoothed, the parameter `fw`: f q̇/√(q̇² + fw²) is 89 % of f at 2 fw
/// and 99.5 % at 10 fw. Wide on purpose: the friction enters A(x) as the
/// coefficient f/√(q̇² + fw²), up to f/fw at rest, and a sharp model on a
/// light joint makes the design see a stiff, wrongly linearised joint (see
/// docs/arm-language.md, "Joint friction").
const FRICTION_WIDTH: f64 = 0.5;

/// The chain joints' `<limit>`s as the arm language's `effort_limit`,
/// `velocity_limit` and `position_limit` lines (each left out when no joint
/// has that limit; `inf` for a joint without it: a continuous joint's
/// range, an effort or velocity of 0, which URDF parsers read for a
/// missing attribute).
fn limits_text(chain: &Chain<'_>) -> String {
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:?}")
        } else {
            "inf".to_string()
        }
    };
    let mut out = String::new();
    let effort: Vec<f64> = chain
        .moving
        .iter()
        .map(|j| {
            if j.limit.effort > 0.0 {
                j.limit.effort
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let velocity: Vec<f64> = chain
        .moving
        .iter()
        .map(|j| {
            if j.limit.velocity > 0.0 {
                j.limit.velocity
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let position: Vec<[f64; 2]> = chain
        .moving
        .iter()
        .map(|j| {
            let bounded = !matches!(j.joint_type, urdf_rs::JointType::Continuous)
                && j.limit.lower < j.limit.upper;
            if bounded {
                [j.limit.lower, j.limit.upper]
            } else {
                [f64::NEG_INFINITY, f64::INFINITY]
            }
        })
        .collect();
    if effort.iter().any(|v| v.is_finite()) {
        let v: Vec<String> = effort.iter().map(|v| num(*v)).collect();
        let _ = writeln!(out, "    effort_limit: [{}],", v.join(", "));
    }
    if velocity.iter().any(|v| v.is_finite()) {
        let v: Vec<String> = velocity.iter().map(|v| num(*v)).collect();
        let _ = writeln!(out, "    velocity_limit: [{}],", v.join(", "));
    }
    if position.iter().any(|p| p[0].is_finite()) {
        let v: Vec<String> = position
            .iter()
            .map(|[lo, hi]| {
                let lo = if lo.is_finite() {
                    num(*lo)
                } else {
                    "-inf".into()
                };
                format!("[{lo}, {}]", num(*hi))
            })
            .collect();
        let _ = writeln!(out, "    position_limit: [{}],", v.join(", "));
    }
    out
}

/// The arm file, with placeholder R weights. `flags`: the options given,
/// as the header records them.
#[allow(clippy::too_many_arguments)]
fn arm_text(
    robot: &urdf_rs::Robot,
    chain: &Chain<'_>,
    name: &str,
    source: &str,
    flags: &str,
    params: &Params,
    links_text: &str,
    locked: &[String],
    gravity: Option<[f64; 3]>,
) -> String {
    let n = chain.moving.len();
    let joints: Vec<String> = (1..=n).map(|i| format!("q{i}")).collect();
    let (mut ptext, gravity_vec, gravity_text) = match gravity {
        None => (
            String::from("        g: 9.81,\n"),
            "[0, 0, -g]".to_string(),
            "Gravity is -g along the root frame's z.".to_string(),
        ),
        Some([x, y, z]) => (
            format!("        gx: {x:?},\n        gy: {y:?},\n        gz: {z:?},\n"),
            "[gx, gy, gz]".to_string(),
            "Gravity is the vector (gx, gy, gz) in the root frame (--gravity).".to_string(),
        ),
    };
    for (k, v) in &params.list {
        let _ = writeln!(ptext, "        {k}: {v:?},");
    }
    let q_weight: Vec<&str> = (0..n).map(|_| "100").chain((0..n).map(|_| "1")).collect();
    let r_placeholder: Vec<&str> = (0..n).map(|_| "1").collect();
    let urdf_names: Vec<String> = chain.moving.iter().map(|j| j.name.clone()).collect();
    let mut out = format!(
        "// Imported by `cargo xtask import-urdf {source}{flags}` (do not edit by hand; re-run\n\
         // the import instead). URDF robot `{}`, chain `{}` → `{}`.\n\
         // Joints q1..q{n} are the URDF joints {}.\n",
        robot.name,
        chain.root,
        chain.tip,
        urdf_names.join(", "),
    );
    if !locked.is_empty() {
        let _ = writeln!(
            out,
            "// Moving joints off the chain, locked at zero and merged: {}.",
            locked.join(", ")
        );
    }
    let _ = write!(
        out,
        "// {gravity_text} Lengths, masses, centres of mass and\n\
         // inertias are parameters with the URDF's values as defaults.\n",
    );
    let limits = limits_text(chain);
    let _ = write!(
        out,
        "derive_riccati::arm! {{\n    /// {} ({n}-DOF), imported from the URDF `{source}`.\n    name: {name},\n    joints: [{}],\n    joint_names: [{}],\n{limits}    params: {{\n{ptext}    }},\n    kinematics: {{\n        gravity: {gravity_vec},\n        convention: urdf,\n        links: [\n{links_text}        ],\n    }},\n    q_weight: [{}],\n    r_weight: [{}],\n    jacobians: {},\n}}\n",
        robot.name,
        joints.join(", "),
        urdf_names.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", "),
        q_weight.join(", "),
        r_placeholder.join(", "),
        n <= 4,
    );
    out
}

/// The arm file with its default R: a closed-loop bandwidth of about
/// [`BANDWIDTH`] rad/s per joint at q = 0.
fn with_bandwidth_r(
    out: String,
    chain: &Chain<'_>,
    file: &str,
    text: &str,
) -> Result<String, TaskError> {
    let n = chain.moving.len();
    let r_placeholder: Vec<&str> = (0..n).map(|_| "1").collect();
    // Default R: a closed-loop bandwidth of about BANDWIDTH rad/s per joint at
    // q = 0 for the position weight 100 (double-integrator LQR:
    // ω⁴ = q / (r Mᵢᵢ²)), so light wrist links get small gains instead of
    // a stiff loop; a damped joint (viscous, or friction's f/w at rest)
    // needs the position gain ω d more, or its error creeps back at d/Kp.
    // The chain can be physically invalid as a whole though every element
    // passed (a body with no inertia about its joint's axis makes M
    // singular): report that at the URDF, naming the joint where it shows.
    let r = bandwidth_r(&out).map_err(|e| {
        let e = match e {
            BandwidthError::Joint(k, why) => {
                let j = &chain.moving[k].name;
                return bad_at(
                    file,
                    locate(text, &format!("name=\"{j}\"")),
                    format!("joint `{j}`: {why}"),
                );
            }
            BandwidthError::Model(e) => e,
        };
        // the first error's message, and the joint it shows at (typed:
        // the pivot of M that failed)
        let why = e.0.first().map_or(String::new(), |e| e.message.clone());
        let pivot = e
            .0
            .first()
            .and_then(|e| e.joint)
            .filter(|&k| k < chain.moving.len());
        let (l, c, joint) = match pivot {
            Some(k) => {
                let (l, c) = locate(text, &format!("name=\"{}\"", chain.moving[k].name));
                (l, c, format!(" (it shows at joint `{}`: its body may have no mass or inertia that the joint moves)", chain.moving[k].name))
            }
            None => {
                let (l, c) = locate(text, "<robot");
                (l, c, String::new())
            }
        };
        bad_at(file, (l, c), format!("the chain of this URDF is not a valid arm: {why}{joint}"))
    })?;
    let r_text: Vec<String> = r.iter().map(|v| format!("{v:e}")).collect();
    let placeholder = format!("    r_weight: [{}],\n", r_placeholder.join(", "));
    let replaced = format!(
        "    // R: closed-loop bandwidth ≈ {BANDWIDTH} rad/s per joint at q = 0, rᵢ = 100 / ({BANDWIDTH}² Mᵢᵢ(0) + {BANDWIDTH} dᵢ)² (dᵢ: damping + friction/width).\n    r_weight: [{}],\n",
        r_text.join(", ")
    );
    Ok(out.replacen(&placeholder, &replaced, 1))
}

/// Target closed-loop bandwidth of the default weights, rad/s.
const BANDWIDTH: f64 = 20.0;

/// Why the default R cannot be computed.
enum BandwidthError {
    /// The imported arm does not build.
    Model(riccati_core::Errors),
    /// Joint k (0-based) of the chain: its rᵢ is not a positive normal
    /// number (the joint's inertia or damping is beyond any robot's range).
    Joint(usize, String),
}

/// rᵢ = 100 / (ω⁴ Mᵢᵢ(0)²) at the parameter defaults, to two significant digits.
fn bandwidth_r(text: &str) -> Result<Vec<f64>, BandwidthError> {
    let mut models = riccati_core::models_from_file(text).map_err(BandwidthError::Model)?;
    let m = models.remove(0);
    let n = m.dof();
    // Mᵢᵢ(0) with the armature, and the joint's damping at rest: viscous
    // plus the smoothed friction's f/w
    let mut outs: Vec<_> = (0..n).map(|i| m.mass[i][i]).collect();
    outs.extend(m.armature.iter().copied());
    outs.extend(m.damping.iter().copied());
    outs.extend(m.friction.iter().flat_map(|&(f, w)| [f, w]));
    let ev = riccati_core::expr::Evaluator::new(&m.ctx, &outs);
    let mut env = vec![0.0; 2 * n];
    env.extend(m.params.iter().map(|(_, v)| *v));
    let v = ev.eval(&env);
    (0..n)
        .map(|i| {
            let mii = v[i] + v[n + i];
            let (f, w) = (v[3 * n + 2 * i], v[3 * n + 2 * i + 1]);
            let d = v[2 * n + i] + f / w;
            // the position gain √(q/r) that puts the slow closed-loop pole
            // of Mᵢᵢ ë + d ė = u near the bandwidth: ω² Mᵢᵢ for an undamped
            // joint, ω d for a heavily damped one
            let kp = BANDWIDTH * BANDWIDTH * mii + BANDWIDTH * d;
            let r = 100.0 / (kp * kp);
            if !(r.is_normal() && r > 0.0) {
                return Err(BandwidthError::Joint(
                    i,
                    format!(
                        "the inertia it moves (Mᵢᵢ(0) = {mii:e}) and its damping ({d:e}) are beyond the range a default weight can be computed for (r = 100/({BANDWIDTH}² Mᵢᵢ + {BANDWIDTH} d)² = {r:e}); check the <inertial> values"
                    ),
                ));
            }
            Ok(format!("{r:.1e}").parse().unwrap_or(r))
        })
        .collect()
}

/// `v` with the rounding noise of the importer's arithmetic removed: the
/// shortest decimal of at most 15 significant digits within 2 ulp of `v`
/// (0.029049999999999996, a merged centre of mass, becomes the URDF's
/// 0.02905), else `v` itself. The value changes by at most 2 ulp.
fn tidy(v: f64) -> f64 {
    for digits in 1..=15 {
        let r: f64 = match format!("{:.*e}", digits - 1, v).parse() {
            Ok(r) => r,
            Err(_) => return v,
        };
        if (r - v).abs() <= 2.0 * f64::EPSILON * v.abs() {
            return r;
        }
    }
    v
}

/// Rounds merged values that are zero up to rounding (|v| < 1e-15) to zero.
fn clean(v: f64) -> f64 {
    if v.abs() < 1e-15 {
        0.0
    } else {
        v
    }
}

/// The command: imports, checks the result through the generator, writes atomically.
pub fn run(args: &[String]) -> Result<(), TaskError> {
    let (file, out, name, options) = parse_args(args)?;
    let out = std::path::PathBuf::from(out);
    let name = arm_name(name, &out)?;
    let snap_tol = options.snap_tol;
    let imp = import_with(Path::new(&file), &name, &options)?;
    report_notes(&imp, snap_tol);
    // The file must generate: a failure here is the importer's bug, not the user's.
    riccati_core::generate_from_file(&imp.text).map_err(|e| {
        TaskError::Other(format!(
            "the imported arm does not generate (nothing was written; please report this URDF): {}",
            e.render("the imported arm")
        ))
    })?;
    write_atomic(&out, &imp.text)
        .map_err(|e| TaskError::Other(format!("{}: {e}", out.display())))?;
    if imp.joints.len() > 4 {
        eprintln!(
            "import-urdf: {} joints, so the arm is written with `jacobians: false`: the four Jacobian functions (needed only by the `paper` and `flow` simulation controllers; the tracker and `sdre` do without) would dominate the module's size and compile time. Set `jacobians: true` in {} to have them.",
            imp.joints.len(),
            out.display()
        );
    }
    println!(
        "{}: {} joints ({}){} -> {}",
        file,
        imp.joints.len(),
        imp.joints.join(", "),
        if imp.locked.is_empty() {
            String::new()
        } else {
            format!("; locked: {}", imp.locked.join(", "))
        },
        out.display()
    );
    Ok(())
}

/// import-urdf's arguments: the URDF, the output file, `--name` and the
/// import options, each checked.
fn parse_args(
    args: &[String],
) -> Result<(String, String, Option<String>, ImportOptions), TaskError> {
    let mut file = None;
    let mut tip = None;
    let mut out = None;
    let mut name = None;
    let mut snap_tol = SNAP_TOL;
    let mut armature = None;
    let mut gravity = None;
    let mut payload = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--tip" => tip = it.next().cloned(),
            "--armature" => {
                let v: Option<Vec<f64>> = it.next().and_then(|v| {
                    v.split(',')
                        .map(|x| {
                            x.trim()
                                .parse::<f64>()
                                .ok()
                                .filter(|a| a.is_finite() && *a >= 0.0)
                        })
                        .collect()
                });
                match v {
                    Some(v) if !v.is_empty() && v.len() <= 64 => armature = Some(v),
                    _ => {
                        return Err(TaskError::BadInput(
                            "import-urdf: --armature needs finite non-negative rotor inertias (kg m² reflected to the joint), one for all joints or one per joint, comma-separated, e.g. --armature 0.1 or --armature 0.3,0.3,0.2".into(),
                        ))
                    }
                }
            }
            "--gravity" => {
                let v: Option<Vec<f64>> = it.next().and_then(|v| {
                    v.split(',')
                        .map(|x| {
                            x.trim()
                                .parse::<f64>()
                                .ok()
                                .filter(|g| g.is_finite() && g.abs() <= 1e3)
                        })
                        .collect()
                });
                match v.as_deref() {
                    Some(&[x, y, z]) => gravity = Some([x, y, z]),
                    _ => {
                        return Err(TaskError::BadInput(
                            "import-urdf: --gravity needs the gravity vector in the root frame, three finite numbers in m/s² (each within ±1000), e.g. --gravity 0,0,-9.81 (upright), 0,0,9.81 (ceiling), -9.81,0,0 (wall)".into(),
                        ))
                    }
                }
            }
            "--payload" => payload = it.next().cloned(),
            "--out" => out = it.next().cloned(),
            "--name" => name = it.next().cloned(),
            "--snap-tol" => {
                let v = it.next().and_then(|v| v.parse::<f64>().ok());
                match v {
                    Some(t) if t.is_finite() && t > 0.0 && t <= 0.1 => snap_tol = t,
                    _ => {
                        return Err(TaskError::BadInput(
                            "import-urdf: --snap-tol needs a tolerance in radians in (0, 0.1], e.g. --snap-tol 1e-4".into(),
                        ))
                    }
                }
            }
            s if s.starts_with("--") => {
                return Err(TaskError::Other(format!(
                    "import-urdf: unknown option `{s}`"
                )))
            }
            s => file = Some(s.to_string()),
        }
    }
    let (Some(file), Some(out)) = (file, out) else {
        return Err(TaskError::Other(
            "usage: cargo xtask import-urdf FILE [--tip LINK] [--name NAME] [--snap-tol RAD] [--armature A[,A..]] [--gravity GX,GY,GZ] [--payload LINK] --out arm-models/src/NAME.rs"
                .into(),
        ));
    };
    Ok((
        file,
        out,
        name,
        ImportOptions {
            tip,
            snap_tol,
            armature,
            gravity,
            payload,
        },
    ))
}

/// The arm's name: `--name`, else the output file's stem; refused unless a
/// snake_case identifier that can name a module.
fn arm_name(name: Option<String>, out: &Path) -> Result<String, TaskError> {
    let (name, source) = match name {
        Some(n) => (n, "--name"),
        None => (
            out.file_stem()
                .map_or("arm".into(), |s| s.to_string_lossy().to_string()),
            "the --out file's stem (or give --name)",
        ),
    };
    let ident = name.starts_with(|c: char| c.is_ascii_lowercase() || c == '_')
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && name != "_"
        && name.len() <= 100;
    if !ident {
        return Err(TaskError::BadInput(format!(
            "import-urdf: the arm name `{name}` from {source} is not a snake_case Rust identifier of at most 100 characters (e.g. `left_arm`)"
        )));
    }
    // (else the arm file would be refused later, and the refusal blamed on
    // the URDF)
    if let Some(why) = riccati_core::model::name_problem(&name) {
        return Err(TaskError::BadInput(format!(
            "import-urdf: the arm name `{name}` from {source} cannot be a module name: {why}"
        )));
    }
    Ok(name)
}

/// What the import did beyond the plain chain, on stderr: skipped
/// extensions, ignored links, notes, friction, snapped angles.
fn report_notes(imp: &Imported, snap_tol: f64) {
    if !imp.extensions.is_empty() {
        eprintln!(
            "import-urdf: skipped elements that are not URDF's own (as urdfdom does): {}",
            imp.extensions
                .iter()
                .map(|(n, k)| format!("<{n}> ×{k}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if !imp.ignored.is_empty() {
        let shown = imp.ignored.len().min(8);
        eprintln!(
            "import-urdf: {} link(s) do not move with the chain and are ignored (not checked, not modelled): {}{}",
            imp.ignored.len(),
            imp.ignored[..shown].join(", "),
            if imp.ignored.len() > shown {
                format!(", and {} more", imp.ignored.len() - shown)
            } else {
                String::new()
            }
        );
    }
    for n in &imp.notes {
        eprintln!("import-urdf: {n}");
    }
    if !imp.friction.is_empty() {
        eprintln!(
            "import-urdf: the Coulomb friction of <dynamics> ({}) is modelled as f q̇/√(q̇² + fw²), its sign smoothed over the speed fw = {FRICTION_WIDTH} (a parameter)",
            imp.friction
                .iter()
                .map(|(j, f)| format!("{j}: {f}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let sn = imp.snapping;
    if sn.snapped > 0 {
        eprintln!(
            "import-urdf: {} angle(s) written as exact multiples of π/2 (tolerance {snap_tol:e} rad); the largest change is {:.3e} rad",
            sn.snapped, sn.largest_change
        );
    }
    if sn.near_misses > 0 {
        eprintln!(
            "import-urdf: {} angle(s) lie within 1e-3 rad of a multiple of π/2 but outside the tolerance {snap_tol:e} rad, so they stay run-time parameters (costing operations: a rotation with an exact right angle has exact zeros); if the URDF rounds π/2, try --snap-tol 1e-3",
            sn.near_misses
        );
    }
}
