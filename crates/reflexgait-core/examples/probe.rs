//! scratch probe (not committed)
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let ctrl = a[1].as_str();
    let params = if a[2] == "-" { None } else { Some(a[2].as_str()) };
    let duration: f64 = a[3].parse().unwrap();
    let dt: f64 = a[4].parse().unwrap();
    let mut ov = Vec::new();
    for kv in &a[5..] {
        let (k, v) = kv.split_once('=').unwrap();
        ov.push((k.to_string(), v.parse::<f64>().unwrap()));
    }
    let md = std::env::var("MODEL").ok(); let m = reflexgait_core::load(md.as_deref(), ctrl, params, &ov).unwrap_or_else(|e| panic!("{}", e)).with_dt(dt).unwrap();
    let mut d = reflexgait_core::Data::new(&m);
    d.reserve_events(duration);
    let n = (duration / dt).round() as u64;
    let mut prev = [d.ctrl.gait[0].stance, d.ctrl.gait[1].stance];
    let mut seg_start = [0.0f64; 2];
    let mut short = 0;
    let mut zero_pen = 0u64;
    let mut prev_force = [[0.0f64;2];2];
    let mut x5 = f64::NAN;
    while d.n_steps < n && d.status == reflexgait_core::sim::Status::Running {
        let mut pen0 = [[0.0f64;2];2];
        for s in 0..2 { for p in 0..2 { let pos = d.kin.contact[s][p].pos(d.kin.hip); pen0[s][p] = m.terrain.height(pos[0]) - pos[1]; } }
        let q0 = d.q; let v0 = d.v;
        reflexgait_core::step(&m, &mut d);
        {
            let mut kk = reflexgait_core::mechanics::Kinematics::default();
            reflexgait_core::mechanics::kinematics(&m, &q0, &d.v, &mut kk);
            let _ = v0;
            for s in 0..2 { for p in 0..2 { if pen0[s][p] > 0.0 && d.contact[s][p].force[1] == 0.0 {
                let vel = kk.contact[s][p].vel(&d.v);
                if 1.0 - (-vel[1]) / -m.contact.max_relax_speed_y > 1e-9 && -vel[1] > -m.contact.max_relax_speed_y { zero_pen += 1; }
            } } }
        }
        if let Ok(tw) = std::env::var("TW") { let tw: f64 = tw.parse().unwrap(); if d.time > tw && d.time < tw + 0.004 {
            for s in 0..2 { for p in 0..2 { let pos = d.kin.contact[s][p].pos(d.kin.hip); let vel = d.kin.contact[s][p].vel(&d.v);
              if -pos[1] > 0.0 { eprintln!("t {:.5} side {} pt {} delta {:.5} vel [{:.4},{:.4}] sliding {} F [{:.1},{:.1}]", d.time, s, p, -pos[1], vel[0], vel[1], d.contact[s][p].sliding, d.contact[s][p].force[0], d.contact[s][p].force[1]); } } } } }
        if (d.time - 5.0).abs() < 0.5 * dt { x5 = d.x_com(); }
        for s in 0..2 {
            let st = d.ctrl.gait[s].stance;
            if st != prev[s] {
                if d.time - seg_start[s] < 0.02 && seg_start[s] > 0.0 { short += 1; if std::env::var("V").is_ok() { eprintln!("short seg side {} {} at {:.4} len {:.4} heel {:.1} ball {:.1}", s, if st {"swing"} else {"stance"}, seg_start[s], d.time-seg_start[s], d.contact[s][0].force[1], d.contact[s][1].force[1]); } }
                seg_start[s] = d.time;
                prev[s] = st;
            }
            for p in 0..2 {
                let pos = d.kin.contact[s][p].pos(d.kin.hip);
                let _ = pos;
                if d.contact[s][p].force[1] == 0.0 && prev_force[s][p] > 0.0 { zero_pen += 0; }
                prev_force[s][p] = d.contact[s][p].force[1];
            }
        }
    }
    let out = reflexgait_core::sim::summarize(&m, &d, duration, &reflexgait_core::sim::Metrics::default(), false);
    let td: Vec<_> = d.events.iter().filter(|e| e.touchdown && e.t >= 5.0 && e.t <= duration).collect();
    let wv = (d.x_com() - x5) / (d.time - 5.0);
    let wc = if td.len() > 1 { (td.len() - 1) as f64 / (td[td.len()-1].t - td[0].t) * 60.0 } else { 0.0 };
    let wl = td.iter().map(|e| e.x_ankle - e.x_ankle_other).sum::<f64>() / td.len() as f64;
    println!("WINDOW v {:.5} cad {:.4} step {:.5}", wv, wc, wl);
    println!("zero_force_penetrating_steps {}", zero_pen);
    println!("walked {} t {:.2} v {:.3} cad {:.1} step {:.3} stance {:.3} short_segments {}", out.walked, out.sim_time, out.mean_speed, out.cadence, out.step_length, out.stance_fraction, short);
}
