//! The run directory of `jackson2d run SCENE --out DIR`: the checks made before a run writes
//! anything into it.
//!
//! A restart (`--restart`) continues the run whose checkpoint is `DIR/checkpoint.bin`, so its
//! scene must be that run's. The checkpoint records the run's resolved scene
//! ([`crate::writers::checkpoint`]; one written before it did not: then `DIR/scene.resolved.toml`,
//! which every run writes when it starts, is the record). Both are compared as resolved scenes
//! ([`Scene::resolved_value`]: defaults filled in, `extends` merged, the mesh inlined), so that
//! the same scene given through another file, a base or overrides is the same. They may differ
//! only in [`CONTINUATION_KEYS`], the keys that say how far a run goes and what it writes, not
//! what it computes: `time.t_end`, `time.max_steps`, the two stopping rules `time.steady_tol`
//! and `collapse.stop_after_rest`, and every `output.*` key. (`--threads` and `--progress` are
//! options of the command, not keys of the scene, and may change too.) Anything else (a
//! friction coefficient, a drag exponent, a density, the grid, the initial state, the numerics
//! and solvers, the scene's name) is refused: the run would go on with other physics than it
//! started with, under a scene.resolved.toml that says neither. The restart's `time.t_end` must
//! also lie after the checkpoint's time: a run cannot be continued backwards, and one that
//! reached its `t_end` has nothing to continue (unless its summary.json is missing: a run killed
//! after its last checkpoint is finished by the restart).

use crate::error::Result;
use crate::scene::Scene;
use crate::writers::checkpoint;
use std::path::Path;

/// The keys (and tables) of a scene that a restart may change: how far the run goes and what
/// it writes. A key matches itself and every key below it (`output` is every `output.*` key).
pub const CONTINUATION_KEYS: &[&str] = &[
    "time.t_end",
    "time.max_steps",
    "time.steady_tol",
    "collapse.stop_after_rest",
    "output",
];

/// The keys allowed to change, as a restart's message lists them.
const CONTINUATION_TEXT: &str = "time.t_end, time.max_steps, time.steady_tol, \
collapse.stop_after_rest and the output.* keys (and the options --threads and --progress)";

/// At most this many differing keys are named in a restart's message.
const KEYS_NAMED: usize = 3;

/// One key whose value differs between two resolved scenes: (key, the run's, the restart's).
type Difference = (String, String, String);

/// Whether `key` is one of [`CONTINUATION_KEYS`] or lies below one.
fn may_change(key: &str) -> bool {
    CONTINUATION_KEYS.iter().any(|c| {
        key == *c
            || key
                .strip_prefix(c)
                .is_some_and(|r| r.starts_with('.') || r.starts_with('['))
    })
}

/// A value as a message shows it: a number, a string or a short array as in TOML, a table as
/// "(a table)", nothing as "(absent)".
fn show(v: Option<&toml::Value>) -> String {
    match v {
        None => "(absent)".into(),
        Some(toml::Value::Table(_)) => "(a table)".into(),
        Some(v) => {
            let s = v.to_string();
            if s.chars().count() > 80 {
                format!("{}...", s.chars().take(77).collect::<String>())
            } else {
                s
            }
        }
    }
}

/// A time in a message: as written in a scene (0.25) between 1e-3 and 1e6, else with an exponent;
/// the digits that read back as the same number either way.
fn seconds(t: f64) -> String {
    if t == 0.0 || (1e-3..1e6).contains(&t.abs()) {
        format!("{t}")
    } else {
        format!("{t:e}")
    }
}

/// Whether two TOML leaves are the same value (a float by its bits, so that NaN is NaN).
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    match (a, b) {
        (toml::Value::Float(x), toml::Value::Float(y)) => x.to_bits() == y.to_bits() || x == y,
        _ => a == b,
    }
}

/// Every key below `path` whose value differs between `a` (the run's) and `b` (the restart's),
/// in key order: tables key by key, arrays of the same length element by element.
fn differences(
    path: &str,
    a: Option<&toml::Value>,
    b: Option<&toml::Value>,
    out: &mut Vec<Difference>,
) {
    use toml::Value::{Array, Table};
    match (a, b) {
        (Some(Table(x)), Some(Table(y))) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                differences(&p, x.get(k), y.get(k), out);
            }
        }
        (Some(Array(x)), Some(Array(y))) if x.len() == y.len() => {
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                differences(&format!("{path}[{i}]"), Some(u), Some(v), out);
            }
        }
        (Some(u), Some(v)) if same(u, v) => {}
        (None, None) => {}
        _ => out.push((path.to_string(), show(a), show(b))),
    }
}

/// The keys outside [`CONTINUATION_KEYS`] in which the resolved scene `now` differs from the
/// run's, `run`.
pub fn scene_changes(run: &toml::Value, now: &toml::Value) -> Vec<Difference> {
    let mut d = Vec::new();
    differences("", Some(run), Some(now), &mut d);
    d.retain(|(k, ..)| !may_change(k));
    d
}

/// The checks of `--restart` in `out` before anything is written: the checkpoint's scene is
/// `scene` up to [`CONTINUATION_KEYS`], and `scene`'s `time.t_end` lies after its time. A
/// directory without a checkpoint is left to the checkpoint's reader.
pub fn check_restart(scene: &Scene, out: &Path) -> Result<()> {
    let ckpt = out.join("checkpoint.bin");
    if !ckpt.is_file() {
        return Ok(());
    }
    let header = checkpoint::read_header(&ckpt)?;
    let resolved = out.join("scene.resolved.toml");
    let (text, source) = match header.get("scene").and_then(|s| s.as_str()) {
        Some(s) => (s.to_string(), "recorded in the checkpoint".to_string()),
        None => match std::fs::read_to_string(&resolved) {
            Ok(s) => (
                s,
                format!(
                    "the checkpoint, from an older jackson2d, records none: {} is the record",
                    resolved.display()
                ),
            ),
            Err(e) => {
                return Err(checkpoint::bad(
                    &ckpt,
                    &format!(
                        "the checkpoint, from an older jackson2d, records no scene and {} cannot be read ({e}): the run's scene is unknown and a restart cannot check that it continues it; run the scene without --restart into another --out",
                        resolved.display()
                    ),
                ));
            }
        },
    };
    let run = Scene::resolved_value_of(&text).map_err(|m| {
        checkpoint::bad(
            &ckpt,
            &format!("the run's scene ({source}) does not read with this jackson2d: {m}"),
        )
    })?;
    let now = scene
        .resolved_value()
        .map_err(|m| checkpoint::bad(&ckpt, &format!("the scene does not serialise: {m}")))?;
    let changes = scene_changes(&run, &now);
    if !changes.is_empty() {
        let mut named: Vec<String> = changes
            .iter()
            .take(KEYS_NAMED)
            .map(|(k, a, b)| format!("`{k}` = {b}, the run's {a}"))
            .collect();
        if changes.len() > KEYS_NAMED {
            named.push(format!("and {} more", changes.len() - KEYS_NAMED));
        }
        return Err(checkpoint::bad(
            &ckpt,
            &format!(
                "the scene is not the run's ({source}): {}. A restart continues the run's own scene and may change only {CONTINUATION_TEXT}; run the changed scene without --restart, into another --out and start it there",
                named.join("; ")
            ),
        ));
    }
    let t = header.get("t").and_then(|t| t.as_f64()).unwrap_or(0.0);
    let t_end = scene.spec.time.t_end;
    let eps = 1e-12 * t_end;
    let (ts, te) = (seconds(t), seconds(t_end));
    if t > t_end + eps {
        return Err(checkpoint::bad(
            &ckpt,
            &format!(
                "the checkpoint is at t = {ts} s, after time.t_end = {te} s: a restart continues a run forward, to a time.t_end after {ts} s (--set time.t_end=T); to run the scene to {te} s, run it without --restart into another --out"
            ),
        ));
    }
    if t >= t_end - eps && out.join("summary.json").is_file() {
        return Err(checkpoint::bad(
            &ckpt,
            &format!(
                "the run reached time.t_end = {te} s already (its checkpoint is at t = {ts} s): nothing to continue; give a later time.t_end (--set time.t_end=T) to continue it"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(text: &str) -> toml::Value {
        toml::Value::Table(toml::from_str(text).unwrap())
    }

    #[test]
    fn the_continuation_keys_may_change_and_nothing_else() {
        assert!(may_change("time.t_end") && may_change("output") && may_change("output.every"));
        assert!(may_change("output.vtk_encoding.compress"));
        assert!(!may_change("time.t_end_x") && !may_change("time.dt_max"));
        assert!(!may_change("outputs") && !may_change("collapse.l_i"));
        let run = value(
            "[time]\nt_end = 1.0\n[output]\nevery = 0.1\n[grains]\nrho_s = 2500.0\n[[initial.phi]]\nvalue = 0.55\n",
        );
        let now = value(
            "[time]\nt_end = 2.0\nmax_steps = 5\n[grains]\nrho_s = 2600.0\n[[initial.phi]]\nvalue = 0.6\n[two_phase]\nxi = 1.0\n",
        );
        let d = scene_changes(&run, &now);
        let keys: Vec<&str> = d.iter().map(|(k, ..)| k.as_str()).collect();
        assert_eq!(keys, ["grains.rho_s", "initial.phi[0].value", "two_phase"]);
        assert_eq!((d[0].1.as_str(), d[0].2.as_str()), ("2500.0", "2600.0"));
        assert_eq!(
            (d[2].1.as_str(), d[2].2.as_str()),
            ("(absent)", "(a table)")
        );
        assert!(scene_changes(&run, &run).is_empty());
        // an array of another length is one difference
        let longer = value("[[initial.phi]]\nvalue = 0.55\n[[initial.phi]]\nvalue = 0.1\n");
        let shorter = value("[[initial.phi]]\nvalue = 0.55\n");
        let d = scene_changes(&shorter, &longer);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].0, "initial.phi");
    }
}
