//! A step study: how far speed, cadence and step length over a window move from a fine-step
//! reference, for one set at a list of steps (the measure of `reflexgait_core::stepcheck`).
//! Usage: cargo run --release --example stepstudy -- CONTROLLER PARAMS DT_MS[,DT_MS...] [T0 T1]
//! Environment: REF_DT_MS (default 1/64 ms), FIBER_SUBSTEPS (default: the model's).
use reflexgait_core::stepcheck::{gait_window, REFERENCE_DT};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 4 {
        eprintln!("usage: stepstudy CONTROLLER PARAMS DT_MS[,DT_MS...] [T0 T1]");
        std::process::exit(2);
    }
    let mut m = reflexgait_core::load(None, &a[1], Some(&a[2]), &[]).unwrap_or_else(|e| {
        eprintln!("{}", e);
        std::process::exit(2)
    });
    if let Some(n) = std::env::var("FIBER_SUBSTEPS").ok().and_then(|s| s.parse().ok()) {
        m.sim.fiber_substeps = n;
    }
    // bad input is said in one line and exits 2, before the long reference walk
    let fail = |msg: String| -> ! {
        eprintln!("stepstudy: {}", msg);
        std::process::exit(2)
    };
    let ms = |s: &str| s.parse::<f64>().map(|x| x * 1e-3).unwrap_or_else(|_| fail(format!("not a step in ms: {}", s)));
    let secs = |s: &String| s.parse::<f64>().unwrap_or_else(|_| fail(format!("not a time in s: {}", s)));
    let dts: Vec<f64> = a[3].split(',').map(ms).collect();
    let window = (a.get(4).map_or(5.0, secs), a.get(5).map_or(25.0, secs));
    if !(window.0 >= 0.0 && window.1 > window.0 && window.1 <= 1e5) {
        fail(format!("the window must be 0 <= T0 < T1 <= 1e5 s, got {} to {}", window.0, window.1));
    }
    let ref_dt = std::env::var("REF_DT_MS").map_or(REFERENCE_DT, |s| ms(&s));
    let at = |dt: f64| m.with_dt(dt).unwrap_or_else(|e| fail(e.to_string()));
    let models: Vec<_> = dts.iter().map(|&dt| (dt, at(dt))).collect();
    let reference = gait_window(&at(ref_dt), window);
    println!("reference at {:.5} ms: {:?}", ref_dt * 1e3, reference);
    for (dt, md) in models {
        let wall = std::time::Instant::now();
        let g = gait_window(&md, window);
        let rate = window.1 / wall.elapsed().as_secs_f64();
        match (g, reference) {
            (Some(g), Some(r)) => {
                let rel = [0, 1, 2].map(|k| 100.0 * (g[k] - r[k]) / r[k]);
                println!("{:.5} ms: {:+.2} / {:+.2} / {:+.2} %  ({:.0}x real time)", dt * 1e3, rel[0], rel[1], rel[2], rate);
            }
            _ => println!("{:.5} ms: fell or no reference ({:?})", dt * 1e3, g),
        }
    }
}
