//! Scenarios: terrain features combine exactly, pushes act in their window, noise and extra delay
//! are deterministic and change the run.

use reflexgait_core::scenario::{combine, Scenario, TerrainFeatures, STEP_RAMP};
use reflexgait_core::terrain::Terrain;
use reflexgait_core::mechanics::{kinematics, Kinematics};
use reflexgait_core::sim::rollout_scenario;
use reflexgait_core::{load, RolloutOpts};

#[test]
fn step_slope_and_rough_ground_add_up() {
    let f = TerrainFeatures { steps: vec![(2.0, 0.05)], slopes: vec![(4.0, 0.1)], rough: vec![(6.0, 8.0, 0.02, 0.5, 3)] };
    let t = combine(&Terrain::flat(), &f).unwrap();
    assert_eq!(t.height(1.0), 0.0);
    assert!((t.height(2.0 - STEP_RAMP / 2.0) - 0.025).abs() < 1e-12);
    assert!((t.height(3.0) - 0.05).abs() < 1e-12);
    assert!((t.height(5.0) - (0.05 + 0.1)).abs() < 1e-12);
    // rough: within +-amplitude of the slope line, and not flat
    let mut dev = Vec::new();
    for i in 0..41 {
        let x = 6.0 + 0.05 * i as f64;
        let d = t.height(x) - (0.05 + 0.1 * (x - 4.0));
        assert!(d.abs() <= 0.02 + 1e-12, "{} at {}", d, x);
        dev.push(d);
    }
    assert!(dev.iter().any(|d| d.abs() > 0.002));
    // beyond the rough patch the slope goes on
    assert!((t.height(20.0) - (0.05 + 1.6)).abs() < 1e-9);
    // same seed, same profile; another seed, another
    let t2 = combine(&Terrain::flat(), &f).unwrap();
    assert_eq!(t.points(), t2.points());
    let mut f3 = f.clone();
    f3.rough[0].4 = 4;
    assert_ne!(combine(&Terrain::flat(), &f3).unwrap().points(), t.points());
}

#[test]
fn features_keep_the_profiles_own_points_and_a_slope_goes_on() {
    // a user's face 1e-10 m wide stays a face with a feature far away (it merged into a 5 m ramp)
    let wall = Terrain::from_points("t.csv", "points", &[(0.0, 0.0), (5.0, 0.0), (5.0 + 1e-10, 0.2), (10.0, 0.2)]).unwrap();
    let t = combine(&wall, &TerrainFeatures { steps: vec![(50.0, 0.01)], ..Default::default() }).unwrap();
    assert!(t.points().contains(&(5.0, 0.0)) && t.points().contains(&(5.0 + 1e-10, 0.2)), "{:?}", &t.points()[..5]);
    assert_eq!(t.height(7.0), 0.2);
    // a feature's point at a base point, or within 1e-9 m of one, gives way to it
    let t = combine(&wall, &TerrainFeatures { steps: vec![(5.0 + 2e-10 + STEP_RAMP, 0.01)], ..Default::default() }).unwrap();
    let near: Vec<f64> = t.points().iter().map(|p| p.0).filter(|x| (x - 5.0).abs() < 1e-6).collect();
    assert_eq!(near, vec![5.0, 5.0 + 1e-10], "{:?}", near);
    // a slope goes on far beyond the 500 m past its start that the profile once ended at, and the
    // first 500 m are the points they were
    let down = combine(&Terrain::flat(), &TerrainFeatures { slopes: vec![(1.0, -0.02)], ..Default::default() }).unwrap();
    for x in [100.0, 600.0, 5000.0, 90_000.0] {
        assert!((down.height(x) + 0.02 * (x - 1.0)).abs() < 1e-9 * x, "{} at {}", down.height(x), x);
    }
    assert!(down.points().contains(&(501.0, -0.02 * 500.0)), "{:?}", down.points());
    // as far as the profile's heights allow: a 30 % grade reaches 0.9 * 10 km of rise
    let steep = combine(&Terrain::flat(), &TerrainFeatures { slopes: vec![(1.0, 0.3)], ..Default::default() }).unwrap();
    let top = *steep.points().last().unwrap();
    assert!((top.1 - 9000.0).abs() < 1e-6 && (steep.height(20_000.0) - 0.3 * 19_999.0).abs() < 1e-6, "{:?}", top);
    // and with a feature far past the slope's start, still within that rise (it once went past the
    // profile's height bound, and a scenario that had walked was refused)
    let later = combine(&Terrain::flat(), &TerrainFeatures { slopes: vec![(5.0, 0.3)], steps: vec![(4000.0, 0.05)], ..Default::default() }).unwrap();
    let top = *later.points().last().unwrap();
    assert!(top.1 <= 9000.0 + 0.05 + 1e-6 && top.0 > 4500.0, "{:?}", top);
}

/// The sum that `combine` must equal: the base profile plus each feature's own height at x.
fn features_height(base: &Terrain, f: &TerrainFeatures, x: f64) -> f64 {
    let mut h = base.height(x);
    for &(xs, dh) in &f.steps {
        h += if x >= xs { dh } else if x > xs - STEP_RAMP { dh * (x - (xs - STEP_RAMP)) / STEP_RAMP } else { 0.0 };
    }
    for &(x0, g) in &f.slopes {
        h += if x > x0 { g * (x - x0) } else { 0.0 };
    }
    h
}

#[test]
fn combined_ground_is_the_sum_of_its_parts_for_random_profiles_and_features() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for case in 0..200 {
        // a base profile of random points (some 1e-10 m apart: faces), random steps and slopes
        let mut pts = vec![(0.0, 0.0)];
        let mut x = 0.0;
        for _ in 0..rng.gen_range(0..12) {
            x += if rng.gen_bool(0.2) { 1e-10 } else { rng.gen_range(0.01..3.0) };
            pts.push((x, rng.gen_range(-0.3..0.3)));
        }
        let base = Terrain::from_points("t.csv", "points", &pts).unwrap();
        let f = TerrainFeatures {
            steps: (0..rng.gen_range(0..3)).map(|_| (rng.gen_range(1.0..40.0), rng.gen_range(-0.2..0.2))).collect(),
            slopes: (0..rng.gen_range(0..3)).map(|_| (rng.gen_range(1.0..40.0), rng.gen_range(-0.3..0.3))).collect(),
            ..Default::default()
        };
        let t = combine(&base, &f).unwrap();
        // every point of the base profile is a point of the sum
        let tp = t.points();
        for p in &pts {
            assert!(tp.iter().any(|q| q.0 == p.0), "case {}: base point {:?} lost", case, p);
        }
        // and the sum equals the parts wherever it is looked at, up to 2 km beyond the features
        for _ in 0..200 {
            let x = rng.gen_range(-1.0..2000.0);
            let (got, want) = (t.height(x), features_height(&base, &f, x));
            assert!((got - want).abs() < 1e-9 * (1.0 + want.abs()), "case {}: at {} m {} against {}", case, x, got, want);
        }
    }
}

#[test]
fn scenario_files_are_checked() {
    let ok = Scenario::from_text("s.toml", "format = 1\n[[terrain.step]]\nx = 5.0\nheight = 0.05\n[[push]]\ntime = 3.0\nduration = 0.1\nforce = 100.0\ndirection_deg = 180.0\n[sensor_noise]\nstd = 0.01\nseed = 2\n[neural_delay]\nextra = 0.005\n").unwrap();
    assert_eq!(ok.terrain.steps, vec![(5.0, 0.05)]);
    let dist = &ok.disturbances;
    assert!((dist.pushes[0].force[0] + 100.0).abs() < 1e-9);
    assert_eq!(dist.push_at(3.05), dist.pushes[0].force);
    assert_eq!(dist.push_at(3.1), [0.0, 0.0]);
    assert_eq!((dist.sensor_noise, dist.noise_seed), (0.01, 2));
    // applied, the model carries them: a walk on it needs nothing else of the scenario
    assert_eq!(&ok.apply(&load(None, "gh2010", None, &[]).unwrap()).unwrap().disturbances, dist);
    for (text, key) in [
        ("format = 1\n[[terrain.step]]\nx = 5.0\nheight = 3.0\n", "terrain.step[0].height"),
        ("format = 1\n[[push]]\ntime = 1.0\nduration = 0.0\nforce = 1.0\n", "push[0].duration"),
        ("format = 1\n[wind]\nspeed = 1\n", "wind"),
        ("format = 1\n[[terrain.rough]]\nx_start = 5\nx_end = 4\namplitude = 0.01\nsegment = 0.5\nseed = 1\n", "terrain.rough[0].x_end"),
        ("format = 1\n[[terrain.rough]]\nx_start = 4\nx_end = 5\namplitude = 0.01\nsegment = 0.5\nseed = 1.5\n", "terrain.rough[0].seed: must be a whole number"),
        ("format = 1\n[sensor_noise]\nstd = 0.01\nseed = 0.5\n", "sensor_noise.seed: must be a whole number"),
    ] {
        let e = Scenario::from_text("s.toml", text).unwrap_err().to_string();
        assert!(e.contains("s.toml") && e.contains(key), "{}", e);
    }
}

#[test]
fn pushes_noise_and_delay_change_the_walk_deterministically() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let opts = RolloutOpts::new(8.0);
    let run = |text: &str| rollout_scenario(&m, &opts, &Scenario::from_text("s.toml", text).unwrap()).unwrap().summary;
    let nominal = run("format = 1\n");
    assert!(nominal.walked);
    let fwd = run("format = 1\n[[push]]\ntime = 4.0\nduration = 0.2\nforce = 60.0\n");
    assert_ne!(fwd.distance, nominal.distance);
    // the push acts in its direction: at its end the trunk moves faster forward (backward push:
    // slower) than without it, by a good share of impulse / body mass = 12 N s / 80 kg = 0.15 m/s
    let trunk_vx_at = |text: &str, t: f64| {
        let sc = Scenario::from_text("s.toml", text).unwrap();
        let d = rollout_scenario(&m, &RolloutOpts::new(t), &sc).unwrap().data;
        let mut k = Kinematics::default();
        kinematics(&m, &d.q, &d.v, &mut k);
        k.com[0].vel(&d.v)[0]
    };
    let v0 = trunk_vx_at("format = 1\n", 4.2);
    let vf = trunk_vx_at("format = 1\n[[push]]\ntime = 4.0\nduration = 0.2\nforce = 60.0\n", 4.2);
    let vb = trunk_vx_at("format = 1\n[[push]]\ntime = 4.0\nduration = 0.2\nforce = 60.0\ndirection_deg = 180.0\n", 4.2);
    assert!(vf - v0 > 0.05 && v0 - vb > 0.05, "trunk speed at 4.2 s: nominal {}, pushed forward {}, backward {}", v0, vf, vb);
    // and only in its window: before it, the walk is the nominal one, bit for bit
    assert_eq!(trunk_vx_at("format = 1\n[[push]]\ntime = 4.0\nduration = 0.2\nforce = 60.0\n", 3.9).to_bits(), trunk_vx_at("format = 1\n", 3.9).to_bits());
    let huge = run("format = 1\n[[push]]\ntime = 4.0\nduration = 0.3\nforce = 3000.0\ndirection_deg = 180.0\n");
    assert!(!huge.walked, "a 3 kN backward shove must topple the walker: {:?}", huge);
    let noisy = "format = 1\n[sensor_noise]\nstd = 0.005\nseed = 9\n";
    assert_eq!(format!("{:?}", run(noisy)), format!("{:?}", run(noisy)));
    assert_ne!(run(noisy).distance, nominal.distance);
    let slow = run("format = 1\n[neural_delay]\nextra = 0.005\n");
    assert_ne!(slow.distance, nominal.distance);
    let e = Scenario::from_text("s.toml", "format = 1\n[neural_delay]\nextra = 0.0003\n").unwrap().apply(&m).unwrap_err().to_string();
    assert!(e.starts_with("s.toml: neural_delay.extra: must be a whole number of time steps of 0.000125 s, as the model's delays are, got 0.0003 s"), "{}", e);
}

#[test]
fn a_step_down_is_felt_at_its_place() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let sc = Scenario::from_text("s.toml", "format = 1\n[[terrain.step]]\nx = 3.0\nheight = -0.03\n").unwrap();
    let mm = sc.apply(&m).unwrap();
    assert_eq!(mm.terrain.height(2.0), 0.0);
    assert!((mm.terrain.height(3.5) + 0.03).abs() < 1e-12);
}

#[test]
fn terrain_under_the_start_is_refused_naming_where_features_may_begin() {
    let m = load(None, "gh2010", None, &[]).unwrap();
    let apply = |text: &str| Scenario::from_text("s.toml", text).and_then(|s| s.apply(&m));
    // a step under the stance foot's ball, a slope through the start and a dip under the heel
    for text in [
        "format = 1\n[[terrain.step]]\nx = 0.1\nheight = 0.05\n",
        "format = 1\n[[terrain.slope]]\nx = 0.0\ngrade = 0.1\n",
        "format = 1\n[[terrain.step]]\nx = 0.05\nheight = -0.03\n",
        "format = 1\n[[terrain.step]]\nx = 0.155\nheight = 0.05\n",
    ] {
        let e = apply(text).unwrap_err();
        assert!(e.file == "s.toml" && e.key == "terrain" && e.msg.contains("stance foot flat on level ground") && e.msg.contains("begin terrain features after x = 0.160 m, the ball"), "{}", e);
    }
    // the place said is where features may begin: just after it, they do
    assert!(apply("format = 1\n[[terrain.step]]\nx = 0.161\nheight = 0.05\n").is_ok());
    // a swing foot held under a raised ground ahead, and the place said where the foot is
    let e = apply("format = 1\n[[terrain.step]]\nx = 0.22\nheight = 0.3\n").unwrap_err();
    assert!(e.msg.contains("the swing foot starts inside this ground") && e.msg.contains("rises to 300.0 mm"), "{}", e);
    let after: f64 = e.msg.rsplit("after x = ").next().unwrap().trim_end_matches(" m").parse().unwrap();
    assert!(after > 0.22 && apply(&format!("format = 1\n[[terrain.step]]\nx = {}\nheight = 0.3\n", after)).is_ok(), "{}", e);
    // an initial pose of the user's on flat ground starts as it always did, its swing foot below
    // the level or not: the first step lifts it
    for hip in [140.0, 165.0, 180.0] {
        assert!(load(None, "gh2010", None, &[("init.right.hip_deg".into(), hip)]).is_ok(), "{}", hip);
    }
    // a feature past the foot, and ground raised or lowered as a whole, start as they did
    for text in ["format = 1\n[[terrain.step]]\nx = 0.25\nheight = 0.05\n", "format = 1\n[[terrain.slope]]\nx = 0.3\ngrade = -0.1\n"] {
        assert!(apply(text).is_ok(), "{}", text);
    }
}

#[test]
fn a_walker_thrown_off_the_ground_has_not_walked() {
    // 10 kN up for 1 s: the body flies, and no distance it covers is walked
    let m = load(None, "gh2010", None, &[]).unwrap();
    let sc = Scenario::from_text("s.toml", "format = 1\n[[push]]\ntime = 0.3\nduration = 1.0\nforce = 10000.0\ndirection_deg = 90.0\n").unwrap();
    let out = rollout_scenario(&m, &RolloutOpts::new(3.0), &sc).unwrap();
    assert!(!out.summary.walked, "{:?}", out.summary);
    assert_eq!(out.summary.fall_reason.as_deref(), Some("airborne"));
    // it ends one flight limit after the feet left the ground, not before
    let off = out.data.t_on_ground;
    assert!(off > 0.3 && (out.summary.sim_time - off - reflexgait_core::sim::FLIGHT_MAX).abs() < 2.0 * m.sim.dt, "{} {}", off, out.summary.sim_time);
}

#[test]
fn sensor_noise_leaves_the_contact_flags_to_the_load() {
    // the stance flag is the controller's reading of the load, so the noise enters the load and
    // not the 0/1 flag: with noise of 0.3 on every channel, the first touchdown still switches
    // the swing leg's stance flag on, within 50 ms of its noiseless time (the noisy reflexes
    // move the leg too; noise on the flag itself delays it by 79 ms)
    let m = load(None, "gh2010", None, &[]).unwrap();
    let flag_on_at = |text: &str| {
        let sc = Scenario::from_text("s.toml", text).unwrap();
        let out = rollout_scenario(&m, &RolloutOpts { record: true, ..RolloutOpts::new(0.5) }, &sc).unwrap();
        let tr = out.trajectory.unwrap();
        let col = |n: &str| &tr.columns[tr.names.iter().position(|x| x == n).unwrap()];
        let (t, right) = (col("time"), col("stance_r"));
        // the right leg starts in swing: its flag's first change on
        assert_eq!(right[0], 0.0);
        right.iter().position(|&s| s == 1.0).map(|i| t[i])
    };
    let quiet = flag_on_at("format = 1\n").expect("the first touchdown");
    let noisy = flag_on_at("format = 1\n[sensor_noise]\nstd = 0.3\nseed = 4\n").expect("a touchdown under noise");
    assert!((noisy - quiet).abs() < 0.05, "first touchdown at {} s quiet, {} s noisy", quiet, noisy);
}
