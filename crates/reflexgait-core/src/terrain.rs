//! Ground height profile y = h(x): piecewise linear through sorted points, constant beyond the ends.

use crate::cfg::{Range, Reader};
use crate::error::{ConfigError, Result};
use std::path::Path;

/// A piecewise-linear height profile.
#[derive(Clone, Debug)]
pub struct Terrain {
    xs: Vec<f64>,
    ys: Vec<f64>,
}

impl Terrain {
    /// y = 0 everywhere.
    pub fn flat() -> Terrain {
        Terrain { xs: vec![0.0], ys: vec![0.0] }
    }

    /// From points; x must increase strictly.
    pub fn from_points(file: &str, key: &str, pts: &[(f64, f64)]) -> Result<Terrain> {
        if pts.is_empty() {
            return Err(ConfigError::new(file, key, "must hold at least one point"));
        }
        for (i, w) in pts.windows(2).enumerate() {
            if !(w[1].0 > w[0].0) {
                return Err(ConfigError::new(file, format!("{}[{}]", key, i + 1), "x must increase strictly from point to point"));
            }
        }
        for (i, p) in pts.iter().enumerate() {
            if !(p.0.is_finite() && p.1.is_finite() && p.1.abs() <= 1e4) {
                return Err(ConfigError::new(file, format!("{}[{}]", key, i), "must be finite, with |y| <= 10 km"));
            }
        }
        Ok(Terrain { xs: pts.iter().map(|p| p.0).collect(), ys: pts.iter().map(|p| p.1).collect() })
    }

    /// From the `[terrain]` table: `points = [[x, y], ...]` or `file = "profile.csv"`.
    pub fn from_reader(r: &Reader, dir: Option<&Path>) -> Result<Terrain> {
        match (r.has("points"), r.has("file")) {
            (true, true) => Err(r.err("file", "give either points or file, not both")),
            (false, false) => Err(r.err("points", "missing required key (points or file)")),
            (true, false) => {
                let arr = r.array("points")?;
                let mut pts = Vec::with_capacity(arr.len());
                for (i, v) in arr.iter().enumerate() {
                    let key = format!("{}[{}]", r.key_path("points"), i);
                    let pair = v.as_array().filter(|a| a.len() == 2).ok_or_else(|| ConfigError::new(r.file, &key, "must be a pair [x, y] of numbers"))?;
                    let x = r.check_num(&format!("points[{}][0]", i), &pair[0], Range::closed(-1e6, 1e6))?;
                    let y = r.check_num(&format!("points[{}][1]", i), &pair[1], Range::closed(-100.0, 100.0))?;
                    pts.push((x, y));
                }
                Terrain::from_points(r.file, &r.key_path("points"), &pts)
            }
            (false, true) => {
                let f = r.str("file")?;
                let p = match dir {
                    Some(d) => d.join(f),
                    None => Path::new(f).to_path_buf(),
                };
                Terrain::from_csv(&p)
            }
        }
    }

    /// From a CSV file with two columns x,y [m]; a non-numeric first line is a header.
    pub fn from_csv(path: &Path) -> Result<Terrain> {
        let disp = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::new(&disp, "", format!("cannot read: {}", e)))?;
        let mut pts = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cols: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
            let parsed = if cols.len() == 2 { cols[0].parse::<f64>().ok().zip(cols[1].parse::<f64>().ok()) } else { None };
            match parsed {
                Some(p) => pts.push(p),
                None if i == 0 => continue,
                None => return Err(ConfigError::new(&disp, format!("line {}", i + 1), "must be two numbers x,y")),
            }
        }
        Terrain::from_points(&disp, "points", &pts)
    }

    /// Height and slope dh/dx at `x`.
    #[inline]
    pub fn height_slope(&self, x: f64) -> (f64, f64) {
        let n = self.xs.len();
        if n == 1 || x <= self.xs[0] {
            return (self.ys[0], 0.0);
        }
        if x >= self.xs[n - 1] {
            return (self.ys[n - 1], 0.0);
        }
        // first index with xs[i] > x
        let i = self.xs.partition_point(|&xi| xi <= x);
        let (x0, x1, y0, y1) = (self.xs[i - 1], self.xs[i], self.ys[i - 1], self.ys[i]);
        let k = (y1 - y0) / (x1 - x0);
        (y0 + k * (x - x0), k)
    }

    /// Height at `x` [m].
    pub fn height(&self, x: f64) -> f64 {
        self.height_slope(x).0
    }

    /// The profile points.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.xs.iter().copied().zip(self.ys.iter().copied()).collect()
    }
}
