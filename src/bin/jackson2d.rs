//! The jackson2d command line.
//!
//! ```text
//! jackson2d run SCENE.toml --out DIR [--set key=value ...] [--restart | --overwrite] [--threads N]
//!               [--progress auto|lines|quiet]
//! jackson2d check SCENE.toml [--set key=value ...]
//! jackson2d sweep SWEEP.toml [--out DIR] [--jobs N] [--threads T] [--retry-failed] [--only I,J]
//!                 [--emit slurm|parallel] [--gather-only] [--dry-run]
//! jackson2d analyse RUN_DIR [--out DIR] [--dem CSV] [--dem-number I|J|K] [--moving-fraction F]
//! ```
//!
//! Exit status: 0 success, 2 bad input (the message names the file, the key and what is allowed),
//! 1 a run that failed.

use clap::{Parser, Subcommand, ValueEnum};
use jackson2d::error::Error;
use jackson2d::scene::Scene;
use jackson2d::simulation::{Progress, RunOptions, run};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "jackson2d",
    version,
    about = "2D Eulerian granular flow solver (Jackson two-phase model, mu(I) viscoplastic rheology)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum ProgressArg {
    Auto,
    Lines,
    Quiet,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene into an output directory.
    Run {
        scene: PathBuf,
        /// output directory (created if needed)
        #[arg(long)]
        out: PathBuf,
        /// override a scene key, e.g. --set mesh.refine=4
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// continue from DIR/checkpoint.bin
        #[arg(long)]
        restart: bool,
        /// replace the run DIR holds (the files a run writes are removed first, nothing else)
        #[arg(long, conflicts_with = "restart")]
        overwrite: bool,
        /// worker threads of the sparse factorisations (0: all cores); one is the fastest measured
        /// on this project's grids up to 1.2e5 cells on 2 cores (validation/benchmarks/README.md)
        #[arg(long, default_value_t = 1)]
        threads: usize,
        #[arg(long, value_enum, default_value = "auto")]
        progress: ProgressArg,
    },
    /// Check a scene and print the resolved scene and the grid.
    Check {
        scene: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a grid of overrides of one scene, resume it, gather its summaries or write it as
    /// cluster jobs (the sweep file: SCENES.md, "Sweeps").
    Sweep(SweepArgs),
    /// Analyse a run directory as 003 does (deposit, front, centre of mass, moving region,
    /// stages, coarse-grained rheology, DEM comparison) into RUN_DIR/analysis.
    Analyse {
        run_dir: PathBuf,
        /// output directory (default RUN_DIR/analysis)
        #[arg(long)]
        out: Option<PathBuf>,
        /// a DEM coarse-grained curve (CSV: number,phi,mu[,weight,phi_err,mu_err]) to compare with
        #[arg(long)]
        dem: Option<PathBuf>,
        /// the number of the DEM curve's `number` column when the file has no `#number=` line
        #[arg(long, value_name = "I|J|K")]
        dem_number: Option<String>,
        /// static threshold as a fraction of the rms grain speed at the kinetic-energy peak
        #[arg(long, default_value_t = jackson2d::analysis::MOVING_FRACTION)]
        moving_fraction: f64,
    },
}

#[derive(clap::Args)]
struct SweepArgs {
    sweep: PathBuf,
    /// the sweep directory (replaces `out` of the sweep file)
    #[arg(long)]
    out: Option<PathBuf>,
    /// runs at the same time (default: available cores / threads, at least 1)
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    jobs: Option<usize>,
    /// worker threads of each run (0: all cores)
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// run the failed runs again, from scratch
    #[arg(long)]
    retry_failed: bool,
    /// only these run indices (a cluster task)
    #[arg(long, value_delimiter = ',', value_name = "INDEX[,INDEX..]")]
    only: Option<Vec<usize>>,
    /// write a Slurm job array (sweep.slurm) or a GNU parallel list (jobs.txt); run nothing
    #[arg(long, value_enum, conflicts_with_all = ["gather_only", "dry_run"])]
    emit: Option<EmitArg>,
    /// only write summaries.csv and summaries.json
    #[arg(long, conflicts_with = "dry_run")]
    gather_only: bool,
    /// print what would run; write nothing
    #[arg(long)]
    dry_run: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum EmitArg {
    Slurm,
    Parallel,
}

fn input_error(e: &Error) -> bool {
    matches!(
        e,
        Error::Input { .. }
            | Error::Value { .. }
            | Error::Grid(_)
            | Error::Boundary(_)
            | Error::Output { .. }
    )
}

fn analyse(
    run_dir: PathBuf,
    out: Option<PathBuf>,
    dem: Option<PathBuf>,
    dem_number: Option<String>,
    moving_fraction: f64,
) -> Result<(), Error> {
    use jackson2d::analysis::{Options, analyse, rheology::NumberKind};
    let dem_number = match dem_number {
        None => None,
        Some(s) => Some(NumberKind::parse(&s).ok_or_else(|| Error::Input {
            file: dem.clone().unwrap_or_else(|| run_dir.clone()),
            message: format!("--dem-number {s}: must be I, J or K"),
        })?),
    };
    let opts = Options {
        out,
        dem,
        dem_number,
        moving_fraction,
    };
    let a = analyse(&run_dir, &opts)?;
    let d = &a.deposit.1;
    eprintln!(
        "collapse: r = {:.4}, T_95 = {:.4}, t_stop = {:.4}, T_i = {:.4}, T_v = {:.4e}; deposit ({:?}) tan alpha = {:.4}, tan alpha_t = {:.4}, H_f/L_i = {:.4}",
        a.arrest.runout,
        a.arrest.t95,
        a.arrest.t_stop,
        a.time_scales.t_i,
        a.time_scales.t_v,
        d.shape,
        d.tan_alpha,
        d.tan_alpha_t,
        d.h_f / a.column.l_i
    );
    eprintln!(
        "stages: t_0 = {:.4} ({}), t_ii = {:.4}; {} coarse-grained samples at {} times",
        a.stages.t_0,
        if a.stages.stage_0 {
            "a stage"
        } else {
            "no stage (.0)"
        },
        a.stages.t_ii,
        a.samples.len(),
        a.sample_times.len()
    );
    if let Some(d) = &a.dem {
        eprintln!(
            "DEM ({}): {} bins compared, rms phi {:.4e}, rms mu {:.4e}",
            d.number.name(),
            d.bins_compared,
            d.rms_phi,
            d.rms_mu
        );
    }
    eprintln!("output: {}", a.out_dir.display());
    Ok(())
}

/// One malloc arena for the whole process (glibc; unless `MALLOC_ARENA_MAX` is set). glibc gives
/// each thread that allocates its own arena, and the rayon worker's (the multigrid set-up's
/// scratch, faer's parallel factorisation) holds freed memory the main thread's cannot reuse:
/// peak RSS of the dry collapse at 94,080 cells 163 -> 156 MB with the multigrid, 354 -> 340 MB
/// with the factor, CPU time unchanged within the noise (validation/benchmarks/README.md,
/// "Memory trims, fourth session"). The threads allocate little inside their loops, so the shared
/// arena's lock is not contended.
fn one_malloc_arena() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("MALLOC_ARENA_MAX").is_none() {
        // SAFETY: mallopt only sets an allocator parameter; called before any thread starts.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 1);
        }
    }
}

fn main() -> ExitCode {
    one_malloc_arena();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            scene,
            out,
            set,
            restart,
            overwrite,
            threads,
            progress,
        } => {
            jackson2d::set_threads(threads);
            Scene::load(&scene, &set).and_then(|s| {
                for w in s.warnings() {
                    eprintln!("warning: {w}");
                }
                let progress = match progress {
                    ProgressArg::Auto => Progress::Auto,
                    ProgressArg::Lines => Progress::Lines,
                    ProgressArg::Quiet => Progress::Quiet,
                };
                let summary = run(&s, &RunOptions { out_dir: out.clone(), restart, overwrite, progress })?;
                eprintln!(
                    "done: {} steps, {} cells, wall {:.1} s, cpu {:.1} s, {:.2} us/cell-step, peak RSS {:.0} MB, max mass error {:.1e}",
                    summary.steps, summary.cells, summary.wall_time_s, summary.cpu_time_s, summary.us_per_cell_step, summary.peak_rss_mb, summary.max_mass_error
                );
                // what `precond = "auto"` took where it left the factor (the multigrid: memory
                // linear in the unknowns, more CPU than the factor where that fits)
                let auto = |p: &jackson2d::linsolve::SolverParams| {
                    p.precond == jackson2d::linsolve::Precond::Auto
                };
                let nm = &s.spec.numerics;
                for (name, key, params, took) in [
                    ("momentum", "momentum_solver", &nm.momentum_solver, &summary.momentum_precond),
                    ("pressure", "pressure_solver", &nm.pressure_solver, &summary.pressure_precond),
                ] {
                    if auto(params) && took == "amg" {
                        eprintln!(
                            "solver: the {name} system's factor is above numerics.{key}.factor_limit_mb = {} MB: auto took the multigrid, whose memory is linear in the unknowns (a larger limit, or precond = \"cholesky\", keeps the factor)",
                            params.factor_limit_mb
                        );
                    }
                }
                if summary.picard_unconverged_steps > 0 {
                    eprintln!(
                        "passes: {} of {} steps ended above numerics.picard_tol (last relative change: geometric mean {:.1e}, largest {:.1e}): the result carries that iteration error",
                        summary.picard_unconverged_steps, summary.steps, summary.picard_change_geomean, summary.picard_change_max
                    );
                }
                // two-phase runs (the one-velocity runs count cells outside Barker et al.'s mu(I)
                // window every step in diagnostics.csv; their largest fraction comes from the start
                // and the stop, at small I, and their run-outs converge: validation/rondon/README.md
                // finding 13)
                if s.spec.two_phase.is_some() && summary.max_ill_posed_fraction > 0.0 {
                    eprintln!(
                        "well-posedness: up to {:.1} % of the analysed contact cells were ill-posed at an output time (wellposed.csv, the snapshots' wp_index): where such cells carry the deformation, the result depends on the grid",
                        100.0 * summary.max_ill_posed_fraction
                    );
                }
                if let Some(c) = &summary.collapse {
                    eprintln!("collapse: runout r = {:.4}, H_f/L_i = {:.4}, t_stop = {:.3}, t95 = {:.3}", c.runout, c.final_height, c.t_stop, c.t95);
                }
                eprintln!("output: {}", out.display());
                Ok(())
            })
        }
        Command::Sweep(a) => {
            use jackson2d::sweep::{Emit, Mode, Options};
            let mode = match (a.emit, a.gather_only, a.dry_run) {
                (Some(EmitArg::Slurm), ..) => Mode::Emit(Emit::Slurm),
                (Some(EmitArg::Parallel), ..) => Mode::Emit(Emit::Parallel),
                (None, true, _) => Mode::GatherOnly,
                (None, false, true) => Mode::DryRun,
                (None, false, false) => Mode::Run,
            };
            let opts = Options {
                out: a.out,
                jobs: a.jobs,
                threads: a.threads,
                retry_failed: a.retry_failed,
                only: a.only,
                mode,
            };
            match jackson2d::sweep::sweep(&a.sweep, &opts) {
                Ok(report) => return report.exit_code(),
                Err(e) => Err(e),
            }
        }
        Command::Check { scene, set } => Scene::load(&scene, &set).and_then(|s| {
            let g = s.grid()?;
            for w in s.warnings() {
                eprintln!("warning: {w}");
            }
            print!("{}", s.resolved_toml());
            eprintln!(
                "grid: {} x {} = {} cells, x in [{}, {}], y in [{}, {}], smallest cell {:.4e}",
                g.nx(),
                g.ny(),
                g.ncells(),
                g.x.range().0,
                g.x.range().1,
                g.y.range().0,
                g.y.range().1,
                g.min_spacing()
            );
            Ok(())
        }),
        Command::Analyse {
            run_dir,
            out,
            dem,
            dem_number,
            moving_fraction,
        } => analyse(run_dir, out, dem, dem_number, moving_fraction),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            if input_error(&e) {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
