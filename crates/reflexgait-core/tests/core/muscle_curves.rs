//! Muscle-tendon unit curves, geometry and activation against the reference (gh2010.md B.2-B.4).

use reflexgait_core::mechanics::{self, NQ};
use reflexgait_core::model::{Model, MUSCLE_NAMES};
use reflexgait_core::muscle::*;
use reflexgait_core::Data;

fn model() -> Model {
    reflexgait_core::load(None, "gh2010", Some("paper"), &[]).expect("paper model loads")
}

fn idx(name: &str) -> usize {
    MUSCLE_NAMES.iter().position(|n| *n == name).unwrap()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

// ------------------------------------------------------------------ curves (B.3)

#[test]
fn shared_constants_are_the_reference_values() {
    let sh = model().muscle_shared;
    assert_eq!(sh.w, 0.56);
    assert!(close(sh.c, 0.05f64.ln(), 1e-15));
    assert_eq!(sh.n, 1.5);
    assert_eq!(sh.k, 5.0);
    assert_eq!(sh.eps_ref, 0.04);
    assert_eq!(sh.eps_pe, 0.56);
    assert_eq!(sh.eps_be, 0.28);
    assert_eq!(sh.tau_act, 0.01);
    assert_eq!(sh.act_init, 0.01);
    assert_eq!(sh.f_l_min, 0.001);
    assert_eq!(sh.f_v_max, 1.5);
}

#[test]
fn force_length_peak_width_and_floor() {
    let sh = model().muscle_shared;
    assert_eq!(force_length(1.0, &sh), 1.0);
    assert!(close(force_length(1.0 + sh.w, &sh), 0.05, 1e-12), "f_L(1+w) = {}", force_length(1.0 + sh.w, &sh));
    assert!(close(force_length(1.0 - sh.w, &sh), 0.05, 1e-12), "f_L(1-w) = {}", force_length(1.0 - sh.w, &sh));
    // symmetric about l_opt, and below 1 elsewhere
    for i in 1..50 {
        let d = i as f64 * 0.02;
        let (a, b) = (force_length(1.0 + d, &sh), force_length(1.0 - d, &sh));
        assert!(close(a, b, 1e-14));
        assert!(a < 1.0 && a >= sh.f_l_min);
    }
    // the cubic of B.3: half the width from l_opt gives 0.05^(1/8)
    assert!(close(force_length(1.0 + 0.28, &sh), 0.05f64.powf(0.125), 1e-14));
    assert!(close(force_length(1.0 - 0.14, &sh), 0.05f64.powf(1.0 / 64.0), 1e-14));
    // far from l_opt the curve is floored at f_l_min
    assert_eq!(force_length(3.0, &sh), sh.f_l_min);
    assert_eq!(force_length(0.0, &sh), sh.f_l_min);
    assert_eq!(force_length(-1.0, &sh), sh.f_l_min);
}

#[test]
fn series_elastic_force() {
    let m = model();
    let sh = &m.muscle_shared;
    for mp in &m.muscles {
        let l_se = mp.l_slack * (1.0 + sh.eps_ref);
        let f = series_force(l_se, mp, sh);
        assert!(close(f, mp.f_max, 1e-9 * mp.f_max), "{}: F_SE(eps_ref) = {} != F_max {}", mp.name, f, mp.f_max);
        // quadratic in strain: half the strain gives a quarter of F_max
        let f2 = series_force(mp.l_slack * (1.0 + 0.5 * sh.eps_ref), mp, sh);
        assert!(close(f2, 0.25 * mp.f_max, 1e-9 * mp.f_max));
        // slack tendon carries nothing
        assert_eq!(series_force(mp.l_slack, mp, sh), 0.0);
        assert_eq!(series_force(0.9 * mp.l_slack, mp, sh), 0.0);
        assert_eq!(series_force(0.0, mp, sh), 0.0);
    }
}

#[test]
fn parallel_and_buffer_elasticity_ranges() {
    let m = model();
    let sh = &m.muscle_shared;
    for mp in &m.muscles {
        let lo = mp.l_opt;
        // PE: zero up to l_opt, positive beyond; F_max at l_opt (1 + eps_pe)
        for x in [0.1, 0.44, 0.5, 0.9, 1.0] {
            assert_eq!(parallel_force(x * lo, mp, sh), 0.0, "{} PE at {}", mp.name, x);
        }
        for x in [1.0001, 1.1, 1.5] {
            assert!(parallel_force(x * lo, mp, sh) > 0.0, "{} PE at {}", mp.name, x);
        }
        assert!(close(parallel_force(lo * (1.0 + sh.eps_pe), mp, sh), mp.f_max, 1e-9 * mp.f_max));
        // quadratic in the stretch beyond l_opt: half of eps_pe gives a quarter of F_max
        assert!(close(parallel_force(lo * (1.0 + 0.5 * 0.56), mp, sh), 0.25 * mp.f_max, 1e-9 * mp.f_max));
        // BE: zero from (1 - w) l_opt up, positive below; F_max at l_min - eps_be l_opt
        let l_min = (1.0 - sh.w) * lo;
        for l in [l_min, 0.5 * lo, lo, 1.5 * lo] {
            assert_eq!(buffer_force(l, mp, sh), 0.0, "{} BE at {}", mp.name, l / lo);
        }
        for l in [l_min * 0.999, 0.3 * lo, 0.1 * lo] {
            assert!(buffer_force(l, mp, sh) > 0.0, "{} BE at {}", mp.name, l / lo);
        }
        assert!(close(buffer_force(l_min - sh.eps_be * lo, mp, sh), mp.f_max, 1e-9 * mp.f_max));
    }
}

#[test]
fn force_velocity_forward_values() {
    let sh = model().muscle_shared;
    assert_eq!(force_velocity(0.0, &sh), 1.0);
    assert!(close(force_velocity(-1.0, &sh), 0.0, 1e-15));
    assert!(close(force_velocity(1.0, &sh), sh.n, 1e-15));
    // just above zero the eccentric branch also starts at 1
    assert!(close(force_velocity(1e-12, &sh), 1.0, 1e-9));
    // the ends hold for any curvature: inside, B.3 with K = 5, N = 1.5 and 7.56 written out
    for v in [-0.9, -0.5, -0.1] {
        assert!(close(force_velocity(v, &sh), (1.0 + v) / (1.0 - 5.0 * v), 1e-15), "f_V({})", v);
    }
    for v in [0.1, 0.5, 0.9] {
        assert!(close(force_velocity(v, &sh), 1.5 + 0.5 * (v - 1.0) / (7.56 * 5.0 * v + 1.0), 1e-15), "f_V({})", v);
    }
    for f in [0.1, 0.5, 0.9] {
        assert!(close(inverse_force_velocity(f, &sh), (f - 1.0) / (5.0 * f + 1.0), 1e-15), "v({})", f);
    }
    for f in [1.1, 1.3, 1.45] {
        assert!(close(inverse_force_velocity(f, &sh), (f - 1.0) / (7.56 * 5.0 * (1.5 - f) + 0.5), 1e-15), "v({})", f);
    }
}

#[test]
fn force_velocity_inverse_of_forward_both_branches() {
    let sh = model().muscle_shared;
    let n = 2000;
    for i in 0..=n {
        let v = -1.0 + 2.0 * i as f64 / n as f64;
        let f = force_velocity(v, &sh);
        let v2 = inverse_force_velocity(f, &sh);
        assert!(close(v2, v, 1e-9), "v = {} -> f_V = {} -> v = {}", v, f, v2);
    }
    assert_eq!(inverse_force_velocity(1.0, &sh), 0.0);
    assert!(close(inverse_force_velocity(0.0, &sh), -1.0, 1e-15));
    assert!(close(inverse_force_velocity(sh.n, &sh), 1.0, 1e-15));
    // clamps: below 0 acts as 0, above f_v_max as f_v_max
    assert_eq!(inverse_force_velocity(-3.0, &sh), inverse_force_velocity(0.0, &sh));
    assert_eq!(inverse_force_velocity(7.0, &sh), inverse_force_velocity(sh.f_v_max, &sh));
}

#[test]
fn force_velocity_monotone_increasing() {
    let sh = model().muscle_shared;
    let mut prev = f64::NEG_INFINITY;
    let mut prev_v = f64::NEG_INFINITY;
    for i in 0..=4000 {
        let v = -1.0 + 3.0 * i as f64 / 4000.0;
        let f = force_velocity(v, &sh);
        assert!(f > prev, "f_V not increasing at v = {}", v);
        prev = f;
    }
    for i in 0..=3000 {
        let f = 1.5 * i as f64 / 3000.0;
        let v = inverse_force_velocity(f, &sh);
        assert!(v > prev_v, "inverse f_V not increasing at f = {}", f);
        prev_v = v;
    }
}

// ------------------------------------------------------------------ geometry (B.4)

#[test]
fn mtu_length_at_reference_angles() {
    let m = model();
    for mp in &m.muscles {
        let mut phi = [1.0, 2.0, 2.5];
        for j in &mp.joints {
            phi[j.joint] = j.phi_ref;
        }
        assert_eq!(mtu_length(mp, &phi), mp.l_opt + mp.l_slack, "{}", mp.name);
    }
}

#[test]
fn muscle_geometry_is_the_reference_table() {
    // (muscle, joint, r0, phi_max deg or None for a constant arm, phi_ref deg, rho, s)
    type Row<'a> = (&'a str, usize, f64, Option<f64>, f64, f64, f64);
    let table: [Row; 9] = [
        ("sol", 0, 0.05, Some(110.0), 80.0, 0.5, -1.0),
        ("ta", 0, 0.04, Some(80.0), 110.0, 0.7, 1.0),
        ("gas", 0, 0.05, Some(110.0), 80.0, 0.7, -1.0),
        ("gas", 1, 0.05, Some(140.0), 165.0, 0.7, 1.0),
        ("vas", 1, 0.06, Some(165.0), 125.0, 0.7, -1.0),
        ("ham", 1, 0.05, Some(180.0), 180.0, 0.7, 1.0),
        ("ham", 2, 0.08, None, 155.0, 0.7, -1.0),
        ("glu", 2, 0.10, None, 150.0, 0.5, -1.0),
        ("hfl", 2, 0.10, None, 180.0, 0.5, 1.0),
    ];
    let m = model();
    for (name, joint, r0, phi_max, phi_ref, rho, s) in table {
        let mp = &m.muscles[idx(name)];
        let j = mp.joints.iter().find(|j| j.joint == joint).unwrap_or_else(|| panic!("{} does not cross joint {}", name, joint));
        assert_eq!(j.r0, r0, "{} r0", name);
        assert_eq!(j.variable, phi_max.is_some(), "{} lever kind", name);
        if let Some(pm) = phi_max {
            assert!(close(j.phi_max, pm.to_radians(), 1e-12), "{} phi_max", name);
        }
        assert!(close(j.phi_ref, phi_ref.to_radians(), 1e-12), "{} phi_ref", name);
        assert_eq!(j.rho, rho, "{} rho", name);
        assert_eq!(j.s, s, "{} s", name);
    }
    let crossings: usize = m.muscles.iter().map(|mp| mp.joints.len()).sum();
    assert_eq!(crossings, 9);
    // the laws of B.4 with the table's numbers: r = r0 cos(phi - phi_max) at ankle and knee, r0 at
    // the hip; l_MTU = l_opt + l_slack + sum s rho r0 [sin(phi - phi_max) - sin(phi_ref - phi_max)]
    // (the hip's bracket phi - phi_ref). VAS at 135 deg: 0.06 cos(-30 deg); HFL at any angle 0.10
    let vas = &m.muscles[idx("vas")];
    let r = lever_arm(&vas.joints[0], 135f64.to_radians());
    assert!(close(r, 0.06 * 30f64.to_radians().cos(), 1e-15), "VAS arm {}", r);
    assert_eq!(lever_arm(&m.muscles[idx("hfl")].joints[0], 2.0), 0.10);
    let phi = [95f64.to_radians(), 150f64.to_radians(), 160f64.to_radians()];
    let rad = f64::to_radians;
    let gas = &m.muscles[idx("gas")];
    let want = gas.l_opt + gas.l_slack - 0.7 * 0.05 * ((rad(95.0) - rad(110.0)).sin() - (rad(80.0) - rad(110.0)).sin())
        + 0.7 * 0.05 * ((rad(150.0) - rad(140.0)).sin() - (rad(165.0) - rad(140.0)).sin());
    assert!(close(mtu_length(gas, &phi), want, 1e-15), "GAS l_MTU");
    let ham = &m.muscles[idx("ham")];
    let want = ham.l_opt + ham.l_slack + 0.7 * 0.05 * ((rad(150.0) - rad(180.0)).sin() - 0.0) - 0.7 * 0.08 * (rad(160.0) - rad(155.0));
    assert!(close(mtu_length(ham, &phi), want, 1e-15), "HAM l_MTU");
}

/// tau = -s r(phi) F at every joint of muscle `name` for F = 1 N.
fn torques(m: &Model, name: &str, phi: &[f64; 3]) -> [Option<f64>; 3] {
    let mp = &m.muscles[idx(name)];
    let mut t = [None; 3];
    for j in &mp.joints {
        t[j.joint] = Some(-j.s * lever_arm(j, phi[j.joint]) * 1.0);
    }
    t
}

#[test]
fn torque_directions_at_a_normal_pose() {
    let m = model();
    let phi = [90f64.to_radians(), 170f64.to_radians(), 170f64.to_radians()];
    let (a, k, h) = (0, 1, 2);
    let t = |n: &str| torques(&m, n, &phi);
    assert!(t("sol")[a].unwrap() > 0.0, "SOL plantarflexes");
    assert!(t("sol")[k].is_none() && t("sol")[h].is_none());
    assert!(t("ta")[a].unwrap() < 0.0, "TA dorsiflexes");
    assert!(t("gas")[a].unwrap() > 0.0, "GAS plantarflexes");
    assert!(t("gas")[k].unwrap() < 0.0, "GAS flexes the knee");
    assert!(t("vas")[k].unwrap() > 0.0, "VAS extends the knee");
    assert!(t("ham")[h].unwrap() > 0.0, "HAM extends the hip");
    assert!(t("ham")[k].unwrap() < 0.0, "HAM flexes the knee");
    assert!(t("glu")[h].unwrap() > 0.0, "GLU extends the hip");
    assert!(t("hfl")[h].unwrap() < 0.0, "HFL flexes the hip");
}

#[test]
fn length_change_consistent_with_torque() {
    // virtual work: tau dphi = -F dl_MTU / rho-scaling, so dl/dphi = -rho tau / F = s rho r(phi):
    // a muscle that increases phi gets shorter as phi increases
    let m = model();
    let h = 1e-6;
    for pose in [[90.0, 170.0, 170.0], [75.0, 120.0, 150.0], [115.0, 178.0, 200.0]] {
        let phi: [f64; 3] = pose.map(|d: f64| d.to_radians());
        for mp in &m.muscles {
            let tau = torques(&m, &mp.name, &phi);
            for j in &mp.joints {
                let (mut p1, mut p2) = (phi, phi);
                p1[j.joint] -= h;
                p2[j.joint] += h;
                let dl = (mtu_length(mp, &p2) - mtu_length(mp, &p1)) / (2.0 * h);
                let t = tau[j.joint].unwrap();
                assert!(dl * t < 0.0, "{} joint {} at {:?}: dl/dphi = {}, tau = {}", mp.name, j.joint, pose, dl, t);
                assert!(close(dl, -j.rho * t, 1e-7), "{} joint {}: dl/dphi = {} vs -rho tau/F = {}", mp.name, j.joint, dl, -j.rho * t);
            }
        }
    }
}

#[test]
fn positive_joint_torque_increases_the_interior_angle() {
    // the torque convention of the muscles (positive = increases phi) must be the one the
    // mechanics apply: from rest, a positive torque at one joint accelerates that joint's angle
    // up (gravity alone gives no relative acceleration at zero velocity)
    let m = model();
    let d = Data::new(&m);
    let v = [0.0; NQ];
    let base = mechanics::forward_dynamics(&m, &d.q, &v, &[[0.0; 3]; 2]).unwrap();
    for side in 0..2 {
        for j in 0..3 {
            let mut tau = [[0.0; 3]; 2];
            tau[side][j] = 10.0;
            let acc = mechanics::forward_dynamics(&m, &d.q, &v, &tau).unwrap();
            let rel: Vec<f64> = (0..NQ).map(|i| acc[i] - base[i]).collect();
            // phi_dot for the joint: same linear map as Kinematics::phi_dot
            let t = mechanics::LEG_DOF[side];
            let phi_dd = match j {
                0 => rel[t + 1] - rel[t + 2],
                1 => rel[t + 1] - rel[t],
                _ => rel[mechanics::HAT_DOF] - rel[t],
            };
            assert!(phi_dd > 0.0, "side {} joint {}: phi'' = {}", side, j, phi_dd);
        }
    }
}

// ------------------------------------------------------------------ activation and equilibrium

#[test]
fn activation_reaches_one_minus_inverse_e_at_tau() {
    let m = model();
    let sh = &m.muscle_shared;
    let dt = m.sim.dt;
    let n = (sh.tau_act / dt).round() as usize;
    assert!(close(n as f64 * dt, sh.tau_act, 1e-15));
    let decay = (-dt / sh.tau_act).exp();
    let mut a = 0.0;
    for _ in 0..n {
        a = activation_step(a, 1.0, decay);
    }
    assert!(close(a, 1.0 - (-1.0f64).exp(), 1e-9), "A(tau) = {}", a);
    // decay back: from 1 with S = 0, e^-1 after tau
    let mut a = 1.0;
    for _ in 0..n {
        a = activation_step(a, 0.0, decay);
    }
    assert!(close(a, (-1.0f64).exp(), 1e-9));
}

#[test]
fn simulation_advances_activation_exactly() {
    // A(t + dt) = S + (A - S) exp(-dt / tau) with the stimulation of that step
    let m = model();
    let mut d = Data::new(&m);
    let decay = (-m.sim.dt / m.muscle_shared.tau_act).exp();
    for _ in 0..200 {
        let a0 = d.act;
        reflexgait_core::step(&m, &mut d);
        for side in 0..2 {
            for mi in 0..7 {
                let want = d.stim[side][mi] + (a0[side][mi] - d.stim[side][mi]) * decay;
                assert!(close(d.act[side][mi], want, 1e-15), "side {} muscle {}", side, mi);
            }
        }
    }
}

#[test]
fn equilibrium_fiber_length_has_unit_force_velocity() {
    let m = model();
    let sh = &m.muscle_shared;
    let d = Data::new(&m);
    for side in 0..2 {
        for (mi, mp) in m.muscles.iter().enumerate() {
            let a = d.act[side][mi];
            assert_eq!(a, sh.act_init);
            let l_mtu = mtu_length(mp, &d.kin.phi[side]);
            assert_eq!(l_mtu, d.l_mtu[side][mi]);
            let l = d.l_ce[side][mi];
            assert!(l > 0.0 && l < l_mtu, "{} side {}: l_ce = {}", mp.name, side, l);
            let f_se = series_force(l_mtu - l, mp, sh);
            let f_be = buffer_force(l, mp, sh);
            let f_pe = parallel_force(l, mp, sh);
            let f_ce = a * mp.f_max * force_length(l / mp.l_opt, sh);
            let resid = f_se + f_be - f_ce - f_pe;
            let scale = f_se + f_be + f_ce + f_pe;
            assert!(resid.abs() <= 1e-9 * scale, "{} side {}: residual {} of {}", mp.name, side, resid, scale);
            // equivalently f_V = 1, so the fiber starts at rest
            let ev = contraction(a, l, l_mtu, mp, sh);
            assert!(ev.v_ce.abs() <= 1e-9 * mp.v_max * mp.l_opt, "{} side {}: v_ce = {}", mp.name, side, ev.v_ce);
            assert_eq!(ev.force, f_se);
        }
    }
}

#[test]
fn equilibrium_fiber_length_over_poses_and_activations() {
    let m = model();
    let sh = &m.muscle_shared;
    for pose in [[80.0, 150.0, 160.0], [100.0, 178.0, 200.0], [70.0, 100.0, 120.0]] {
        let phi: [f64; 3] = pose.map(|d: f64| d.to_radians());
        for mp in &m.muscles {
            let l_mtu = mtu_length(mp, &phi);
            for a in [0.01, 0.2, 1.0] {
                let l = equilibrium_fiber_length(a, l_mtu, mp, sh);
                let f_ce = a * mp.f_max * force_length(l / mp.l_opt, sh);
                let resid = series_force(l_mtu - l, mp, sh) + buffer_force(l, mp, sh) - f_ce - parallel_force(l, mp, sh);
                let scale = f_ce + series_force(l_mtu - l, mp, sh) + parallel_force(l, mp, sh) + buffer_force(l, mp, sh);
                assert!(resid.abs() <= 1e-9 * scale, "{} at {:?}, A = {}: residual {} of {}", mp.name, pose, a, resid, scale);
            }
        }
    }
}

#[test]
fn simulation_muscle_torque_is_minus_s_r_f() {
    // the torque the simulation applies is the sum of -s r(phi) F over the muscles crossing a joint
    let m = model();
    let mut d = Data::new(&m);
    for _ in 0..400 {
        reflexgait_core::step(&m, &mut d);
        for side in 0..2 {
            let phi = d.kin.phi[side];
            let mut want = [0.0; 3];
            for (mi, mp) in m.muscles.iter().enumerate() {
                for j in &mp.joints {
                    want[j.joint] += -j.s * lever_arm(j, phi[j.joint]) * d.force[side][mi];
                }
            }
            for j in 0..3 {
                assert!(close(d.tau_muscle[side][j], want[j], 1e-9 * (1.0 + want[j].abs())), "side {} joint {}", side, j);
            }
        }
    }
}

#[test]
fn fast_geometry_matches_the_reference_law() {
    // mtu_length_arms (sin/cos expanded; the muscle stage's lanes are bitwise it) against
    // mtu_length and lever_arm
    let m = model();
    for pose in [[90.0, 170.0, 170.0], [70.0, 100.0, 120.0], [130.0, 185.0, 230.0], [85.0, 175.0, 140.0]] {
        let phi: [f64; 3] = pose.map(|d: f64| d.to_radians());
        let sc = phi.map(|p| p.sin_cos());
        for mp in &m.muscles {
            let mut arms = [f64::NAN; 2];
            let l = mtu_length_arms(mp, &phi, &sc, &mut arms);
            assert!(close(l, mtu_length(mp, &phi), 1e-14), "{} at {:?}: {} vs {}", mp.name, pose, l, mtu_length(mp, &phi));
            for (i, j) in mp.joints.iter().enumerate() {
                assert!(close(arms[i], lever_arm(j, phi[j.joint]), 1e-14), "{} joint {} at {:?}", mp.name, j.joint, pose);
            }
        }
    }
}

#[test]
fn contraction_velocity_is_the_inverse_law_of_the_force_ratio() {
    // contraction() folds f_V = (F_SE + F_BE) / (A F_max f_L + F_PE) into one division; it must
    // equal inverse_force_velocity of that ratio (including the clamp at f_v_max), times v_max l_opt
    let m = model();
    let sh = &m.muscle_shared;
    for mp in &m.muscles {
        for a in [0.01, 0.05, 0.3, 1.0] {
            for i in 0..=60 {
                let l_ce = mp.l_opt * (0.2 + 1.4 * i as f64 / 60.0);
                for j in 0..=40 {
                    let l_mtu = l_ce + mp.l_slack * (0.98 + 0.1 * j as f64 / 40.0);
                    let ev = contraction(a, l_ce, l_mtu, mp, sh);
                    let num = series_force(l_mtu - l_ce, mp, sh) + buffer_force(l_ce, mp, sh);
                    let den = a * mp.f_max * force_length(l_ce / mp.l_opt, sh) + parallel_force(l_ce, mp, sh);
                    let want = inverse_force_velocity(num / den, sh) * mp.v_max * mp.l_opt;
                    assert!(close(ev.v_ce, want, 1e-12 * mp.v_max * mp.l_opt), "{} A {} l_ce {} l_mtu {}: {} vs {}", mp.name, a, l_ce, l_mtu, ev.v_ce, want);
                    assert_eq!(ev.force, series_force(l_mtu - l_ce, mp, sh));
                    assert!(ev.v_ce.abs() <= mp.v_max * mp.l_opt * (1.0 + 1e-12));
                }
            }
        }
    }
}
