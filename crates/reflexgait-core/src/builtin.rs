//! Model, controller and parameter files shipped inside the library, so an installed package needs
//! no data directory. The repository's `models/`, `controllers/` and `scenarios/` folders are the
//! single source (the example scenarios only; `scenarios/robust/` belongs to the optimizer).

macro_rules! files {
    ($($path:literal),* $(,)?) => {
        &[$(($path, include_str!(concat!("../../../", $path)))),*]
    };
}

/// Every shipped file as (repository-relative path, contents).
pub static FILES: &[(&str, &str)] = files!(
    "models/gh2010/segments.toml",
    "models/gh2010/joints.toml",
    "models/gh2010/contact.toml",
    "models/gh2010/muscles.toml",
    "models/gh2010/initial_state.toml",
    "models/gh2010/simulation.toml",
    "models/gh2010/energy.toml",
    "controllers/gh2010.toml",
    "controllers/appendix_d.toml",
    "controllers/params/defaults.toml",
    "controllers/params/gh2010/paper.toml",
    "controllers/params/gh2010/paper-literal.toml",
    "controllers/params/gh2010/simulink2006.toml",
    "controllers/params/gh2010/opt-0.9.toml",
    "controllers/params/gh2010/opt-1.3.toml",
    "controllers/params/gh2010/opt-1.3-tolerant.toml",
    "controllers/params/gh2010/opt-1.4.toml",
    "controllers/params/gh2010/opt-1.7.toml",
    "controllers/params/gh2010/robust.toml",
    "controllers/params/appendix_d/paper.toml",
    "controllers/params/appendix_d/opt-1.0.toml",
    "experiments/bench_time_to_walk.toml",
    "scenarios/step_up_5cm.toml",
    "scenarios/slope_down_5pct.toml",
    "scenarios/rough_2cm.toml",
    "scenarios/push_forward.toml",
    "scenarios/combined.toml",
);

/// Contents of a shipped file.
pub fn get(path: &str) -> Option<&'static str> {
    FILES.iter().find(|(p, _)| *p == path).map(|(_, c)| *c)
}

/// Names of the shipped example scenarios (`scenarios/<name>.toml`).
pub fn scenarios() -> Vec<String> {
    FILES.iter().filter_map(|(p, _)| p.strip_prefix("scenarios/").and_then(|r| r.strip_suffix(".toml"))).map(String::from).collect()
}

/// Names of the shipped controllers.
pub fn controllers() -> Vec<String> {
    FILES
        .iter()
        .filter_map(|(p, _)| p.strip_prefix("controllers/").and_then(|r| r.strip_suffix(".toml")))
        .filter(|r| !r.contains('/'))
        .map(String::from)
        .collect()
}

/// Names of the parameter sets shipped for `controller`.
pub fn params(controller: &str) -> Vec<String> {
    let prefix = format!("controllers/params/{}/", controller);
    let mut v: Vec<String> = FILES
        .iter()
        .filter_map(|(p, _)| p.strip_prefix(prefix.as_str()).and_then(|r| r.strip_suffix(".toml")))
        .map(String::from)
        .collect();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_shipped_file_is_embedded() {
        // a set or controller file added to the tree but not to the list above would be missing
        // from every installed package
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut dirs = vec![root.join("controllers"), root.join("scenarios")];
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() && !p.ends_with("scenarios/robust") {
                    dirs.push(p);
                } else if p.extension().is_some_and(|x| x == "toml") {
                    let rel = p.strip_prefix(&root).unwrap().to_str().unwrap().replace('\\', "/");
                    assert!(super::get(&rel).is_some(), "{} is not embedded (crates/reflexgait-core/src/builtin.rs)", rel);
                }
            }
        }
    }
}
