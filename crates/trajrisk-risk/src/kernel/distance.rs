//! The minimum distance of a pair that never touches, from the pair pass's margin norms (the
//! scan of [`crate::min_distance`]).

use crate::candidate::EgoCandidate;
use crate::min_distance::min_distance_over_samples;
use crate::obb::{distance_disjoint_obb_obb, margins_obb_obb};
use crate::track::{OtherMotion, Track};

/// Smallest box distance over the first `n` grid samples (to 1e-6 relative), starting from
/// the sample with the smallest lower bound (`lb_sq_m2`: squared margin norms in chunks of
/// eight, the lanes past `n` repeating the last sample; `min_lb_sq` the smallest of them,
/// first reached at sample `start`) and visiting only samples whose bound can still beat it;
/// `candidates` is a reusable buffer. Only for pairs that never touch.
pub(super) fn min_distance(
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    lb_sq_m2: &[f32],
    n: usize,
    (min_lb_sq, start): (f32, usize),
    candidates: &mut Vec<usize>,
) -> f64 {
    let chunks = lb_sq_m2.as_chunks::<8>().0;
    // Eight samples at a time as a bit mask (the comparison vectorises), ascending, below n.
    #[inline(always)]
    fn scan(chunks: &[[f32; 8]], n: usize, out: &mut Vec<usize>, hit: impl Fn(f32) -> bool) {
        for (c, chunk) in chunks.iter().enumerate() {
            let hits: [bool; 8] = std::array::from_fn(|l| hit(chunk[l]));
            let mut bits = hits
                .iter()
                .enumerate()
                .fold(0u32, |b, (l, &h)| b | (u32::from(h) << l));
            while bits != 0 {
                let j = 8 * c + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if j >= n {
                    return;
                }
                out.push(j);
            }
        }
    }
    let dist = |j: usize| distance_disjoint_obb_obb(&ego.obb_at_sample(j), &other.obb_at_sample(j));
    // For parallel boxes (the common case of two cars along the lanes) the margins' norm is
    // the distance itself; evaluated again in f64.
    let (ua, ub) = (ego.samples[start].axis, other.samples[start].axis);
    if (ua[0] * ub[1] - ua[1] * ub[0]).abs() <= 1e-12 {
        let m = margins_obb_obb(&ego.obb_at_sample(start), &other.obb_at_sample(start));
        let (x, y) = (m.longitudinal_m, m.lateral_m);
        return (x * x + y * y).sqrt();
    }
    // The single-precision bounds are deflated by 1e-5 so that rounding cannot make them
    // exceed the distance. When the bound (nearly) meets the distance found, no other sample
    // can be closer by more than that, and the scan is skipped.
    let deflate = 1.0 - 1e-5;
    min_distance_over_samples(
        start,
        f64::from(min_lb_sq) * deflate,
        1e-6,
        |j| f64::from(lb_sq_m2[j]) * deflate,
        move |best_sq| {
            // Collect first, then measure: keeps the scan free of calls (and register
            // spills). In single precision, with the threshold rounded up: a superset of the
            // samples whose deflated bound is below the distance found.
            let threshold = ((best_sq / deflate) * (1.0 + 1e-6)) as f32;
            candidates.clear();
            scan(chunks, n, candidates, |v| v < threshold);
            let found: &Vec<usize> = candidates;
            found.iter().copied()
        },
        dist,
    )
}
