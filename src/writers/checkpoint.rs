//! The checkpoint file format shared by the one-velocity and the two-phase runs.
//!
//! Little-endian binary: an 8-byte magic naming the kind of run, the length of a JSON header as a
//! `u64`, the header (time, step, dt, grid shape, field lengths, and the run loop's accumulated
//! statistics; floats in serde_json's round-trip precision), then the raw `f64` values of the
//! fields one after the other, so that a restart continues bit for bit. Written to a temporary
//! file and renamed ([`super::atomic_write`]): a kill never leaves a half-written checkpoint.
//!
//! The header's `scene` is the resolved scene of the run that wrote it (the text of its
//! scene.resolved.toml), which a restart must match ([`crate::run_dir`]). A checkpoint written
//! before it existed has none and reads as before: the restart then compares with the run
//! directory's scene.resolved.toml.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Write a checkpoint atomically.
pub fn write(
    path: &Path,
    magic: &[u8; 8],
    header: &impl serde::Serialize,
    fields: &[&[f64]],
) -> Result<()> {
    let head = serde_json::to_vec(header).map_err(|e| Error::output(path, e))?;
    let n: usize = fields.iter().map(|f| f.len()).sum();
    let mut buf = Vec::with_capacity(16 + head.len() + 8 * n);
    buf.extend_from_slice(magic);
    buf.extend_from_slice(&(head.len() as u64).to_le_bytes());
    buf.extend_from_slice(&head);
    for f in fields {
        for v in *f {
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    super::atomic_write(path, &buf)
}

/// The values of a checkpoint after its header, taken field by field.
pub struct Values {
    path: PathBuf,
    buf: Vec<u8>,
    off: usize,
}

impl Values {
    /// The next `n` values.
    pub fn take(&mut self, n: usize) -> Result<Vec<f64>> {
        if self.off + 8 * n > self.buf.len() {
            return Err(bad(&self.path, "truncated checkpoint"));
        }
        let v = self.buf[self.off..self.off + 8 * n]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        self.off += 8 * n;
        Ok(v)
    }
}

/// An error about the checkpoint `path`.
pub fn bad(path: &Path, message: &str) -> Error {
    Error::Input {
        file: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Check that a checkpoint of an `nx` x `ny` grid belongs to `grid`.
pub fn check_grid(path: &Path, (nx, ny): (usize, usize), grid: &crate::grid::Grid) -> Result<()> {
    if nx != grid.nx() || ny != grid.ny() {
        return Err(bad(
            path,
            &format!(
                "checkpoint grid {nx}x{ny} differs from the scene's {}x{}",
                grid.nx(),
                grid.ny()
            ),
        ));
    }
    Ok(())
}

/// The header of a checkpoint of either kind, as JSON (its fields are not read: `t`, `step`,
/// `scene`, ... as the run that wrote it named them), without reading its values.
pub fn read_header(path: &Path) -> Result<serde_json::Value> {
    let mut f = std::fs::File::open(path)
        .map_err(|e| bad(path, &format!("cannot open checkpoint: {e}")))?;
    let mut head = [0u8; 16];
    f.read_exact(&mut head)
        .map_err(|_| bad(path, "not a jackson2d checkpoint"))?;
    if !head.starts_with(b"J2D") {
        return Err(bad(path, "not a jackson2d checkpoint"));
    }
    let hl = u64::from_le_bytes(head[8..16].try_into().unwrap());
    let len = f.metadata().map_err(|e| bad(path, &e.to_string()))?.len();
    if 16 + hl > len {
        return Err(bad(path, "truncated checkpoint"));
    }
    let mut buf = vec![0u8; hl as usize];
    f.read_exact(&mut buf)
        .map_err(|_| bad(path, "truncated checkpoint"))?;
    serde_json::from_slice(&buf).map_err(|e| bad(path, &e.to_string()))
}

/// Read a checkpoint's header and open its values; `kind` names the run that writes `magic`.
pub fn read<H: serde::de::DeserializeOwned>(
    path: &Path,
    magic: &[u8; 8],
    kind: &str,
) -> Result<(H, Values)> {
    let mut f = std::fs::File::open(path)
        .map_err(|e| bad(path, &format!("cannot open checkpoint: {e}")))?;
    let mut buf = Vec::new();
    f.read_to_end(&mut buf)
        .map_err(|e| bad(path, &e.to_string()))?;
    if buf.len() < 16 || !buf.starts_with(b"J2D") {
        return Err(bad(path, "not a jackson2d checkpoint"));
    }
    if &buf[..8] != magic {
        return Err(bad(
            path,
            &format!("not the checkpoint of a {kind} run (the scene and the run directory differ)"),
        ));
    }
    let hl = u64::from_le_bytes(buf[8..16].try_into().unwrap()) as usize;
    if 16 + hl > buf.len() {
        return Err(bad(path, "truncated checkpoint"));
    }
    let h: H = serde_json::from_slice(&buf[16..16 + hl]).map_err(|e| bad(path, &e.to_string()))?;
    Ok((
        h,
        Values {
            path: path.to_path_buf(),
            buf,
            off: 16 + hl,
        },
    ))
}
