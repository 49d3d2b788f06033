//! Walk with a shipped controller and print the gait summary.
//! Usage: cargo run --release --example walk -- [controller] [params] [duration_s] [dt_s]
//! Environment: WALK_USER_PATH=1 walks as `simulate()` does, with energy and a 1 kHz recording;
//! WALK_RECORD=0 then turns the recording off; WALK_SCENARIO=FILE walks that scenario.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let ctrl = a.get(1).map(|s| s.as_str()).unwrap_or("gh2010");
    let params = a.get(2).map(|s| s.as_str());
    // bad input is said in one line and exits 2, as the command line does
    let fail = |msg: String| -> ! {
        eprintln!("walk: {}", msg);
        std::process::exit(2)
    };
    let duration: f64 = a.get(3).map_or(10.0, |s| s.parse().unwrap_or_else(|_| fail(format!("not a duration in s: {}", s))));
    if !(duration > 0.0 && duration.is_finite()) {
        fail(format!("the duration must be a time > 0 s, got {}", duration));
    }
    let mut m = reflexgait_core::load(None, ctrl, params, &[]).unwrap_or_else(|e| fail(e.to_string()));
    if let Some(s) = a.get(4) {
        let dt = s.parse().unwrap_or_else(|_| fail(format!("not a step in s: {}", s)));
        m = m.with_dt(dt).unwrap_or_else(|e| fail(e.to_string()));
    }
    if let Ok(f) = std::env::var("WALK_SCENARIO") {
        let sc = reflexgait_core::scenario::Scenario::load(&f).unwrap_or_else(|e| fail(e.to_string()));
        m = sc.apply(&m).unwrap_or_else(|e| fail(e.to_string()));
    }
    let user_path = std::env::var("WALK_USER_PATH").is_ok_and(|v| v == "1");
    let t0 = std::time::Instant::now();
    let out = reflexgait_core::rollout(&m, &reflexgait_core::RolloutOpts { duration, record: user_path && std::env::var("WALK_RECORD").map_or(true, |v| v != "0"), record_dt: 0.001, energy: user_path, cancel: None });
    let wall = t0.elapsed().as_secs_f64();
    println!("{:?}", out.summary);
    println!("real-time factor {:.0}", out.summary.sim_time / wall);
    let d = &out.data;
    println!("q {:?}", d.q);
    println!("events {:?}", d.events.iter().take(12).map(|e| (format!("{:.3}", e.t), e.side, e.touchdown)).collect::<Vec<_>>());
}
