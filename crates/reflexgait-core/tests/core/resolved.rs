//! A run re-made from its resolved configuration alone is the same run, bit for bit: summary and
//! every recorded channel, with a scenario (terrain, push, noise, delay), initial-state and
//! parameter overrides, and another step.

use reflexgait_core::model::ModelSource;
use reflexgait_core::resolved::{self, Origin};
use reflexgait_core::scenario::Scenario;
use reflexgait_core::{load, rollout, RolloutOpts};

const SCENARIO: &str = "format = 1\n[[terrain.step]]\nx = 2.5\nheight = 0.02\n[[push]]\ntime = 1.5\nduration = 0.1\nforce = 80.0\n\
                        [sensor_noise]\nstd = 0.002\nseed = 5\n[neural_delay]\nextra = 0.001\n";

#[test]
fn a_run_remade_from_its_resolved_configuration_is_bitwise_the_same() {
    let ov = [("init.left.knee_deg".to_string(), 171.3), ("init.forward_speed".to_string(), 1.2), ("G_SOL".to_string(), 1.21)];
    let base = load(None, "gh2010", Some("opt-0.9"), &ov).unwrap().with_dt(0.0001).unwrap();
    let sc = Scenario::from_text("s.toml", SCENARIO).unwrap();
    let run = sc.apply(&base).unwrap();
    let opts = RolloutOpts { duration: 3.0, record: true, energy: true, ..Default::default() };
    let a = rollout(&run, &opts);

    let text = resolved::write(&ModelSource::Builtin, &base, &run, Some(("s.toml", SCENARIO)), 3.0, &Origin::default()).unwrap();
    let r = resolved::load("config.resolved.toml", &text).unwrap();
    assert_eq!(r.duration, 3.0);
    let run2 = r.scenario.apply(&r.model).unwrap();
    let b = rollout(&run2, &opts);

    assert_eq!(format!("{:?}", a.summary), format!("{:?}", b.summary));
    let (ta, tb) = (a.trajectory.unwrap(), b.trajectory.unwrap());
    assert_eq!(ta.names, tb.names);
    for (i, (ca, cb)) in ta.columns.iter().zip(&tb.columns).enumerate() {
        assert!(ca.iter().map(|x| x.to_bits()).eq(cb.iter().map(|x| x.to_bits())), "channel {} differs", ta.names[i]);
    }
    assert!(a.summary.walked || a.summary.sim_time > 1.6, "the run reaches past the push: {:?}", a.summary);
}

#[test]
fn a_damaged_resolved_configuration_names_its_key() {
    let base = load(None, "gh2010", None, &[]).unwrap();
    let text = resolved::write(&ModelSource::Builtin, &base, &base, None, 1.0, &Origin::default()).unwrap();
    let e = resolved::load("c.toml", &text.replace("[model.joints]", "[model.jointz]")).unwrap_err();
    assert!(e.to_string().contains("model.j"), "{}", e);
    let e = resolved::load("c.toml", &text.replace("G_SOL = ", "G_SOL = 99.0\nX = ")).unwrap_err();
    assert!(e.to_string().contains("c.toml"), "{}", e);
}
