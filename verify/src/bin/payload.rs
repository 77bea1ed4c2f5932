//! `payload --out DIR`: a payload set at run time, for the Pinocchio check.
//!
//! The shipped UR5 keeps its last body's inertial data as parameters
//! (`m6`, `c6x..c6z`, `i6xx..i6zz`, in the `wrist_3_link` frame). This
//! attaches a 1 kg point mass 0.1 m off the flange (the URDF's `tool0`
//! frame: 0.0823 m along `wrist_3_link`'s y, its z axis along that y; so
//! the point is (0, 0.1823, 0) in `wrist_3_link`) the way a user does at
//! run time: the parallel-axis merge into those parameters, no
//! regeneration. It writes `DIR/ur5_payload.json` (the model with the
//! merged parameter values, the payload as attached, and the generated M,
//! C, G, inverse dynamics and q̈ at 240 states, in the format of `verify export`), and
//! `tests/pinocchio/check.py` attaches the same mass to the `tool0` frame
//! of Pinocchio's own parse of the URDF.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use generated::arm::{Arm, Function, Inputs};
use generated::registry::Ur5;
use generated::ur5;
use riccati_core::export::{nums, string};
use riccati_core::rng::Rng;

/// The payload: mass (kg), and its position in the `wrist_3_link` frame.
const MASS: f64 = 1.0;
const AT: [f64; 3] = [0.0, 0.0823 + 0.1, 0.0];

/// `p` with a point mass `m` at `at` merged into the last body
/// (parallel-axis theorem about the new centre of mass).
fn with_payload(p: ur5::Params, m: f64, at: [f64; 3]) -> ur5::Params {
    let m0 = p.m6;
    let c0 = [p.c6x, p.c6y, p.c6z];
    let mt = m0 + m;
    let c: [f64; 3] = std::array::from_fn(|k| (m0 * c0[k] + m * at[k]) / mt);
    let mut i = [
        [p.i6xx, p.i6xy, p.i6xz],
        [p.i6xy, p.i6yy, p.i6yz],
        [p.i6xz, p.i6yz, p.i6zz],
    ];
    for (mass, pos) in [(m0, c0), (m, at)] {
        let d: [f64; 3] = std::array::from_fn(|k| pos[k] - c[k]);
        let dd: f64 = d.iter().map(|x| x * x).sum();
        for r in 0..3 {
            for s in 0..3 {
                let delta = if r == s { 1.0 } else { 0.0 };
                i[r][s] += mass * (dd * delta - d[r] * d[s]);
            }
        }
    }
    ur5::Params {
        m6: mt,
        c6x: c[0],
        c6y: c[1],
        c6z: c[2],
        i6xx: i[0][0],
        i6xy: i[0][1],
        i6xz: i[0][2],
        i6yy: i[1][1],
        i6yz: i[1][2],
        i6zz: i[2][2],
        ..p
    }
}

fn run(out: &Path) -> Result<PathBuf, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let file = root.join("arm-models/src/ur5.rs");
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let label = "arm-models/src/ur5.rs";
    let mut model = riccati_core::models_from_file(&text)
        .map_err(|e| e.render(label))?
        .remove(0);
    let p = with_payload(ur5::Params::default(), MASS, AT);
    // the model's parameter list as the check reads it: the merged values
    let merged = [
        ("m6", p.m6),
        ("c6x", p.c6x),
        ("c6y", p.c6y),
        ("c6z", p.c6z),
        ("i6xx", p.i6xx),
        ("i6xy", p.i6xy),
        ("i6xz", p.i6xz),
        ("i6yy", p.i6yy),
        ("i6yz", p.i6yz),
        ("i6zz", p.i6zz),
    ];
    for (name, v) in merged {
        let slot = model
            .params
            .iter_mut()
            .find(|(n, _)| n == name)
            .ok_or_else(|| format!("{label}: no parameter `{name}` (re-import the UR5)"))?;
        slot.1 = v;
    }
    let n = ur5::DOF;
    let mut rng = Rng::new(7);
    let mut samples = Vec::new();
    for _ in 0..240 {
        let x: Vec<f64> = (0..2 * n)
            .map(|i| {
                if i < n {
                    rng.uniform(-3.2, 3.2)
                } else {
                    rng.uniform(-3.0, 3.0)
                }
            })
            .collect();
        let u: Vec<f64> = (0..n).map(|_| rng.uniform(-10.0, 10.0)).collect();
        let s = vec![0.0; ur5::RICCATI];
        let inputs = Inputs {
            x: &x,
            x_ref: &x,
            u: &u,
            s: &s,
            ds: &s,
        };
        let mut values = Vec::new();
        for f in [
            Function::MassMatrix,
            Function::CoriolisMatrix,
            Function::Gravity,
            Function::InverseDynamics,
            Function::Dynamics,
        ] {
            let v = <Ur5 as Arm>::eval(&p, f, &inputs).ok_or("wrong input sizes")?;
            values.push(format!("{}: {}", string(f.name()), nums(&v)));
        }
        samples.push(format!(
            "{{\"x\": {}, \"u\": {}, \"values\": {{{}}}}}",
            nums(&x),
            nums(&u),
            values.join(", ")
        ));
    }
    let json = format!(
        "{{\n{},\n\"payload\": {{\"mass\": {MASS:?}, \"frame\": \"tool0\", \"offset\": [0.0, 0.0, 0.1], \"at_in_body\": {}}},\n\"samples\": [\n{}\n]\n}}\n",
        riccati_core::export::model_fields(&model, label),
        nums(&AT),
        samples.join(",\n")
    );
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let path = out.join("ur5_payload.json");
    std::fs::write(&path, json).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = match args.as_slice() {
        [flag, dir] if flag == "--out" => PathBuf::from(dir),
        _ => {
            eprintln!("usage: payload --out DIR");
            return ExitCode::from(2);
        }
    };
    match run(&out) {
        Ok(path) => {
            println!("{}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
        }
    }
}
