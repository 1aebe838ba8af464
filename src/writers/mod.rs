//! Output of a run directory.
//!
//! ```text
//!   DIR/scene.resolved.toml     the scene with every default filled in (re-runnable)
//!   DIR/series.pvd              the snapshot collection (ParaView, pyvista)
//!   DIR/snapshots/snap_NNNNN.vtu  one VTK XML unstructured grid per snapshot (pyvista and meshio)
//!   DIR/diagnostics.csv         one row per time step
//!   DIR/rejections.csv          one row per rejected attempt of a step: t, step, dt tried, why
//!   DIR/summary.json            the run's numbers, written at the end
//!   DIR/checkpoint.bin          the last checkpoint (restart with --restart)
//! ```
//!
//! (and, for some scenes, walls.csv, probes.csv, wellposed.csv; the full list and the checks of
//! a run directory: [`crate::run_dir`]).
//!
//! Every file is written to a temporary name and renamed ([`atomic_write`]), and the CSV grows
//! by whole lines, so a crash or a kill leaves every finished snapshot, the collection and the
//! diagnostics readable.

pub mod checkpoint;
pub mod csv;
pub mod vtk;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let res = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_data()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::output(path, e)
    })
}

/// A `.pvd` collection of snapshots.
#[derive(Clone, Debug, Default)]
pub struct PvdSeries {
    pub entries: Vec<(f64, String)>,
}

impl PvdSeries {
    pub fn to_xml(&self) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.entries {
            s.push_str(&format!(
                "    <DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        s
    }
    pub fn write(&self, path: &Path) -> Result<()> {
        atomic_write(path, self.to_xml().as_bytes())
    }
    /// Read the entries of an existing collection (for a restart).
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::output(path, e))?;
        let mut entries = Vec::new();
        for line in text.lines() {
            let get = |key: &str| {
                line.find(&format!("{key}=\"")).and_then(|p| {
                    let rest = &line[p + key.len() + 2..];
                    rest.find('"').map(|q| rest[..q].to_string())
                })
            };
            if let (Some(t), Some(f)) = (get("timestep"), get("file")) {
                if let Ok(t) = t.parse::<f64>() {
                    entries.push((t, f));
                }
            }
        }
        Ok(Self { entries })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pvd_round_trip_and_atomic_write() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("series.pvd");
        let s = PvdSeries {
            entries: vec![(0.0, "a.vtu".into()), (0.5, "b.vtu".into())],
        };
        s.write(&p).unwrap();
        let r = PvdSeries::read(&p).unwrap();
        assert_eq!(r.entries, s.entries);
        // no temporary left behind
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
