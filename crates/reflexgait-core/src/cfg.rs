//! A checked reader over parsed TOML tables.
//!
//! `toml` (serde) does the parsing; this layer exists because serde's derived errors cannot say
//! which numeric range a value must lie in, and every rejected value here must name its file,
//! its full key path and the allowed range.

use crate::error::{ConfigError, Result};
use std::cell::RefCell;
use toml::{Table, Value};

/// An inclusive or exclusive numeric bound pair used in error messages and checks.
#[derive(Clone, Copy, Debug)]
pub struct Range {
    lo: f64,
    hi: f64,
    lo_open: bool,
    hi_open: bool,
}

impl Range {
    /// [lo, hi]
    pub fn closed(lo: f64, hi: f64) -> Self {
        Range { lo, hi, lo_open: false, hi_open: false }
    }
    /// (0, hi]
    pub fn positive(hi: f64) -> Self {
        Range { lo: 0.0, hi, lo_open: true, hi_open: false }
    }
    /// [0, hi]
    pub fn non_negative(hi: f64) -> Self {
        Range::closed(0.0, hi)
    }
    /// (lo, hi)
    pub fn open(lo: f64, hi: f64) -> Self {
        Range { lo, hi, lo_open: true, hi_open: true }
    }
    /// True when `x` lies inside.
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_open { x > self.lo } else { x >= self.lo })
            && (if self.hi_open { x < self.hi } else { x <= self.hi })
    }
    /// Human form, e.g. `(0, 1e6]`.
    pub fn describe(&self) -> String {
        format!(
            "{}{}, {}{}",
            if self.lo_open { "(" } else { "[" },
            fmt_num(self.lo),
            fmt_num(self.hi),
            if self.hi_open { ")" } else { "]" }
        )
    }
}

/// A number as a message shows it: plain in the usual range, with an exponent beyond it (Rust's
/// `{}` writes 1e-300 as 300 digits).
pub fn fmt_num(x: f64) -> String {
    if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else if x != 0.0 && !(1e-4..1e9).contains(&x.abs()) {
        format!("{:e}", x)
    } else {
        format!("{}", x)
    }
}

/// Parse TOML text, reporting syntax errors against `file`.
pub fn parse(file: &str, text: &str) -> Result<Table> {
    text.parse::<Table>().map_err(|e| {
        let msg = e.to_string().replace('\n', " ").split_whitespace().collect::<Vec<_>>().join(" ");
        ConfigError::new(file, "", format!("invalid TOML: {}", msg))
    })
}

/// A view of one table, remembering which keys were read so unknown keys can be rejected.
pub struct Reader<'a> {
    /// File name used in messages.
    pub file: &'a str,
    /// Dotted path of this table.
    pub path: String,
    table: &'a Table,
    used: RefCell<Vec<String>>,
}

pub(crate) fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a float",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a datetime",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

impl<'a> Reader<'a> {
    /// Root reader of a file.
    pub fn new(file: &'a str, table: &'a Table) -> Self {
        Reader { file, path: String::new(), table, used: RefCell::new(Vec::new()) }
    }

    /// Full key path of `key` in this table.
    pub fn key_path(&self, key: &str) -> String {
        if self.path.is_empty() { key.to_string() } else { format!("{}.{}", self.path, key) }
    }

    /// An error at `key`.
    pub fn err(&self, key: &str, msg: impl Into<String>) -> ConfigError {
        ConfigError::new(self.file, self.key_path(key), msg)
    }

    fn mark(&self, key: &str) {
        self.used.borrow_mut().push(key.to_string());
    }

    /// True when the key is present (a key asked about is one this table takes).
    pub fn has(&self, key: &str) -> bool {
        self.mark(key);
        self.table.contains_key(key)
    }

    /// Raw value, if present.
    pub fn get(&self, key: &str) -> Option<&'a Value> {
        self.mark(key);
        self.table.get(key)
    }

    fn require(&self, key: &str) -> Result<&'a Value> {
        self.get(key).ok_or_else(|| {
            // a key the table holds that is one slip of the keyboard from this one, and that the
            // same table of the shipped model does not take, is most likely it, misspelled: say
            // so, since finish() would only reach it after this error. (Sibling keys are often one
            // edit apart, f_max and v_max, so only a key known to be foreign is suggested.)
            let valid = shipped_keys(self.file, &self.path);
            let near: Vec<&str> = self
                .table
                .keys()
                .map(String::as_str)
                .filter(|k| *k != key && one_edit_apart(k, key) && valid.as_ref().is_some_and(|v| !v.iter().any(|x| x == k)))
                .collect();
            match near.first() {
                Some(k) => self.err(key, format!("missing required key; the table has \"{}\", is that it misspelled?", k)),
                None => self.err(key, "missing required key"),
            }
        })
    }

    /// A required number in `range`.
    pub fn f64(&self, key: &str, range: Range) -> Result<f64> {
        let v = self.require(key)?;
        self.check_num(key, v, range)
    }

    /// An optional number in `range`, or `default`.
    pub fn f64_or(&self, key: &str, default: f64, range: Range) -> Result<f64> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => self.check_num(key, v, range),
        }
    }

    /// A random seed: a whole number in [0, 9e15] (exactly representable), or `default`.
    pub fn seed_or(&self, key: &str, default: Option<u64>) -> Result<u64> {
        let range = Range::closed(0.0, 9.0e15);
        if let Some(Value::Integer(i)) = self.get(key) {
            // echoed as written: as a float, 9007199254740993 would read 9.007199254740992e15
            return if (0..=9_000_000_000_000_000).contains(i) { Ok(*i as u64) } else { Err(self.err(key, format!("must be a whole number in [0, 9e15], got {}", i))) };
        }
        let x = match (self.get(key), default) {
            (None, Some(d)) => return Ok(d),
            (None, None) => self.f64(key, range)?,
            (Some(v), _) => self.check_num(key, v, range)?,
        };
        if x.fract() != 0.0 {
            return Err(self.err(key, format!("must be a whole number in [0, 9e15], got {}", x)));
        }
        Ok(x as u64)
    }

    /// Check a value that must be a number.
    pub fn check_num(&self, key: &str, v: &Value, range: Range) -> Result<f64> {
        let x = match v {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            other => return Err(self.err(key, format!("must be a number in {}, got {}", range.describe(), type_name(other)))),
        };
        if !x.is_finite() {
            return Err(self.err(key, format!("must be a finite number in {}, got {}", range.describe(), x)));
        }
        if !range.contains(x) {
            return Err(self.err(key, format!("must be in {}, got {}", range.describe(), fmt_num(x))));
        }
        Ok(x)
    }

    /// A required string.
    pub fn str(&self, key: &str) -> Result<&'a str> {
        match self.require(key)? {
            Value::String(s) => Ok(s.as_str()),
            other => Err(self.err(key, format!("must be a string, got {}", type_name(other)))),
        }
    }

    /// An optional string.
    pub fn str_opt(&self, key: &str) -> Result<Option<&'a str>> {
        match self.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.as_str())),
            Some(other) => Err(self.err(key, format!("must be a string, got {}", type_name(other)))),
        }
    }

    /// A string that must be one of `allowed`.
    pub fn choice(&self, key: &str, allowed: &[&str], default: Option<&str>) -> Result<String> {
        let s = match (self.str_opt(key)?, default) {
            (Some(s), _) => s,
            (None, Some(d)) => d,
            (None, None) => return Err(self.err(key, format!("missing required key (one of {})", allowed.join(", ")))),
        };
        if allowed.contains(&s) {
            Ok(s.to_string())
        } else {
            Err(self.err(key, format!("must be one of {}, got \"{}\"", allowed.join(", "), s)))
        }
    }

    /// An optional boolean.
    pub fn bool_or(&self, key: &str, default: bool) -> Result<bool> {
        match self.get(key) {
            None => Ok(default),
            Some(Value::Boolean(b)) => Ok(*b),
            Some(other) => Err(self.err(key, format!("must be true or false, got {}", type_name(other)))),
        }
    }

    /// The `format` key every file carries; only version 1 exists.
    pub fn format_version(&self) -> Result<()> {
        let v = self.require("format")?;
        match v {
            Value::Integer(1) => Ok(()),
            _ => Err(self.err("format", format!("must be 1, got {}", v))),
        }
    }

    /// A required sub-table.
    pub fn table(&self, key: &str) -> Result<Reader<'a>> {
        match self.require(key)? {
            Value::Table(t) => Ok(Reader { file: self.file, path: self.key_path(key), table: t, used: RefCell::new(Vec::new()) }),
            other => Err(self.err(key, format!("must be a table, got {}", type_name(other)))),
        }
    }

    /// An optional sub-table.
    pub fn table_opt(&self, key: &str) -> Result<Option<Reader<'a>>> {
        if self.has(key) { self.table(key).map(Some) } else { self.mark(key); Ok(None) }
    }

    /// A reader over a table value found at `key_path` (array items and inline tables).
    pub fn sub(&self, key_path: String, v: &'a Value) -> Result<Reader<'a>> {
        match v {
            Value::Table(t) => Ok(Reader { file: self.file, path: key_path, table: t, used: RefCell::new(Vec::new()) }),
            other => Err(ConfigError::new(self.file, key_path, format!("must be a table, got {}", type_name(other)))),
        }
    }

    /// A required array.
    pub fn array(&self, key: &str) -> Result<&'a Vec<Value>> {
        match self.require(key)? {
            Value::Array(a) => Ok(a),
            other => Err(self.err(key, format!("must be an array, got {}", type_name(other)))),
        }
    }

    /// Keys of this table, in file order (toml keeps them sorted; order is deterministic).
    pub fn keys(&self) -> Vec<&'a String> {
        self.table.keys().collect()
    }

    /// Reject keys that were never read.
    pub fn finish(&self) -> Result<()> {
        let used = self.used.borrow();
        for k in self.table.keys() {
            if !used.iter().any(|u| u == k) {
                // every key this table takes has been asked for by now, present or not
                let mut known: Vec<&str> = used.iter().map(String::as_str).collect();
                known.sort_unstable();
                known.dedup();
                let msg = if known.is_empty() { "unknown key; this table takes none".to_string() } else { format!("unknown key; the keys here are {}", known.join(", ")) };
                return Err(self.err(k, msg));
            }
        }
        Ok(())
    }
}

/// The keys a table at `path` of `file` may take, as the shipped files of its kind hold them: the
/// shipped model file of the same name (a model folder's `segments.toml`, or a resolved
/// configuration's `[model.segments]`), else the shipped controllers and scenarios together (a
/// controller or scenario file of one's own). A table in an array (`sol.joints[0]`) takes the keys
/// of every table of the shipped array. None where no shipped file has such a table.
fn shipped_keys(file: &str, path: &str) -> Option<Vec<String>> {
    const MODEL_FILES: [&str; 7] = ["segments", "muscles", "joints", "contact", "initial_state", "simulation", "energy"];
    let name = match file.rfind("[model.") {
        Some(i) if file.ends_with(']') => file[i + 7..file.len() - 1].to_string(),
        _ => file.rsplit(['/', '\\']).next()?.trim_end_matches(".toml").to_string(),
    };
    let sources: Vec<String> = if MODEL_FILES.contains(&name.as_str()) {
        vec![format!("models/gh2010/{}.toml", name)]
    } else {
        ["controllers/gh2010.toml", "controllers/appendix_d.toml", "scenarios/combined.toml"].iter().map(|s| s.to_string()).collect()
    };
    let mut keys: Vec<String> = Vec::new();
    let mut found = false;
    for src in sources {
        let Some(root) = crate::builtin::get(&src).and_then(|t| t.parse::<Table>().ok()) else { continue };
        let mut tables = vec![root];
        for part in path.split('.').filter(|p| !p.is_empty()) {
            let part = part.split('[').next().unwrap_or(part);
            tables = tables
                .iter()
                .filter_map(|t| t.get(part))
                .flat_map(|v| match v {
                    Value::Table(t) => vec![t.clone()],
                    Value::Array(a) => a.iter().filter_map(|x| x.as_table().cloned()).collect(),
                    _ => vec![],
                })
                .collect();
        }
        for t in &tables {
            found = true;
            keys.extend(t.keys().cloned());
        }
    }
    found.then_some(keys)
}

/// Whether `a` becomes `b` by one insertion, deletion, substitution or swap of neighbours
/// (`mas` for `mass`, `heigth` for `height`). Written here: a distance of one is all a message
/// needs, and no crate the core already depends on offers it.
fn one_edit_apart(a: &str, b: &str) -> bool {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let (la, lb) = (a.len(), b.len());
    if la.abs_diff(lb) > 1 {
        return false;
    }
    let p = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if la == lb {
        if p == la {
            return false;
        }
        // one substitution, or a swap of neighbours
        a[p + 1..] == b[p + 1..] || (p + 1 < la && a[p] == b[p + 1] && a[p + 1] == b[p] && a[p + 2..] == b[p + 2..])
    } else {
        let (long, short) = if la > lb { (&a, &b) } else { (&b, &a) };
        long[p + 1..] == short[p..]
    }
}

#[cfg(test)]
mod edit_tests {
    use super::{one_edit_apart, shipped_keys};

    #[test]
    fn shipped_keys_are_those_of_the_same_table_of_the_shipped_files() {
        let has = |file: &str, path: &str, key: &str| shipped_keys(file, path).is_some_and(|k| k.iter().any(|x| x == key));
        assert!(has("/m/segments.toml", "foot", "mass") && has("C:\\m\\segments.toml", "foot", "mass"));
        assert!(has("run/config.resolved.toml [model.segments]", "foot", "mass"));
        assert!(has("/m/muscles.toml", "sol.joints[0]", "phi_ref_deg") && has("/m/muscles.toml", "sol", "v_max"));
        assert!(has("/c/mine.toml", "limits", "s_min"));
        assert!(shipped_keys("/m/segments.toml", "nowhere").is_none());
    }

    #[test]
    fn one_edit_apart_is_one_slip() {
        for (a, b) in [("mas", "mass"), ("heigth", "height"), ("mass", "mas"), ("masa", "mass"), ("x_strat", "x_start")] {
            assert!(one_edit_apart(a, b), "{} {}", a, b);
        }
        for (a, b) in [("mass", "mass"), ("ms", "mass"), ("length", "height"), ("a", "bcd")] {
            assert!(!one_edit_apart(a, b), "{} {}", a, b);
        }
    }
}
