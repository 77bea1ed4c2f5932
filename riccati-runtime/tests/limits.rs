//! The joints' limits: the Panda's `<limit>` elements (read here from the
//! URDF text, independently of the importer) reach the generated module's
//! `EFFORT_LIMIT`, `VELOCITY_LIMIT` and `POSITION_LIMIT`;
//! `Options::with_module_limits` makes them the torque limits and the
//! reference checks; a reference beyond a limit is reported, joint and
//! kind, and still tracked; a torque limit of +∞ is "none".

// each case changes one field of the default options, which reads clearest
// as an assignment
#![allow(clippy::field_reassign_with_default)]

use generated::panda;
use riccati_runtime::{Limit, Options, Reference, Tracker, TrackerError};

riccati_runtime::arm!(Panda = generated::panda);

/// `attr="value"` of a tag's text.
fn attr(tag: &str, name: &str) -> f64 {
    let key = format!(" {name}=\"");
    let at = tag.find(&key).unwrap() + key.len();
    tag[at..at + tag[at..].find('"').unwrap()].parse().unwrap()
}

/// The `<limit>` of each `panda_jointK` (K = 1..7) in the URDF text.
fn urdf_limits() -> Vec<(f64, f64, f64, f64)> {
    let text = include_str!("../../arm-models/urdf/panda.urdf");
    (1..=7)
        .map(|k| {
            let start = text
                .find(&format!("<joint name=\"panda_joint{k}\""))
                .unwrap();
            let body = &text[start..start + text[start..].find("</joint>").unwrap()];
            let lim = &body[body.find("<limit").unwrap()..];
            let lim = &lim[..lim.find('>').unwrap()];
            (
                attr(lim, "effort"),
                attr(lim, "velocity"),
                attr(lim, "lower"),
                attr(lim, "upper"),
            )
        })
        .collect()
}

#[test]
fn the_urdf_limits_reach_the_module_and_the_options() {
    let want = urdf_limits();
    let effort = panda::EFFORT_LIMIT.unwrap();
    let velocity = panda::VELOCITY_LIMIT.unwrap();
    let position = panda::POSITION_LIMIT.unwrap();
    for (i, (e, v, lo, hi)) in want.iter().enumerate() {
        assert_eq!((effort[i], velocity[i]), (*e, *v), "joint {i}");
        assert_eq!(position[i], [*lo, *hi], "joint {i}");
    }
    let o = Options::<7>::default().with_module_limits(Panda);
    assert_eq!(o.torque_limit, Some(effort));
    assert_eq!(o.velocity_limit, Some(velocity));
    assert_eq!(o.position_limit, Some(position));
    // the default stays unlimited (see with_module_limits for why)
    assert_eq!(Options::<7>::default().torque_limit, None);
}

#[test]
fn a_reference_beyond_a_limit_is_reported_and_still_tracked() {
    let position = panda::POSITION_LIMIT.unwrap();
    // the middle of every range, at rest
    let mid: Vec<f64> = position.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect();
    let mut x = [0.0; 14];
    x[..7].copy_from_slice(&mid);
    let options = Options::<7>::default().with_module_limits(Panda);
    let mut t = Tracker::new(Panda, panda::Params::default(), &x, options).unwrap();
    let at = |x: [f64; 14]| Reference { x, qdd: [0.0; 7] };
    let inside = t.step(&x, &at(x), 1e-3).unwrap();
    assert_eq!(inside.reference_beyond, None);
    // joint 4's range is [-3.0718, -0.0698]: q4 = 0 is outside
    let mut r = x;
    r[3] = 0.0;
    let s = t.step(&x, &at(r), 1e-3).unwrap();
    assert_eq!(s.reference_beyond, Some((3, Limit::Position)));
    assert!(s.u.iter().all(|v| v.is_finite()));
    // joint 6 faster than 2.61 rad/s
    let mut r = x;
    r[7 + 5] = -2.7;
    let s = t.step(&x, &at(r), 1e-3).unwrap();
    assert_eq!(s.reference_beyond, Some((5, Limit::Velocity)));
    // both: the position of the lower joint is reported first
    r[1] = 2.0;
    let s = t.step(&x, &at(r), 1e-3).unwrap();
    assert_eq!(s.reference_beyond, Some((1, Limit::Position)));
}

#[test]
fn limits_are_validated_and_infinity_is_none() {
    let x = [
        0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ];
    let p = panda::Params::default();
    let with = |o: Options<7>| Tracker::new(Panda, p, &x, o).map(|_| ());
    let mut o = Options::<7>::default();
    o.torque_limit = Some([f64::INFINITY; 7]);
    assert_eq!(with(o), Ok(()));
    o.torque_limit = Some([87.0, 87.0, f64::NAN, 87.0, 12.0, 12.0, 12.0]);
    assert_eq!(with(o), Err(TrackerError::BadTorqueLimit { joint: 2 }));
    let mut o = Options::<7>::default();
    let mut pl = [[-1.0, 1.0]; 7];
    pl[4] = [1.0, 1.0];
    o.position_limit = Some(pl);
    assert_eq!(with(o), Err(TrackerError::BadJointLimit { joint: 4 }));
    let mut o = Options::<7>::default();
    o.velocity_limit = Some([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0]);
    assert_eq!(with(o), Err(TrackerError::BadJointLimit { joint: 6 }));
    // an infinite torque limit never saturates
    let mut o = Options::<7>::default();
    o.torque_limit = Some([f64::INFINITY; 7]);
    let mut t = Tracker::new(Panda, p, &x, o).unwrap();
    let mut r = x;
    r[0] = 3.0;
    let s = t
        .step(
            &x,
            &Reference {
                x: r,
                qdd: [0.0; 7],
            },
            1e-3,
        )
        .unwrap();
    assert!(!s.saturated);
}
