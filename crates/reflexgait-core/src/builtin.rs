//! Model, controller and parameter files shipped inside the library, so an installed package needs
//! no data directory. The repository's `models/` and `controllers/` folders are the single source.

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
    "controllers/params/gh2010/opt-1.7.toml",
    "controllers/params/gh2010/robust.toml",
    "controllers/params/appendix_d/paper.toml",
    "experiments/bench_time_to_walk.toml",
);

/// Contents of a shipped file.
pub fn get(path: &str) -> Option<&'static str> {
    FILES.iter().find(|(p, _)| *p == path).map(|(_, c)| *c)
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
