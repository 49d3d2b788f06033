//! The shipped model's numbers against the reference's tables, typed here from gh2010.md (A.1
//! segments, A.4 ground contact, A.5 initial state, B.1 muscle-tendon units), so that a typo in a
//! model file, which every dynamics test would take as given (the MuJoCo oracle is built from the
//! same segments.toml), is caught against the source. B.2-B.4 are in muscle_curves.rs, A.3 in
//! contact.rs.

use reflexgait_core::model::{Model, MUSCLE_NAMES};

fn model() -> Model {
    reflexgait_core::load(None, "gh2010", Some("paper"), &[]).expect("paper model loads")
}

/// The file's number is the reference's, to the rounding of a decimal written in a TOML file.
fn same(what: &str, got: f64, want: f64) {
    assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "{}: {} in the model, {} in the reference", what, got, want);
}

#[test]
fn segments_are_the_reference_table_a1() {
    let m = model();
    same("g", m.gravity, 9.81);
    // (mass kg, inertia kg m^2, length m, COM from the proximal joint m)
    for (name, s, want) in [
        ("HAT", &m.hat, (53.5, 3.0, 0.8, 0.35)),
        ("thigh", &m.thigh, (8.5, 0.15, 0.5, 0.20)),
        ("shank", &m.shank, (3.5, 0.05, 0.5, 0.20)),
    ] {
        same(&format!("{} mass", name), s.mass, want.0);
        same(&format!("{} inertia", name), s.inertia, want.1);
        same(&format!("{} length", name), s.length, want.2);
        same(&format!("{} COM", name), s.com, want.3);
    }
    let f = &m.foot;
    for (what, got, want) in [("foot mass", f.mass, 1.25), ("foot inertia", f.inertia, 0.005), ("foot length", f.length, 0.20),
                              ("ankle from ball", f.ankle_from_ball, 0.16), ("foot COM from ball", f.com_from_ball, 0.14)] {
        same(what, got, want);
    }
    same("total mass", m.hat.mass + 2.0 * (m.thigh.mass + m.shank.mass + m.foot.mass), 80.0);
}

#[test]
fn ground_contact_is_the_reference_table_a4() {
    let c = &model().contact;
    // k_y = BW / 1 cm and k_x = BW / 10 cm, BW = 80 kg * 9.81 m/s^2
    same("k_y", c.stiffness_y, 80.0 * 9.81 / 0.01);
    same("k_x", c.stiffness_x, 80.0 * 9.81 / 0.1);
    same("v_y,max", c.max_relax_speed_y, 0.03);
    same("v_x,max", c.max_relax_speed_x, 0.03);
    same("mu_sl", c.mu_slide, 0.8);
    same("mu_st", c.mu_stick, 0.9);
    same("v_lim", c.v_stick, 0.01);
}

#[test]
fn the_start_is_the_reference_table_a5() {
    let m = model();
    same("v_x0", m.init.forward_speed, 1.3);
    assert_eq!(m.init.stance_side, 0, "the left leg starts in stance");
    let deg = |a: [f64; 3]| a.map(f64::to_degrees);
    for (side, want) in [(0, [85.0, 175.0, 175.0]), (1, [90.0, 175.0, 140.0])] {
        for (j, (got, want)) in deg(m.init.angles[side]).into_iter().zip(want).enumerate() {
            same(&format!("side {} joint {} [deg]", side, j), got, want);
        }
    }
    same("preA", m.muscle_shared.act_init, 0.01);
}

#[test]
fn muscle_tendon_units_are_the_reference_table_b1() {
    let m = model();
    // (F_max N, v_max l_opt/s, l_opt m, l_slack m)
    let table = [
        ("sol", 4000.0, 6.0, 0.04, 0.26),
        ("ta", 800.0, 12.0, 0.06, 0.24),
        ("gas", 1500.0, 12.0, 0.05, 0.40),
        ("vas", 6000.0, 12.0, 0.08, 0.23),
        ("ham", 3000.0, 12.0, 0.10, 0.31),
        ("glu", 1500.0, 12.0, 0.11, 0.13),
        ("hfl", 2000.0, 12.0, 0.11, 0.10),
    ];
    assert_eq!(m.muscles.len(), 7);
    for (name, f_max, v_max, l_opt, l_slack) in table {
        let i = MUSCLE_NAMES.iter().position(|n| *n == name).unwrap();
        let mp = &m.muscles[i];
        assert_eq!(mp.name, name);
        same(&format!("{} F_max", name), mp.f_max, f_max);
        same(&format!("{} v_max", name), mp.v_max, v_max);
        same(&format!("{} l_opt", name), mp.l_opt, l_opt);
        same(&format!("{} l_slack", name), mp.l_slack, l_slack);
    }
}
