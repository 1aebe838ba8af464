//! jackson2d: a 2D Eulerian solver for dense granular flows (the dry mu(I) one-velocity limit of
//! Jackson's two-phase equations) on a staggered grid. Layout and data flow: ARCHITECTURE.md.
pub mod advection;
pub mod amg;
pub mod analysis;
pub mod analytic;
pub mod anderson;
pub mod boundary;
pub mod diagnostics;
pub mod error;
pub mod field;
pub mod grid;
pub mod linsolve;
pub mod model;
pub mod momentum;
pub mod operators;
pub mod physics;
pub mod pressure;
pub mod run_dir;
pub mod scene;
pub mod simulation;
pub mod state;
pub mod strain;
pub mod sweep;
pub mod timestepper;
pub mod twophase;
pub mod wall_friction;
pub mod writers;

/// Use `threads` worker threads (0: all cores) for rayon and faer; returns the number set. The
/// global rayon pool can be built once per process: later calls keep the first pool.
pub fn set_threads(threads: usize) -> usize {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global();
    faer::set_global_parallelism(if threads > 1 {
        faer::Par::rayon(threads)
    } else {
        faer::Par::Seq
    });
    threads
}
