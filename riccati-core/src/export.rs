//! A model exactly as written, as JSON fields, for independent tools (the
//! CasADi scripts rebuild the model from these source texts alone).

use std::fmt::Write as _;

use crate::emit::functions::FUNCTIONS;
use crate::model::{Model, Weight};

/// A JSON number (`null` when not finite).
pub fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        "null".into()
    }
}

/// A JSON string.
pub fn string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A JSON array of numbers.
pub fn nums(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")
    )
}

/// The list of generated functions (`emit::functions::FUNCTIONS`) as a
/// JSON array, leaving out the Jacobians when `jacobians` is false.
pub fn functions(jacobians: bool) -> String {
    let items: Vec<String> = FUNCTIONS
        .iter()
        .filter(|f| jacobians || !f.jacobian)
        .map(|f| {
            let args: Vec<String> = f.args.iter().map(|a| a.name.to_string()).collect();
            let outs: Vec<String> = f.outputs.iter().map(|o| f.output_name(o)).collect();
            format!(
                "{{\"name\": {}, \"args\": {}, \"outputs\": {}, \"jacobian\": {}, \"benchmarked\": {}}}",
                string(f.name),
                strings(&args),
                strings(&outs),
                f.jacobian,
                f.benchmarked
            )
        })
        .collect();
    format!("[{}]", items.join(", "))
}

/// A JSON array of strings.
pub fn strings(v: &[String]) -> String {
    format!(
        "[{}]",
        v.iter().map(|s| string(s)).collect::<Vec<_>>().join(", ")
    )
}

fn kind(w: &Weight) -> &'static str {
    match w {
        Weight::Diag(_) => "diag",
        Weight::Full(_) => "full",
    }
}

/// The model's fields (`"model": .., "source": .., ...`), without braces.
pub fn model_fields(model: &Model, source_label: &str) -> String {
    let src = &model.source;
    let matrix = |m: &Vec<Vec<String>>| {
        format!(
            "[{}]",
            m.iter().map(|r| strings(r)).collect::<Vec<_>>().join(", ")
        )
    };
    let dense = |m: Vec<Vec<f64>>| {
        format!(
            "[{}]",
            m.iter().map(|r| nums(r)).collect::<Vec<_>>().join(", ")
        )
    };
    let kinematics = src.kinematics.as_ref().map_or("null".into(), |k| {
        let links: Vec<String> = k
            .links
            .iter()
            .map(|l| {
                format!(
                    "{{\"joint\": {}, \"dh\": {}, \"xyz\": {}, \"rpy\": {}, \"axis\": {}, \"mass\": {}, \"com\": {}, \"inertia\": {}, \"armature\": {}, \"damping\": {}, \"friction\": {}, \"friction_width\": {}}}",
                    string(&l.joint),
                    strings(&l.dh),
                    strings(&l.xyz),
                    strings(&l.rpy),
                    strings(&l.axis),
                    string(&l.mass),
                    strings(&l.com),
                    strings(&l.inertia),
                    string(&l.armature),
                    string(&l.damping),
                    string(&l.friction),
                    string(&l.friction_width),
                )
            })
            .collect();
        format!(
            "{{\"gravity\": {}, \"convention\": {}, \"links\": [\n  {}\n]}}",
            strings(&k.gravity),
            string(&k.convention),
            links.join(",\n  ")
        )
    });
    format!(
        "\"functions\": {},\n\"kinematics\": {kinematics},\n\"jacobians\": {},\n\"model\": {},\n\"source\": {},\n\"joints\": {},\n\"velocities\": {},\n\"params\": [{}],\n\"mass\": {},\n\"coriolis\": {},\n\"gravity\": {},\n\"potential\": {},\n\"q_weight\": {},\n\"q_weight_kind\": {},\n\"r_weight\": {},\n\"r_weight_kind\": {}",
        functions(model.jacobians),
        model.jacobians,
        string(&model.name),
        string(source_label),
        strings(&model.joints),
        strings(&model.joints.iter().map(|j| format!("d{j}")).collect::<Vec<_>>()),
        model
            .params
            .iter()
            .map(|(k, v)| format!("[{}, {}]", string(k), num(*v)))
            .collect::<Vec<_>>()
            .join(", "),
        matrix(&src.mass),
        src.coriolis.as_ref().map_or("null".into(), matrix),
        src.gravity.as_ref().map_or("null".into(), |g| strings(g)),
        src.potential.as_ref().map_or("null".into(), |v| string(v)),
        dense(model.q_weight.dense()),
        string(kind(&model.q_weight)),
        dense(model.r_weight.dense()),
        string(kind(&model.r_weight)),
    )
}
