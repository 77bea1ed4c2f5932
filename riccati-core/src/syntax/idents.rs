//! Identifiers as rustc reads them. rustc normalises every identifier to
//! NFC (so `é` U+00E9 and `e` + U+0301 are one name to it) and lints
//! identifiers a reader could mistake for others (`confusable_idents`,
//! `mixed_script_confusables`, `uncommon_codepoints`). The text route of
//! the generator reads the file with proc-macro2's own lexer, which does
//! neither, so without this check the two routes could disagree on which
//! names are the same, and a module could compile and compute with the
//! wrong symbol. Every identifier of an arm block is checked here, before
//! parsing: in NFC, made of characters UTS #39 allows in identifiers, of
//! one script, not reading as an ASCII name (its UTS #39 skeleton ASCII:
//! Cyrillic `а`, Greek `ν`), and not confusable (same skeleton) with
//! another identifier of the block unless both are ASCII. A name of Greek
//! letters that pass (`θ`, `ω`) can still draw rustc's
//! `mixed_script_confusables` warning, which does not stop the build.

use proc_macro2::{TokenStream, TokenTree};
use unicode_normalization::UnicodeNormalization;
use unicode_security::{GeneralSecurityProfile, MixedScript};

use crate::error::{Error, Errors};

/// Why `name` is not an identifier rustc reads as the generator does, or
/// `None`.
pub fn ident_problem(name: &str) -> Option<String> {
    if name.is_ascii() {
        return None;
    }
    let nfc: String = name.nfc().collect();
    if nfc != name {
        return Some(format!(
            "`{}` is not in Unicode normal form C: rustc reads it as `{nfc}`, which another spelling of the same name would also be; write it as `{nfc}`",
            name.escape_unicode()
        ));
    }
    if let Some(c) = name.chars().find(|c| !c.identifier_allowed()) {
        return Some(format!(
            "`{name}` contains {} ({}), which Unicode restricts in identifiers (rustc's `uncommon_codepoints`)",
            c.escape_unicode(),
            c
        ));
    }
    if !name.is_single_script() {
        return Some(format!(
            "`{name}` mixes scripts (rustc's `mixed_script_confusables`: a reader cannot tell it from a look-alike)"
        ));
    }
    // a name that reads as an ASCII one (Cyrillic `а`, `ӏ1`, Greek `ο`,
    // `ν`: their UTS #39 skeletons are `a`, `ll`, `o`, `v`): a reader takes
    // it for that name (rustc's `mixed_script_confusables` warns on these)
    let skel: String = unicode_security::skeleton(name).collect();
    if skel.is_ascii() {
        return Some(format!(
            "`{name}` ({}) reads as the ASCII name `{skel}` (its letters look like Latin ones; rustc's `mixed_script_confusables`); write `{skel}` or a name a reader cannot mistake",
            name.escape_unicode()
        ));
    }
    None
}

/// Every identifier of `input` checked by [`ident_problem`], and pairs of
/// distinct identifiers that look alike (one of them not ASCII) refused at
/// the second. The walk is iterative (nesting is bounded later, by the
/// parser, not here).
pub fn check_idents(input: &TokenStream) -> Result<(), Errors> {
    let mut errs = Errors::default();
    // the names seen so far, by skeleton (a map: a file of thousands of
    // names stays linear)
    let mut seen: std::collections::HashMap<String, Vec<String>> = std::collections::HashMap::new();
    let mut stack: Vec<proc_macro2::token_stream::IntoIter> = vec![input.clone().into_iter()];
    while let Some(top) = stack.last_mut() {
        let Some(tt) = top.next() else {
            stack.pop();
            continue;
        };
        match tt {
            TokenTree::Group(g) => stack.push(g.stream().into_iter()),
            TokenTree::Ident(id) => {
                let name = id.to_string();
                let name = name.strip_prefix("r#").unwrap_or(&name).to_string();
                if let Some(why) = ident_problem(&name) {
                    errs.push(Error::new(id.span(), why));
                    continue;
                }
                let skel: String = unicode_security::skeleton(&name).collect();
                let names = seen.entry(skel).or_default();
                match names.iter().find(|n| **n != name && !(n.is_ascii() && name.is_ascii())) {
                    Some(other) => errs.push(Error::new(
                        id.span(),
                        format!(
                            "`{name}` looks like `{other}`, another name of this arm ({} vs {}; rustc's `confusable_idents`); rename one",
                            name.escape_unicode(),
                            other.escape_unicode()
                        ),
                    )),
                    None => {
                        if !names.contains(&name) {
                            names.push(name);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    errs.or_ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::str::FromStr;

    #[test]
    fn names_rustc_reads_otherwise_are_refused_and_plain_ones_pass() {
        for ok in ["q1", "m_2", "θ", "ω1", "é", "Ω", "ж", "μ_2"] {
            assert_eq!(ident_problem(ok), None, "{ok}");
        }
        let cases = [
            ("e\u{301}", "normal form C"),
            ("\u{2126}", "normal form C"),
            ("\u{212b}", "normal form C"),
            ("m\u{430}ss", "mixes scripts"),
            ("\u{430}", "reads as the ASCII name `a`"),
            ("\u{3bd}", "reads as the ASCII name `v`"),
        ];
        for (bad, why) in cases {
            let got = ident_problem(bad).unwrap_or_default();
            assert!(got.contains(why), "{bad:?}: {got}");
        }
    }

    #[test]
    fn look_alike_pairs_are_refused_at_the_second() {
        let ts = TokenStream::from_str("a: [κ, x, к]").unwrap();
        let errs = check_idents(&ts).unwrap_err();
        assert_eq!(errs.0.len(), 1);
        assert!(
            errs.0[0].to_string().contains("`к` looks like `κ`"),
            "{}",
            errs.0[0]
        );
        // the same name twice is one name, and ASCII pairs are left alone
        let ts = TokenStream::from_str("a: [κ, κ, l1, ll]").unwrap();
        assert!(check_idents(&ts).is_ok());
    }
}
