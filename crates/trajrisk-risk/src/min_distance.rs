//! The smallest box distance over the samples of a pair that never touches, for every
//! sampled motion (the risk kernel's tracks, [`crate::sampled`]'s trajectories).
//!
//! Each motion brings a cheap lower bound of the squared distance at every sample (the risk
//! pass's margins, the boxes' axis-aligned bounding boxes); the exact distance is then needed
//! only at the sample with the smallest bound and where a bound can still beat the best
//! distance found so far.

/// Smallest `distance_m(j)` over the samples: `distance_m(start)` first (`start` a sample
/// with the smallest bound, `min_lower_sq`), done when that meets the bound within
/// `rel_tol` (relative, on the squares; 0 keeps the exact minimum), else every sample of
/// `candidates(best²)` whose `lower_sq(j)` is below the best square so far. `candidates`
/// must yield, ascending, at least the samples whose bound is below the square it is given.
#[inline]
pub(crate) fn min_distance_over_samples<C: IntoIterator<Item = usize>>(
    start: usize,
    min_lower_sq: f64,
    rel_tol: f64,
    lower_sq: impl Fn(usize) -> f64,
    candidates: impl FnOnce(f64) -> C,
    distance_m: impl Fn(usize) -> f64,
) -> f64 {
    let mut best = distance_m(start);
    let best_sq = best * best;
    // No other sample can be closer (by more than the tolerance): nothing to scan.
    if best_sq <= min_lower_sq * (1.0 + rel_tol) {
        return best;
    }
    for j in candidates(best_sq) {
        if j != start && lower_sq(j) < best * best {
            best = best.min(distance_m(j));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scan measures what a bound cannot rule out and finds the minimum of all samples.
    #[test]
    fn the_scan_finds_the_minimum_and_skips_what_the_bounds_rule_out() {
        let d = [2.5, 1.5, 3.0, 1.2];
        let lb = [4.0, 1.0, 9.0, 1.44];
        let measured = std::cell::RefCell::new(Vec::new());
        let m = min_distance_over_samples(
            1,
            1.0,
            0.0,
            |j| lb[j],
            |_| 0..4,
            |j| {
                measured.borrow_mut().push(j);
                d[j]
            },
        );
        assert_eq!(m, 1.2);
        // From sample 1 (1.5 m): the bounds of samples 0 (2 m) and 2 (3 m) rule them out,
        // sample 3's (1.2 m) does not.
        assert_eq!(*measured.borrow(), [1, 3]);
        // A start whose distance meets its bound ends the scan there.
        let m = min_distance_over_samples(3, 1.44, 0.0, |j| lb[j], |_| 0..4, |j| d[j]);
        assert_eq!(m, 1.2);
    }
}
