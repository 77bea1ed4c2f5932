//! Cross-crate test helpers: a plain dense nalgebra implementation of the
//! paper's eqs. 6, 7, 21 and 33, fed by an oracle that evaluates the model's
//! M, C, G with the engine's `f64` evaluator straight from the model as
//! written, before `riccati_core::opt` (not from generated code, and not
//! from the optimised forms the code is generated from): C by its own
//! Christoffel sum over the engine's derivatives of the written M when C is
//! not written, G as the derivative of the written V when G is not.

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use riccati_core::expr::{Evaluator, Id};
use riccati_core::model::Model;

/// The block of `docs/FILE` between `<!-- NAME: begin -->` and its end
/// marker, as a test writes a measured table there: rewritten with
/// `UPDATE_DOCS=1`; otherwise, when `hold`, the test fails unless the block
/// is `table` (a stale table).
pub fn docs_block(file: &str, name: &str, table: &str, hold: bool) {
    docs_block_with(file, name, table, hold, |doc| doc == table);
}

/// [`docs_block`] for a table whose figures move a little with the build
/// rather than with the code: held when its text equals `table` but for
/// numbers, each printed in the same form (decimals, exponent or not) and
/// within `rel` of the measured one (relative to the larger) plus one unit
/// of its last printed digit (the two roundings).
pub fn docs_block_near(file: &str, name: &str, table: &str, hold: bool, rel: f64) {
    docs_block_with(file, name, table, hold, |doc| near(doc, table, rel));
}

/// `a` and `b` split into numbers (digits in groups of three separated by
/// spaces, a fraction, an exponent: `2 000`, `164.8`, `1.5e-14`) and the
/// text between: the same text, and numbers as [`docs_block_near`] says.
/// Digits that are part of a word, a version or a date (`f64`, `mps2`,
/// `1.95.0`, `59807616e`, `2026-04-14`) are text, and so is a number too
/// large for a finite f64.
pub fn near(a: &str, b: &str, rel: f64) -> bool {
    let (a, b) = (split_numbers(a), split_numbers(b));
    a.len() == b.len()
        && a.iter().zip(&b).all(|(x, y)| match (x, y) {
            (Piece::Number(u, fu), Piece::Number(v, fv)) => {
                fu.decimals == fv.decimals
                    && fu.exponent.is_some() == fv.exponent.is_some()
                    && (u - v).abs()
                        <= rel * u.abs().max(v.abs()) + fu.unit().min(fv.unit()) * (1.0 + 1e-9)
            }
            (Piece::Text(x), Piece::Text(y)) => x == y,
            _ => false,
        })
}

/// A piece of a table for [`near`]: text, or a number's value and form.
#[derive(Debug)]
enum Piece<'a> {
    Text(&'a str),
    Number(f64, Form),
}

/// How a number is printed: its decimals, and its exponent if written.
#[derive(Debug)]
struct Form {
    decimals: i32,
    exponent: Option<i32>,
}

impl Form {
    /// The unit of the last printed digit: 0.1 for `164.8`, 1e-15 for
    /// `1.5e-14`.
    fn unit(&self) -> f64 {
        10f64.powi(self.exponent.unwrap_or(0).saturating_sub(self.decimals))
    }
}

fn split_numbers(s: &str) -> Vec<Piece<'_>> {
    let b = s.as_bytes();
    // a letter, digit or `_` (of any script) just before byte i, or at it
    let word_before = |i: usize| {
        s[..i]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_alphanumeric() || c == '_')
    };
    let word_at = |i: usize| {
        s.get(i..)
            .and_then(|t| t.chars().next())
            .is_some_and(|c| c.is_alphanumeric() || c == '_')
    };
    let digit = |i: usize| b.get(i).is_some_and(u8::is_ascii_digit);
    let digits_from = |mut i: usize| {
        while digit(i) {
            i += 1;
        }
        i
    };
    // `.`, `-` or `/` before a digit: a version or a date goes on
    let joined = |i: usize| matches!(b.get(i), Some(b'.' | b'-' | b'/')) && digit(i + 1);
    let mut out = Vec::new();
    let (mut text, mut i) = (0, 0);
    while i < b.len() {
        if !digit(i) || word_before(i) || (i > 1 && joined(i - 1) && digit(i - 2)) {
            i += 1;
            continue;
        }
        let start = i;
        i = digits_from(i);
        let mut digits = s[start..i].to_string();
        // thousands in groups of three: `2 000`
        if i - start <= 3 {
            while b.get(i) == Some(&b' ')
                && digits_from(i + 1) == i + 4
                && !joined(i + 4)
                && !word_at(i + 4)
            {
                digits.push_str(&s[i + 1..i + 4]);
                i += 4;
            }
        }
        let mut decimals = 0;
        if b.get(i) == Some(&b'.') && digit(i + 1) {
            let end = digits_from(i + 1);
            decimals = i32::try_from(end - i - 1).unwrap_or(i32::MAX);
            digits.push_str(&s[i..end]);
            i = end;
        }
        let (mut exponent, mut representable) = (None, true);
        if matches!(b.get(i), Some(b'e' | b'E')) {
            let sign = usize::from(matches!(b.get(i + 1), Some(b'-' | b'+')));
            if digit(i + 1 + sign) {
                let end = digits_from(i + 1 + sign);
                // an exponent beyond i32 is no f64's: text below
                exponent = s[i + 1..end].parse::<i32>().ok();
                representable = exponent.is_some();
                digits.push_str(&s[i..end]);
                i = end;
            }
        }
        if word_at(i) || joined(i) {
            // part of a word, a version or a date: text, to its end
            while word_at(i) || joined(i) {
                i += s[i..].chars().next().map_or(1, char::len_utf8);
            }
            continue;
        }
        let value = digits.parse::<f64>().ok().filter(|v| v.is_finite());
        let Some(value) = value.filter(|_| representable) else {
            continue;
        };
        if text < start {
            out.push(Piece::Text(&s[text..start]));
        }
        out.push(Piece::Number(value, Form { decimals, exponent }));
        text = i;
    }
    if text < b.len() {
        out.push(Piece::Text(&s[text..]));
    }
    out
}

fn docs_block_with(file: &str, name: &str, table: &str, hold: bool, held: impl Fn(&str) -> bool) {
    // tests of one binary share a file: one read-modify-write at a time
    static DOC: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = DOC.lock().unwrap_or_else(|e| e.into_inner());
    let doc = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs")
        .join(file);
    let text = std::fs::read_to_string(&doc).unwrap_or_else(|e| panic!("{}: {e}", doc.display()));
    let (begin, end) = (
        format!("<!-- {name}: begin -->\n"),
        format!("<!-- {name}: end -->"),
    );
    let a = text
        .find(&begin)
        .unwrap_or_else(|| panic!("docs/{file} has no {name} markers"))
        + begin.len();
    let b = text
        .find(&end)
        .unwrap_or_else(|| panic!("docs/{file}: no end marker of {name}"));
    if std::env::var_os("UPDATE_DOCS").is_some() {
        let new = format!("{}{table}{}", &text[..a], &text[b..]);
        xtask::write_atomic(&doc, &new).unwrap();
    } else if hold && !held(&text[a..b]) {
        assert_eq!(
            &text[a..b],
            table,
            "docs/{file}'s {name} is stale: run with UPDATE_DOCS=1"
        );
    }
}

/// Every model file of arm-models/src (each holds one arm), sorted.
pub fn model_files() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../arm-models/src");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|f| f.ends_with(".rs") && f != "lib.rs")
        .collect();
    files.sort();
    files
}

/// Reads and validates the one model of an `arm-models/src` file.
pub fn load_model(file: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../arm-models/src")
        .join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut models =
        riccati_core::models_from_file(&text).unwrap_or_else(|e| panic!("{}", e.render(file)));
    assert_eq!(models.len(), 1, "{file} holds one model");
    models.remove(0)
}

/// M, C, G of a model evaluated by the engine's evaluator.
pub struct Oracle {
    dof: usize,
    n_params: usize,
    eval: Evaluator,
}

impl Oracle {
    /// Prepares the evaluation of a model's M, C, G as written.
    pub fn new(model: &mut Model) -> Oracle {
        let (mut c, g) = written_coriolis_gravity(model);
        // the joints' own terms: armature on M's diagonal, damping on C's
        let n = model.dof();
        let mut mass = model.mass.clone();
        for i in 0..n {
            mass[i][i] = model.ctx.add2(mass[i][i], model.armature[i]);
            c[i][i] = model.ctx.add2(c[i][i], model.damping[i]);
        }
        let mut outs: Vec<Id> = mass.iter().flatten().copied().collect();
        outs.extend(c.iter().flatten());
        outs.extend(&g);
        Oracle {
            dof: model.dof(),
            n_params: model.params.len(),
            eval: Evaluator::new(&model.ctx, &outs),
        }
    }

    /// `(M, C, G)` at `x = [q, q̇]` with parameter values `params` (model order).
    pub fn mcg(&self, params: &[f64], x: &[f64]) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
        let n = self.dof;
        assert_eq!(params.len(), self.n_params);
        let env: Vec<f64> = x.iter().chain(params).copied().collect();
        let v = self.eval.eval(&env);
        let m = DMatrix::from_row_slice(n, n, &v[..n * n]);
        let c = DMatrix::from_row_slice(n, n, &v[n * n..2 * n * n]);
        let g = DVector::from_column_slice(&v[2 * n * n..]);
        (m, c, g)
    }
}

/// C and G of the model as written: the written ones, or
/// C_kj = Σᵢ ½(∂M_kj/∂qᵢ + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇ᵢ and G = ∂V/∂q.
pub fn written_coriolis_gravity(model: &mut Model) -> (Vec<Vec<Id>>, Vec<Id>) {
    let n = model.dof();
    let ctx = &mut model.ctx;
    let syms: Vec<_> = model.q.iter().map(|&q| ctx.as_sym(q).unwrap()).collect();
    let c = match &model.coriolis {
        Some(c) => c.clone(),
        None => {
            let half = riccati_core::rational::Rational::new(1, 2).unwrap();
            let mut c = vec![vec![ctx.int(0); n]; n];
            for k in 0..n {
                for j in 0..n {
                    let mut terms = Vec::new();
                    for i in 0..n {
                        let a = ctx.diff(model.mass[k][j], syms[i]);
                        let b = ctx.diff(model.mass[k][i], syms[j]);
                        let d = ctx.diff(model.mass[i][j], syms[k]);
                        let ab = ctx.add2(a, b);
                        let gamma = ctx.sub(ab, d);
                        let g = ctx.scale(gamma, half);
                        terms.push(ctx.mul2(g, model.dq[i]));
                    }
                    c[k][j] = ctx.add(&terms);
                }
            }
            c
        }
    };
    let g = match (&model.gravity, model.potential) {
        (Some(g), _) => g.clone(),
        (None, Some(v)) => syms.iter().map(|&s| ctx.diff(v, s)).collect(),
        (None, None) => panic!("{} has neither G nor V", model.name),
    };
    (c, g)
}

/// The dense reference of every generated function, for one parameter set.
pub struct Reference<'a> {
    /// M, C, G source.
    pub oracle: &'a Oracle,
    /// Parameter values, model order.
    pub params: Vec<f64>,
    /// Q.
    pub q: DMatrix<f64>,
    /// R.
    pub r: DMatrix<f64>,
}

fn inverse(m: &DMatrix<f64>) -> DMatrix<f64> {
    m.clone()
        .cholesky()
        .expect("M is positive definite")
        .inverse()
}

impl Reference<'_> {
    /// A, B of eq. 7.
    pub fn state_matrices(&self, x: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.oracle.dof;
        let (m, c, _) = self.oracle.mcg(&self.params, x);
        let minv = inverse(&m);
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        a.view_mut((0, n), (n, n))
            .copy_from(&DMatrix::identity(n, n));
        a.view_mut((n, n), (n, n)).copy_from(&(-&minv * &c));
        let mut b = DMatrix::zeros(2 * n, n);
        b.view_mut((n, 0), (n, n)).copy_from(&minv);
        (a, b)
    }

    /// ẋ of eq. 6.
    pub fn dynamics(&self, x: &[f64], u: &[f64]) -> DVector<f64> {
        let n = self.oracle.dof;
        let (m, c, g) = self.oracle.mcg(&self.params, x);
        let dq = DVector::from_column_slice(&x[n..]);
        let rhs = DVector::from_column_slice(u) - &g - &c * &dq;
        let ddq = m.cholesky().expect("M is positive definite").solve(&rhs);
        DVector::from_iterator(2 * n, dq.iter().chain(ddq.iter()).copied())
    }

    /// Ṡ = −(Q − S B R⁻¹ Bᵀ S + S A + Aᵀ S) of eq. 21, full.
    pub fn riccati_rhs(&self, x: &[f64], s: &DMatrix<f64>) -> DMatrix<f64> {
        let (a, b) = self.state_matrices(x);
        let rinv = inverse(&self.r);
        let f = &self.q - s * &b * &rinv * b.transpose() * s + s * &a + a.transpose() * s;
        -f
    }

    /// u = G − R⁻¹ Bᵀ S (x − x_ref) of eq. 33.
    pub fn control(&self, x: &[f64], x_ref: &[f64], s: &DMatrix<f64>) -> DVector<f64> {
        let (_, b) = self.state_matrices(x);
        let (_, _, g) = self.oracle.mcg(&self.params, x);
        let e = DVector::from_column_slice(x) - DVector::from_column_slice(x_ref);
        g - inverse(&self.r) * b.transpose() * s * e
    }
}

/// S from its packed row-major upper triangle (the layout of `generated::arm`).
pub fn unpack(packed: &[f64], n: usize) -> DMatrix<f64> {
    DMatrix::from_row_slice(n, n, &generated::arm::unpack_symmetric(packed, n))
}

/// The packed row-major upper triangle of a matrix.
pub fn pack(s: &DMatrix<f64>) -> Vec<f64> {
    // nalgebra stores column-major; the layout is of the row-major entries
    generated::arm::pack_symmetric(s.transpose().as_slice(), s.nrows())
}

/// Normwise relative error ‖a − b‖∞ / ‖b‖∞ (b is the reference).
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let scale = b.iter().map(|y| y.abs()).fold(0.0, f64::max);
    if diff == 0.0 {
        0.0
    } else {
        diff / scale.max(f64::MIN_POSITIVE)
    }
}

/// Flattens a row-major nested array.
pub fn flat<const R: usize, const C: usize>(m: &[[f64; C]; R]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

/// Row-major entries of a dense matrix.
pub fn flat_dense(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

impl Reference<'_> {
    /// Directional derivative of Ṡ(S) in the symmetric direction `e`:
    /// d/dε Ṡ(S + εE) = −(−E N S − S N E + E A + Aᵀ E), N = B R⁻¹ Bᵀ.
    pub fn riccati_directional(
        &self,
        x: &[f64],
        s: &DMatrix<f64>,
        e: &DMatrix<f64>,
    ) -> DMatrix<f64> {
        let (a, b) = self.state_matrices(x);
        let n = &b * inverse(&self.r) * b.transpose();
        let df = -(e * &n * s) - s * &n * e + e * &a + a.transpose() * e;
        -df
    }
}

/// The symmetric direction of packed entry `l`: E_ij = E_ji = 1.
pub fn packed_direction(l: usize, n: usize) -> DMatrix<f64> {
    let mut unit = vec![0.0; n * (n + 1) / 2];
    unit[l] = 1.0;
    unpack(&unit, n)
}

/// Central finite difference of `f` at `x` along coordinate `j`, step `h·(1+|x_j|)`.
pub fn central_difference(f: impl Fn(&[f64]) -> Vec<f64>, x: &[f64], j: usize, h: f64) -> Vec<f64> {
    let step = h * (1.0 + x[j].abs());
    let mut xp = x.to_vec();
    xp[j] += step;
    let mut xm = x.to_vec();
    xm[j] -= step;
    f(&xp)
        .iter()
        .zip(f(&xm))
        .map(|(a, b)| (a - b) / (2.0 * step))
        .collect()
}

#[cfg(test)]
mod packing_tests {
    /// The one packing (`generated::arm`) is riccati-core's `packed_index`,
    /// and `pack` undoes `unpack`.
    #[test]
    fn one_packing_everywhere() {
        let n = 5;
        let packed: Vec<f64> = (0..n * (n + 1) / 2).map(|k| k as f64 + 0.5).collect();
        let dense = generated::arm::unpack_symmetric(&packed, n);
        for i in 0..n {
            for j in 0..n {
                let k = riccati_core::system::packed_index(i, j, n);
                assert_eq!(dense[i * n + j], packed[k]);
            }
        }
        assert_eq!(super::pack(&super::unpack(&packed, n)), packed);
    }
}

#[cfg(test)]
mod tests {
    use super::near;

    #[test]
    fn near_holds_numbers_within_the_tolerance_and_text_exactly() {
        let doc = "| f64-discrete | 164.8 | 4 | 55.9 |\n| f64 | `sdre` | 631 k | 66 Hz |";
        // the figures of a build at another path
        assert!(near(
            doc,
            "| f64-discrete | 164.4 | 4 | 55.9 |\n| f64 | `sdre` | 630 k | 66 Hz |",
            0.01
        ));
        assert!(near(doc, doc, 0.0));
        // a figure 3 % off, a changed word, a number become text
        assert!(!near(
            doc,
            "| f64-discrete | 169.7 | 4 | 55.9 |\n| f64 | `sdre` | 631 k | 66 Hz |",
            0.01
        ));
        assert!(!near(
            doc,
            "| f64-discrete | 164.8 | 4 | 55.9 |\n| f64 | `flow` | 631 k | 66 Hz |",
            0.01
        ));
        assert!(!near(
            doc,
            "| f64-discrete | 164.8 | 4 | 55.9 |\n| f64 | `sdre` | – k | 66 Hz |",
            0.01
        ));
        // one unit of the last printed digit: 0.68 and 0.69 ms, not 0.70
        assert!(near("0.68 ms", "0.69 ms", 0.0));
        assert!(!near("0.68 ms", "0.70 ms", 0.0));
        // a version string is not a number: compared as text
        assert!(!near("rustc 1.95.0", "rustc 1.95.1", 0.5));
        // an added row
        assert!(!near("| a | 1 |", "| a | 1 |\n| b | 2 |", 0.01));
        // an exponent is part of its number: 1.5e-14 is not near 1.5e-15
        assert!(!near("1.5e-14", "1.5e-15", 0.01));
        assert!(near("1.5e-14", "1.6e-14", 0.0));
        // digits in words and hashes are text
        assert!(!near("f64 mps2 59807616e", "f32 mps2 59807616e", 0.5));
        assert!(!near("commit 59807616e", "commit 59807617e", 0.5));
        assert!(near("f64 | 631 k.", "f64 | 630 k.", 0.01));
        assert!(!near(
            "(59807616e 2026-04-14)",
            "(59807616e 2026-04-15)",
            0.5
        ));
        // cases of an independent audit: the same form is required, so
        // neither an exponent nor a moved decimal point passes
        for (x, y) in [
            ("1e-14", "1e-15"),
            ("1e5", "1e-5"),
            ("164.8", "1e4"),
            ("1 ms", "0.1 ms"),
            ("0.68", "0e68"),
            ("0.16", "0.1"),
            ("29.4", "29.04"),
            ("1690 k", "1E690 k"),
            ("1e99999999999", "1e1"),
            ("1e-99999999999", "1e-9"),
            ("2 000 ticks", "2 0000 ticks"),
            ("2 000 ticks", "2 00 ticks"),
            ("2 000 ticks", "3 000 ticks"),
            ("2026/04/14", "2026/04/15"),
            ("é5", "é6"),
        ] {
            assert!(!near(x, y, 0.01), "{x} near {y}");
            assert!(!near(y, x, 0.01), "{y} near {x}");
        }
        assert!(near("2 000 ticks", "2 010 ticks", 0.01));
        assert!(near("1e400", "1e400", 0.01));
        assert!(near("1.5e-2147483648", "1.5e-2147483648", 0.01));
        assert!(near("536 Hz | 13114 Hz", "533 Hz | 13000 Hz", 0.01));
        assert!(near("9.9e-15", "1.0e-14", 0.0));
    }
}
