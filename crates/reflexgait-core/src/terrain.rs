//! Ground height profile y = h(x): piecewise linear through sorted points, constant beyond the ends.

use crate::cfg::{Range, Reader};
use crate::error::{ConfigError, Result};
use std::path::Path;

/// A piecewise-linear height profile.
#[derive(Clone, Debug)]
pub struct Terrain {
    xs: Vec<f64>,
    ys: Vec<f64>,
    // whether any segment is a face (|slope| > FACE_SLOPE), so flat and gentle ground never
    // search for one
    faces: bool,
}

/// Slope above which a segment is a face, met horizontally by a point that reaches it before
/// it reaches the ground above [-]: 45 degrees, far above any walkable grade or rough ground.
/// A segment written as 45 degrees is not one, whichever way its slope rounds (`is_face`).
pub const FACE_SLOPE: f64 = 1.0;

// steeper than FACE_SLOPE by more than the rounding of a slope computed from decimal points
#[inline]
fn is_face(rise: f64, run: f64) -> bool {
    rise.abs() > FACE_SLOPE * run * (1.0 + 1e-9)
}

/// Whether a segment of slope dh/dx `slope` is a face, as the profile decides it for its own
/// segments (`FACE_SLOPE` with the same margin for rounding).
#[inline]
pub fn is_face_slope(slope: f64) -> bool {
    is_face(slope, 1.0)
}

/// What a point below the ground meets near a face, when that is nearer than the ground above it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Nearer {
    /// the face: the point is within its height, and nearer to it horizontally
    Face(Face),
    /// the level at the face's foot: the point is below the foot, under the raised side, and
    /// meets that level from below
    Foot {
        /// vertical penetration below that level [m]
        depth: f64,
    },
}

impl Nearer {
    fn depth(&self) -> f64 {
        match self {
            Nearer::Face(f) => f.depth,
            Nearer::Foot { depth } => *depth,
        }
    }
}

/// A face that a point below the ground is nearer to horizontally than to the ground above it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Face {
    /// horizontal penetration [m]
    pub depth: f64,
    /// the face's outward normal along x: -1 for a step up, +1 for a step down
    pub normal: f64,
    /// the face's slope dh/dx
    pub slope: f64,
}

/// The largest |height| a profile's point may have [m].
pub const Y_MAX: f64 = 1e4;

impl Terrain {
    /// y = 0 everywhere.
    pub fn flat() -> Terrain {
        Terrain { xs: vec![0.0], ys: vec![0.0], faces: false }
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
            if !(p.0.is_finite() && p.1.is_finite() && p.1.abs() <= Y_MAX) {
                return Err(ConfigError::new(file, format!("{}[{}]", key, i), "must be finite, with |y| <= 10 km"));
            }
        }
        let faces = pts.windows(2).any(|w| is_face(w[1].1 - w[0].1, w[1].0 - w[0].0));
        Ok(Terrain { xs: pts.iter().map(|p| p.0).collect(), ys: pts.iter().map(|p| p.1).collect(), faces })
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
                if !p.is_file() {
                    // named by its key, where the CSV reader could name only the path
                    let what = if p.is_dir() { "is a folder, not a CSV file" } else { "is not there" };
                    return Err(r.err("file", format!("{} {}{}", p.display(), what, if dir.is_some() { " (a relative path is taken from the file's folder)" } else { "" })));
                }
                Terrain::from_csv(&p)
            }
        }
    }

    /// From a CSV file with two columns x,y [m]; a first line of two cells, neither a number,
    /// is a header (`x,y`); any other line that is not two numbers is an error. Blank lines and
    /// `#` comments are skipped anywhere, and a byte-order mark (a spreadsheet's "CSV UTF-8").
    pub fn from_csv(path: &Path) -> Result<Terrain> {
        let disp = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::new(&disp, "", format!("cannot read: {}", e)))?;
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let mut pts = Vec::new();
        let mut first = true;
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cols: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
            let parsed = if cols.len() == 2 { cols[0].parse::<f64>().ok().zip(cols[1].parse::<f64>().ok()) } else { None };
            let header = std::mem::take(&mut first) && cols.len() == 2 && cols.iter().all(|c| c.parse::<f64>().is_err());
            match parsed {
                Some((x, y)) => {
                    // the ranges of a profile given as points in a TOML file, and the line named
                    let at = format!("line {}", i + 1);
                    if !(x.is_finite() && (-1e6..=1e6).contains(&x)) {
                        return Err(ConfigError::new(&disp, at, format!("x must be in [-1000000, 1000000] m, got {}", cols[0])));
                    }
                    if !(y.is_finite() && (-100.0..=100.0).contains(&y)) {
                        return Err(ConfigError::new(&disp, at, format!("y must be in [-100, 100] m, got {}", cols[1])));
                    }
                    if let Some(&(x0, _)) = pts.last() {
                        if !(x > x0) {
                            return Err(ConfigError::new(&disp, at, format!("x must increase strictly from line to line, got {} after {}", x, x0)));
                        }
                    }
                    pts.push((x, y))
                }
                None if header => continue,
                None => return Err(ConfigError::new(&disp, format!("line {}", i + 1), "must be two numbers x,y")),
            }
        }
        if pts.is_empty() {
            return Err(ConfigError::new(&disp, "", "holds no point: give two numbers x,y a line"));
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

    /// Near a face, what the point (x, y) below the ground meets, if that is nearer than
    /// `reach`, the point's depth below the ground above it: a point within a face's height
    /// is pushed out the shortest way, as a box's corner pushes, so a toe that meets a step's
    /// face is stopped, not lifted; a point below the face's foot, under the raised side, is
    /// held by the level it came from, not lifted by the whole step nor left to sink.
    #[inline]
    pub fn face(&self, x: f64, y: f64, reach: f64) -> Option<Nearer> {
        if !self.faces {
            return None;
        }
        self.nearest_face(x, y, reach)
    }

    // out of line: the walk on ground without faces keeps its code as it was
    #[inline(never)]
    fn nearest_face(&self, x: f64, y: f64, reach: f64) -> Option<Nearer> {
        let n = self.xs.len();
        // the segments that overlap [x - reach, x + reach]
        let mut i = self.xs.partition_point(|&xi| xi <= x - reach).max(1);
        let mut best: Option<Nearer> = None;
        while i < n && self.xs[i - 1] < x + reach {
            let (x0, x1, y0, y1) = (self.xs[i - 1], self.xs[i], self.ys[i - 1], self.ys[i]);
            i += 1;
            let rise = y1 - y0;
            if !is_face(rise, x1 - x0) {
                continue;
            }
            let slope = rise / (x1 - x0);
            let normal = if slope > 0.0 { -1.0 } else { 1.0 };
            let (lo, foot) = if slope > 0.0 { (y0, x0) } else { (y1, x1) };
            let near = if y > y0.max(y1) {
                // above the face's top: another face or the ground above is the nearer
                continue;
            } else if y >= lo {
                let depth = normal * (x0 + (y - y0) / slope - x);
                Nearer::Face(Face { depth, normal, slope })
            } else if normal * (foot - x) > 0.0 {
                Nearer::Foot { depth: lo - y }
            } else {
                continue;
            };
            let d = near.depth();
            if d > 0.0 && d < reach && best.is_none_or(|b| d < b.depth()) {
                best = Some(near);
            }
        }
        best
    }

    /// Height at `x` [m].
    pub fn height(&self, x: f64) -> f64 {
        self.height_slope(x).0
    }

    /// Whether the ground has one height everywhere (no feature to meet).
    pub fn is_level(&self) -> bool {
        self.ys.iter().all(|&y| y == self.ys[0])
    }

    /// The lowest and highest ground from `x0` to `x1` (at the two ends and at every vertex
    /// between, the profile being linear in between).
    pub fn extremes(&self, x0: f64, x1: f64) -> (f64, f64) {
        let (i0, i1) = (self.xs.partition_point(|&x| x <= x0), self.xs.partition_point(|&x| x < x1));
        self.ys[i0..i1.max(i0)].iter().chain([self.height(x0), self.height(x1)].iter()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &y| (lo.min(y), hi.max(y)))
    }

    /// How many points the profile has.
    pub fn n_points(&self) -> usize {
        self.xs.len()
    }

    /// The profile points.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.xs.iter().copied().zip(self.ys.iter().copied()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // a 5 cm step up at x = 1 with a 1 mm face, and a 5 cm step down at x = 2 with a 1 mm face
    fn steps() -> Terrain {
        Terrain::from_points("t", "points", &[(0.0, 0.0), (0.999, 0.0), (1.0, 0.05), (1.999, 0.05), (2.0, 0.0)]).unwrap()
    }

    #[test]
    fn a_point_under_a_face_meets_it_horizontally() {
        let t = steps();
        // 0.5 mm inside the step up, 2 cm above its foot: the face is 0.5 mm away (less the
        // face's own run at that height), the ground above 3 cm
        let Some(Nearer::Face(f)) = t.face(1.0005, 0.02, 0.05 - 0.02) else { panic!("no face") };
        assert_eq!(f.normal, -1.0);
        let xf = 0.999 + 0.02 / 50.0;
        assert!((f.depth - (1.0005 - xf)).abs() < 1e-12, "{:?}", f);
        assert!((f.slope - 50.0).abs() < 1e-6);
        // the step down's face pushes forward
        let Some(Nearer::Face(f)) = t.face(1.9993, 0.03, 0.005) else { panic!("no face") };
        assert_eq!(f.normal, 1.0);
        assert!(f.depth > 0.0 && f.depth < 0.002, "{:?}", f);
    }

    #[test]
    fn the_extremes_between_two_places_count_the_vertices_between() {
        let t = Terrain::from_points("t", "points", &[(0.0, 0.0), (1.0, 0.2), (2.0, -0.1), (3.0, 0.0)]).unwrap();
        assert_eq!(t.extremes(0.5, 1.2), (0.1, 0.2)); // the peak at x = 1 between two slopes
        assert_eq!(t.extremes(0.5, 2.5), (-0.1, 0.2));
        assert_eq!(t.extremes(1.0, 1.0), (0.2, 0.2));
        assert_eq!(t.extremes(-5.0, -4.0), (0.0, 0.0)); // before the first point the ground stays at its height
        assert!(!t.is_level() && Terrain::flat().is_level());
        assert!(Terrain::from_points("t", "points", &[(0.0, 0.3), (9.0, 0.3)]).unwrap().is_level());
    }

    #[test]
    fn a_point_nearer_the_ground_above_meets_the_ground() {
        let t = steps();
        // 1 mm deep on top of the step, 5 cm past its face
        assert_eq!(t.face(1.05, 0.049, 0.001), None);
        // 1 mm deep before the step up: the face is ahead, not around the point
        assert_eq!(t.face(0.9985, -0.001, 0.001), None);
        // gentle ground has no faces, and is never searched
        let slope = Terrain::from_points("t", "points", &[(0.0, 0.0), (1.0, 0.5), (2.0, 1.5)]).unwrap();
        assert!(!slope.faces);
        assert_eq!(slope.face(1.0, 0.4, 0.2), None);
        assert!(!Terrain::flat().faces && steps().faces);
        // 45 degrees written in decimals is no face, whichever way the slope rounds
        for rise in [0.05, 0.1, 0.3] {
            assert!(!Terrain::from_points("t", "points", &[(0.0, 0.0), (3.0, 0.0), (3.0 + rise, rise)]).unwrap().faces, "{}", rise);
        }
        assert!(Terrain::from_points("t", "points", &[(0.0, 0.0), (3.0, 0.0), (3.1, 0.1001)]).unwrap().faces);
    }

    #[test]
    fn a_csv_profile_takes_a_header_of_names_and_refuses_any_other_stray_line() {
        let dir = std::env::temp_dir().join(format!("reflexgait-terrain-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let read = |name: &str, text: &str| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            Terrain::from_csv(&p)
        };
        assert_eq!(read("h.csv", "x,y\n0,0\n3,0.1\n").unwrap().points(), vec![(0.0, 0.0), (3.0, 0.1)]);
        assert_eq!(read("n.csv", "0,0\n3,0.1\n").unwrap().points(), vec![(0.0, 0.0), (3.0, 0.1)]);
        // a comment before the header, and a byte-order mark before either
        assert_eq!(read("c.csv", "# surveyed 2026\n\nx,y\n0,0\n3,0.1\n").unwrap().points(), vec![(0.0, 0.0), (3.0, 0.1)]);
        assert_eq!(read("b.csv", "\u{feff}x,y\n0,0\n3,0.1\n").unwrap().points(), vec![(0.0, 0.0), (3.0, 0.1)]);
        assert_eq!(read("bn.csv", "\u{feff}0,0\n3,0.1\n").unwrap().points(), vec![(0.0, 0.0), (3.0, 0.1)]);
        // the ranges of points given in a TOML file, with the line named
        let e = read("y.csv", "x,y\n0,0\n50,0\n50.001,500\n").unwrap_err();
        assert!(e.key == "line 4" && e.msg.contains("y must be in [-100, 100] m, got 500"), "{}: {}", e.key, e.msg);
        let e = read("x.csv", "0,0\n3,0\n2,0\n").unwrap_err();
        assert!(e.key == "line 3" && e.msg.contains("increase strictly"), "{}: {}", e.key, e.msg);
        // a header only first: names after the data are a stray line
        assert_eq!(read("late.csv", "0,0\nx,y\n3,0.1\n").unwrap_err().key, "line 2");
        // a first line in the wrong format is a mistake, not a header
        for (name, text) in [("semi.csv", "0;0.1\n3,0\n3.001,0.1\n"), ("one.csv", "0\n3\n"), ("half.csv", "x,0\n3,0\n")] {
            let e = read(name, text).unwrap_err();
            assert_eq!(e.key, "line 1", "{}: {}", name, e);
            assert!(e.to_string().contains("must be two numbers x,y"), "{}", e);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_point_below_a_faces_foot_meets_the_level_it_came_from() {
        let t = steps();
        // 3 mm below the lower level, 0.3 mm into the step up's run: held 3 mm deep by the lower
        // level, not 5.3 cm by the top nor pushed back by the face
        assert_eq!(t.face(0.9993, -0.003, t.height(0.9993) + 0.003), Some(Nearer::Foot { depth: 0.003 }));
        // the same under the raised side of the step down, 0.2 mm before its foot
        let d = t.face(1.9998, -0.003, t.height(1.9998) + 0.003);
        assert!(matches!(d, Some(Nearer::Foot { depth }) if (depth - 0.003).abs() < 1e-15), "{:?}", d);
        // before the step up's foot the lower level is the ground above: nothing nearer
        assert_eq!(t.face(0.998, -0.003, 0.003), None);
    }
}
