//! The written-out mass matrix and bias forces equal their generic sums bitwise, and the
//! structured (arrow) solve of a step's matrix M + dt D agrees with the dense Cholesky solve,
//! on matrices built the way a step builds them: the mass matrix of random states plus contact
//! dampers at random points and joint-limit dampers at random joints. A contact damper adds
//! J^T diag(cx, cy) J, checked against that product built from the point's velocity map.

use rand::{Rng, SeedableRng};
use reflexgait_core::{load, Model};
use reflexgait_core::mechanics::{self, joint_map, Kinematics, LEG_DOF, NQ};

fn rel_err(a: &[f64; NQ], b: &[f64; NQ]) -> f64 {
    let scale = b.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    a.iter().zip(b).fold(0.0f64, |s, (x, y)| s.max((x - y).abs())) / scale
}

/// A random configuration (every coordinate uniform in [-half, half]) at rest, and its kinematics.
fn random_kinematics(m: &Model, rng: &mut rand_chacha::ChaCha8Rng, half: f64) -> ([f64; NQ], Kinematics) {
    let mut q = [0.0; NQ];
    for x in q.iter_mut() {
        *x = rng.gen_range(-half..half);
    }
    let mut k = Kinematics::default();
    mechanics::kinematics(m, &q, &[0.0; NQ], &mut k);
    (q, k)
}

fn random_step_matrix(rng: &mut rand_chacha::ChaCha8Rng) -> [[f64; NQ]; NQ] {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let (_, k) = random_kinematics(&m, rng, 1.5);
    let mut a = [[0.0; NQ]; NQ];
    mechanics::mass_matrix(&m, &k, &mut a);
    let dt = 5e-4;
    for side in 0..2 {
        for p in 0..2 {
            if rng.gen_bool(0.6) {
                // up to ~10 mm of penetration of the ground's damper, up to 10x its stiffness
                let cy = rng.gen_range(0.0..3e4);
                let cx = if rng.gen_bool(0.5) { rng.gen_range(0.0..3e3) } else { 0.0 };
                k.contact[side][p].add_damping(dt * cx, dt * cy, &mut a);
            }
        }
        for j in 0..3 {
            if rng.gen_bool(0.3) {
                let c = rng.gen_range(0.0..200.0);
                let map = joint_map(LEG_DOF[side], j);
                for (da, sa) in map {
                    for (db, sb) in map {
                        a[da][db] += dt * c * sa * sb;
                    }
                }
            }
        }
    }
    a
}

#[test]
fn arrow_solve_matches_dense_cholesky() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut worst = 0.0f64;
    for _ in 0..500 {
        let a = random_step_matrix(&mut rng);
        let mut b = [0.0; NQ];
        for x in b.iter_mut() {
            *x = rng.gen_range(-100.0..100.0);
        }
        let mut dense = b;
        let mut dm = a;
        assert!(mechanics::solve_spd(&mut dm, &mut dense));
        let mut arrow = b;
        assert!(mechanics::solve_arrow(&a, &mut arrow));
        worst = worst.max(rel_err(&arrow, &dense));
    }
    // both are backward stable; the matrices' condition numbers reach ~1e6 (a light foot beside
    // a stiff damper), so agreement to 1e-9 relative leaves three orders of margin
    assert!(worst < 1e-9, "worst relative difference {:e}", worst);
}

#[test]
fn a_coupling_between_the_legs_falls_back_to_the_dense_solve() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let mut a = random_step_matrix(&mut rng);
    // a spring between the two knees would couple the legs: the arrow structure no longer holds
    let (l, r) = (LEG_DOF[0] + 1, LEG_DOF[1] + 1);
    a[l][r] += 0.3;
    a[r][l] += 0.3;
    let b = [1.0, -2.0, 3.0, 0.5, -0.5, 0.25, 1.5, -1.0, 2.0];
    let (mut x, mut y) = (b, b);
    let mut dm = a;
    assert!(mechanics::solve_spd(&mut dm, &mut x));
    assert!(mechanics::solve_arrow(&a, &mut y));
    assert_eq!(x, y);
}

#[test]
fn an_indefinite_matrix_is_reported() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let mut a = random_step_matrix(&mut rng);
    for (i, d) in [0usize, 4, 8].into_iter().enumerate() {
        let mut m = a;
        m[d][d] = -1.0 - i as f64;
        let mut b = [1.0; NQ];
        assert!(!mechanics::solve_arrow(&m, &mut b), "negative pivot at {} not reported", d);
    }
    a[0][0] = f64::NAN;
    let mut b = [1.0; NQ];
    assert!(!mechanics::solve_arrow(&a, &mut b));
}

#[test]
fn written_out_mass_matrix_is_bitwise_the_gram_sum() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
    for _ in 0..1000 {
        let (q, k) = random_kinematics(&m, &mut rng, 3.0);
        let (mut a, mut b) = ([[0.0; NQ]; NQ], [[0.0; NQ]; NQ]);
        mechanics::mass_matrix(&m, &k, &mut a);
        mechanics::mass_matrix_generic(&m, &k, &mut b);
        assert_eq!(a, b, "q = {:?}", q);
    }
}

#[test]
fn written_out_bias_forces_are_bitwise_the_chain_sum() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
    for _ in 0..1000 {
        let (mut q, mut v, mut q0) = ([0.0; NQ], [0.0; NQ], [0.0; NQ]);
        for i in 0..NQ {
            q[i] = rng.gen_range(-3.0..3.0);
            v[i] = rng.gen_range(-20.0..20.0);
            q0[i] = rng.gen_range(-50.0..50.0);
        }
        let mut k = Kinematics::default();
        mechanics::kinematics(&m, &q, &v, &mut k);
        let (mut a, mut b) = (q0, q0);
        mechanics::bias_and_gravity(&m, &k, &v, &mut a);
        mechanics::bias_and_gravity_generic(&m, &k, &v, &mut b);
        assert_eq!(a, b, "q = {:?}, v = {:?}", q, v);
    }
}

#[test]
fn contact_damper_is_jt_c_j() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let (_, k) = random_kinematics(&m, &mut rng, 1.5);
        let (cx, cy) = (rng.gen_range(0.0..3e3), rng.gen_range(0.0..3e4));
        for side in 0..2 {
            for p in 0..2 {
                let ch = &k.contact[side][p];
                // column i of J is the point's velocity for the unit generalized velocity e_i
                let mut jac = [[0.0; 2]; NQ];
                for (i, col) in jac.iter_mut().enumerate() {
                    let mut e = [0.0; NQ];
                    e[i] = 1.0;
                    *col = ch.vel(&e);
                }
                let mut got = [[0.0; NQ]; NQ];
                ch.add_damping(cx, cy, &mut got);
                for a in 0..NQ {
                    for b in 0..NQ {
                        let want = cx * jac[a][0] * jac[b][0] + cy * jac[a][1] * jac[b][1];
                        assert!((got[a][b] - want).abs() <= 1e-12 * (cx + cy), "[{}][{}]: {} vs {}", a, b, got[a][b], want);
                    }
                }
            }
        }
    }
}
