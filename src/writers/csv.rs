//! A CSV time series written line by line (each row in one `write` and flushed), so a killed run
//! leaves a readable file. On restart the rows after the checkpoint time are dropped; a file
//! whose header is not this version's (a run of an older jackson2d restarted by a newer one,
//! whose columns differ) is kept beside the new one as `NAME.N` (the first free N), never
//! overwritten.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

pub struct CsvSeries {
    path: PathBuf,
    file: File,
    columns: usize,
}

impl CsvSeries {
    /// Create (truncate) the file and write the header.
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        let mut file = File::create(path).map_err(|e| Error::output(path, e))?;
        let line = format!("{}\n", header.join(","));
        file.write_all(line.as_bytes())
            .map_err(|e| Error::output(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            columns: header.len(),
        })
    }

    /// Reopen for appending after a restart at time `t`: rows whose first column (time) exceeds
    /// `t` are dropped, as is a truncated last line. A file with another header is moved to
    /// `NAME.N` (with a warning on stderr) and a new one is started.
    pub fn resume(path: &Path, header: &[&str], t: f64) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::output(path, e))?;
        let mut keep = String::new();
        let mut lines = text.split_inclusive('\n');
        match lines.next() {
            Some(h) if h.trim_end() == header.join(",") => keep.push_str(h),
            None => return Self::create(path, header),
            Some(_) => {
                let kept = (1..)
                    .map(|n| {
                        let mut name = path.as_os_str().to_owned();
                        name.push(format!(".{n}"));
                        PathBuf::from(name)
                    })
                    .find(|p| !p.exists())
                    .expect("a free name");
                std::fs::rename(path, &kept).map_err(|e| Error::output(&kept, e))?;
                eprintln!(
                    "warning: {} has the columns of another jackson2d version: kept as {}, \
                     a new one starts at the restart",
                    path.display(),
                    kept.display()
                );
                return Self::create(path, header);
            }
        }
        for l in lines {
            if !l.ends_with('\n') || l.split(',').count() != header.len() {
                break;
            }
            let lt: f64 = l
                .split(',')
                .next()
                .and_then(|v| v.parse().ok())
                .unwrap_or(f64::INFINITY);
            if lt > t * (1.0 + 1e-12) + 1e-300 {
                break;
            }
            keep.push_str(l);
        }
        super::atomic_write(path, keep.as_bytes())?;
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::output(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            columns: header.len(),
        })
    }

    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        let mut line = String::with_capacity(24 * values.len());
        for (k, v) in values.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            push_value(&mut line, *v);
        }
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| Error::output(&self.path, e))
    }
}

/// The header of `rejections.csv`: one row per rejected attempt of a step.
pub const REJECTION_COLUMNS: &[&str] = &["t", "step", "dt", "reason"];

impl CsvSeries {
    /// `rejections.csv` of a run: created, or on a restart at `t` resumed (created if the run
    /// that is restarted did not write one).
    pub fn rejections(path: &Path, restart_t: Option<f64>) -> Result<Self> {
        match restart_t {
            Some(t) if path.is_file() => Self::resume(path, REJECTION_COLUMNS, t),
            _ => Self::create(path, REJECTION_COLUMNS),
        }
    }

    /// Rows for the rejected attempts `log` (drained).
    pub fn rejected(&mut self, log: &mut Vec<crate::timestepper::Rejection>) -> Result<()> {
        for r in log.drain(..) {
            self.row_text(&[r.t, r.step as f64, r.dt], &r.reason)?;
        }
        Ok(())
    }

    /// A row whose last column is text (quoted, inner quotes doubled, newlines as spaces).
    pub fn row_text(&mut self, values: &[f64], text: &str) -> Result<()> {
        debug_assert_eq!(values.len() + 1, self.columns);
        let mut line = String::with_capacity(24 * values.len() + text.len() + 3);
        for v in values {
            push_value(&mut line, *v);
            line.push(',');
        }
        line.push('"');
        line.push_str(&text.replace('"', "\"\"").replace(['\n', '\r'], " "));
        line.push_str("\"\n");
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| Error::output(&self.path, e))
    }
}

/// `walls.csv` of a run with friction walls ([`crate::wall_friction::WALL_COLUMNS`]): created, or
/// on a restart at `t` resumed; `None` without friction walls.
pub fn walls_csv(
    path: &Path,
    any: bool,
    restart_t: Option<f64>,
) -> Result<Option<(CsvSeries, f64)>> {
    if !any {
        return Ok(None);
    }
    let cols = crate::wall_friction::WALL_COLUMNS;
    let csv = match restart_t {
        Some(t) if path.is_file() => CsvSeries::resume(path, cols, t)?,
        _ => CsvSeries::create(path, cols)?,
    };
    Ok(Some((csv, restart_t.unwrap_or(f64::NAN))))
}

/// Append one CSV value: whole numbers (steps, iterations, flags) as integers, the rest in the
/// shortest representation that reads back to the same f64 (`NaN`, `inf` as Rust writes them).
pub fn push_value(line: &mut String, v: f64) {
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        line.push_str(&format!("{}", v as i64));
    } else {
        line.push_str(&format!("{v:e}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resume_drops_later_rows_and_a_torn_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.csv");
        let mut c = CsvSeries::create(&p, &["t", "x"]).unwrap();
        for k in 0..5 {
            c.row(&[k as f64, 2.0 * k as f64]).unwrap();
        }
        drop(c);
        let mut text = std::fs::read_to_string(&p).unwrap();
        text.push_str("5.0,1");
        std::fs::write(&p, &text).unwrap();
        let mut c = CsvSeries::resume(&p, &["t", "x"], 2.0).unwrap();
        c.row(&[3.0, -1.0]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows.len(), 5, "{text}");
        assert_eq!(rows[4], "3,-1");
    }

    /// A file of other columns is kept, not overwritten, and a new one started.
    #[test]
    fn resume_keeps_a_file_of_other_columns() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.csv");
        std::fs::write(&p, "t,x\n0,1\n1,2\n").unwrap();
        std::fs::write(dir.path().join("d.csv.1"), "older\n").unwrap();
        let mut c = CsvSeries::resume(&p, &["t", "x", "y"], 1.0).unwrap();
        c.row(&[2.0, 3.0, 4.0]).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.path().join("d.csv.2")).unwrap(),
            "t,x\n0,1\n1,2\n"
        );
        assert_eq!(
            std::fs::read_to_string(dir.path().join("d.csv.1")).unwrap(),
            "older\n"
        );
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "t,x,y\n2,3,4\n");
    }

    /// Whole numbers as integers, the rest in the shortest form that reads back exactly.
    #[test]
    fn values_read_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v.csv");
        let vals = [0.0, 737.0, -2.0, 0.1, 1.0 / 3.0, 6.02e23, -1e-300, f64::NAN];
        let mut c = CsvSeries::create(&p, &["a", "b", "c", "d", "e", "f", "g", "h"]).unwrap();
        c.row(&vals).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let row = text.lines().nth(1).unwrap();
        assert!(row.starts_with("0,737,-2,"), "{row}");
        for (s, v) in row.split(',').zip(vals) {
            let r: f64 = s.parse().unwrap();
            assert!(r == v || (r.is_nan() && v.is_nan()), "{s} vs {v}");
        }
    }
}
