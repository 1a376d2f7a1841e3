//! Worker thread counts: the one check every thread count goes through (render, serve, bench,
//! farm export), and the rayon pool a checked count sizes.

use crate::error::JobError;

/// The most worker threads a run, a benchmark or a farm task may ask for.
pub const MAX_THREADS: usize = 1024;

/// The cores this process may use (1 when the system cannot say): the default thread count.
pub fn all_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Checks a thread count: 1 to [`MAX_THREADS`]. The error names the field `threads` (the
/// command line words it as its `--threads` option).
pub fn check_threads(threads: usize) -> Result<usize, JobError> {
    if (1..=MAX_THREADS).contains(&threads) {
        Ok(threads)
    } else {
        Err(JobError::field("threads", format!("must be between 1 and {MAX_THREADS}, got {threads}")))
    }
}

/// A pool of `threads` worker threads, the count checked first.
pub fn worker_pool(threads: usize) -> Result<rayon::ThreadPool, JobError> {
    let threads = check_threads(threads)?;
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|source| JobError::Threads { threads, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_counts_from_1_to_the_maximum_pass_and_others_name_the_field() {
        assert_eq!(check_threads(1).unwrap(), 1);
        assert_eq!(check_threads(MAX_THREADS).unwrap(), MAX_THREADS);
        for bad in [0, MAX_THREADS + 1] {
            let e = check_threads(bad).unwrap_err().to_string();
            assert_eq!(e, format!("threads: must be between 1 and 1024, got {bad}"), "no CLI flag in the library");
        }
        assert!(worker_pool(0).is_err());
        assert_eq!(worker_pool(2).unwrap().current_num_threads(), 2);
        assert!(all_cores() >= 1);
    }
}
