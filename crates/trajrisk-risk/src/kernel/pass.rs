//! The vectorised per-pair loops: one f32 pass over a pair's samples (margins on the ego's
//! axes, the separating-axis certificate, spatial term, union factor) in its variants for the
//! mean motion, for draws and for the certificate alone, the temporal term, and the
//! accumulation of draws' factors.

use crate::candidate::EgoCandidate;
use crate::risk::{RiskWeights, exp_neg, exp_neg_f32};
use crate::track::{OtherMotion, Track};

/// `w_ttc exp(-TTC²/(2σ1²)) exp(-(t_j - TTC)²/(2σ2²))` for every grid time into `out`, then
/// zeros up to `len` (the padding of the risk loop's buffers).
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
pub(crate) fn temporal_terms(
    w: &RiskWeights,
    ttc_s: f64,
    times_s: &[f64],
    len: usize,
    out: &mut Vec<f32>,
) {
    let factor = w.ttc_factor(ttc_s);
    let n = times_s.len();
    out.clear();
    out.resize(len.max(n), 0.0);
    for (o, &t) in out[..n].iter_mut().zip(times_s) {
        let dt = t - ttc_s;
        *o = (factor * exp_neg(-dt * dt * w.inv_2s2_sq)) as f32;
    }
}

/// What [`pair_pass`] found about one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PairPass {
    /// The first sample whose sub-step the separating-axis certificate cannot prove apart,
    /// `None` when it proves the boxes apart over the whole horizon.
    pub(crate) first_touch: Option<usize>,
    /// Smallest squared margin norm over the samples (a lower bound of the squared box
    /// distance), m².
    pub(crate) min_lb_sq_m2: f32,
    /// The first sample where it is reached.
    pub(crate) min_lb_at: usize,
}

/// One pass over a pair's samples: its margins, spatial term and union factor.
///
/// Per sample it stores the spatial term `w_MDM exp(-(MDM_x² / (2σ3²) + MDM_y² / (2σ4²)))` of
/// eq. 20 (from the gaps between the boxes' projections on the ego's axes, the arithmetic of
/// [`crate::obb::margins_obb_obb`] written over arrays so that it vectorises), the squared margin norm,
/// and `keep_out[j] = keep_in[j] (1 - risk_i(t_j))` with the temporal term `temporal[j]` of a
/// pair that does not touch (most pairs; [`rescale_pair`] redoes it for one that does).
///
/// The certificate: on a sub-step `[t_j, t_j+1]` the boxes cannot touch when the gap on one
/// of the ego's axes L at t_j exceeds what the pair can close on it, `max(0, -σ v_rel(t_j)·L)
/// h + slack_ego + slack_other` (σ the side of L the other box is on; the slacks, see
/// [`crate::track::SoaChunk::slack_m`], bound what acceleration and turning add), plus the
/// contact tolerance and a margin for single precision: the bound of [`crate::ttc`] on the
/// ego's two axes. A fixed axis that separates the projections separates the boxes;
/// [`PairPass::first_touch`] is the first sub-step without that proof.
///
/// Where the target has FMA the products are fused (rounding differs from the other targets
/// by a few ulp; every target stays within the documented 1e-6 of eq. 20/21, see the crate
/// docs).
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512vl+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+sse4.1"
))]
pub(crate) fn pair_pass(
    w: &RiskWeights,
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    step_s: &[f32],
    tolerance_m: f32,
    temporal: &[f32],
    keep_in: &[f32],
    keep_out: &mut [f32],
    spatial: &mut [f32],
    lb_sq_m2: &mut [f32],
) -> PairPass {
    let nc = n_chunks(ego, other);
    let keep_in = &keep_in.as_chunks::<8>().0[..nc];
    let keep_out = &mut keep_out.as_chunks_mut::<8>().0[..nc];
    pair_pass_impl::<true, true, { multiversion::target::target_cfg_f!(target_feature = "fma") }>(
        w,
        ego,
        other,
        (step_s, tolerance_m, temporal),
        spatial,
        lb_sq_m2,
        // Whole chunks by value: no aliasing for the compiler to fear, so each is one vector.
        |c, f| {
            let k_in = keep_in[c];
            keep_out[c] = std::array::from_fn(|l| k_in[l] * f[l]);
        },
    )
}

/// [`pair_pass`] for the draws of the uncertainty-aware mode: the factors `1 - risk_i(t_j)`
/// of a pair that does not touch go to `keep_out`. The margin norms of the minimum distance
/// go to `lb_sq_m2` when given (else [`PairPass::min_lb_sq_m2`] is infinite).
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512vl+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+sse4.1"
))]
pub(crate) fn pair_pass_draw(
    w: &RiskWeights,
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    (step_s, tolerance_m, temporal): (&[f32], f32, &[f32]),
    keep_out: &mut [f32],
    spatial: &mut [f32],
    lb_sq_m2: Option<&mut [f32]>,
) -> PairPass {
    const FMA: bool = multiversion::target::target_cfg_f!(target_feature = "fma");
    let keep_out = &mut keep_out.as_chunks_mut::<8>().0[..n_chunks(ego, other)];
    let terms = (step_s, tolerance_m, temporal);
    // One closure per instantiation, so that each is inlined into its pass.
    match lb_sq_m2 {
        Some(lb) => pair_pass_impl::<true, true, FMA>(w, ego, other, terms, spatial, lb, |c, f| {
            keep_out[c] = *f;
        }),
        None => {
            pair_pass_impl::<false, true, FMA>(w, ego, other, terms, spatial, &mut [], |c, f| {
                keep_out[c] = *f;
            })
        }
    }
}

/// Where one draw of a vehicle goes in the uncertainty-aware mode: the sum over the vehicle's
/// draws and the product of the draw's scene, each with the value it had before the draw
/// (so that a pair found to touch can be redone, see [`redo_draw`]); rows of the padded
/// length.
pub(crate) struct DrawSink<'a> {
    pub(crate) sum: &'a mut [f32],
    pub(crate) scene: &'a mut [f32],
    pub(crate) sum_before: &'a mut [f32],
    pub(crate) scene_before: &'a mut [f32],
}

impl DrawSink<'_> {
    /// The same rows, borrowed again.
    pub(crate) fn reborrow(&mut self) -> DrawSink<'_> {
        DrawSink {
            sum: self.sum,
            scene: self.scene,
            sum_before: self.sum_before,
            scene_before: self.scene_before,
        }
    }
}

/// [`pair_pass_draw`] with the factors of a pair that does not touch accumulated at once into
/// `sink` (`sum += f`, `scene *= f`, the same arithmetic as [`accumulate_draws`], draw by
/// draw), for a vehicle whose draws each belong to one scene; the margin norms to `lb_sq_m2`
/// when given.
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512vl+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+sse4.1"
))]
pub(crate) fn pair_pass_draw_into(
    w: &RiskWeights,
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    (step_s, tolerance_m, temporal): (&[f32], f32, &[f32]),
    spatial: &mut [f32],
    sink: DrawSink<'_>,
    lb_sq_m2: Option<&mut [f32]>,
) -> PairPass {
    const FMA: bool = multiversion::target::target_cfg_f!(target_feature = "fma");
    let nc = n_chunks(ego, other);
    let sum = &mut sink.sum.as_chunks_mut::<8>().0[..nc];
    let scene = &mut sink.scene.as_chunks_mut::<8>().0[..nc];
    let sum_before = &mut sink.sum_before.as_chunks_mut::<8>().0[..nc];
    let scene_before = &mut sink.scene_before.as_chunks_mut::<8>().0[..nc];
    let terms = (step_s, tolerance_m, temporal);
    // Whole chunks by value: no aliasing for the compiler to fear, so each is one vector.
    #[inline(always)]
    fn add(
        c: usize,
        f: &[f32; 8],
        [sum, scene, sum_before, scene_before]: &mut [&mut [[f32; 8]]; 4],
    ) {
        let (s, r) = (sum[c], scene[c]);
        (sum_before[c], scene_before[c]) = (s, r);
        sum[c] = std::array::from_fn(|l| s[l] + f[l]);
        scene[c] = std::array::from_fn(|l| r[l] * f[l]);
    }
    let mut rows = [sum, scene, sum_before, scene_before];
    // One closure per instantiation, so that each is inlined into its pass.
    match lb_sq_m2 {
        Some(lb) => pair_pass_impl::<true, true, FMA>(w, ego, other, terms, spatial, lb, |c, f| {
            add(c, f, &mut rows);
        }),
        None => {
            pair_pass_impl::<false, true, FMA>(w, ego, other, terms, spatial, &mut [], |c, f| {
                add(c, f, &mut rows);
            })
        }
    }
}

/// The certificate of [`pair_pass_draw`] alone, for draws that only count contacts
/// ([`PairPass::first_touch`]; no risk terms, no minimum distance).
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512vl+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+sse4.1"
))]
pub(crate) fn pair_pass_contact(
    w: &RiskWeights,
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    (step_s, tolerance_m, temporal): (&[f32], f32, &[f32]),
) -> PairPass {
    pair_pass_impl::<false, false, { multiversion::target::target_cfg_f!(target_feature = "fma") }>(
        w,
        ego,
        other,
        (step_s, tolerance_m, temporal),
        &mut [],
        &mut [],
        |_, _| {},
    )
}

/// For a pair of [`pair_pass_draw_into`] that touches: its factors again, with its temporal
/// term and the spatial term the pass stored, into the sum and the scene from their values
/// before the draw.
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
pub(crate) fn redo_draw(temporal: &[f32], spatial: &[f32], sink: DrawSink<'_>) {
    let n = sink.sum.len();
    let (temporal, spatial) = (&temporal[..n], &spatial[..n]);
    let (sum_before, scene_before) = (&sink.sum_before[..n], &sink.scene_before[..n]);
    let scene = &mut sink.scene[..n];
    for j in 0..n {
        let f = (1.0 - (temporal[j] + spatial[j])).max(0.0);
        sink.sum[j] = sum_before[j] + f;
        scene[j] = scene_before[j] * f;
    }
}

/// The chunks of eight samples a pair pass runs over.
#[inline(always)]
fn n_chunks(ego: &Track<EgoCandidate>, other: &Track<OtherMotion>) -> usize {
    ego.soa.chunks.len().min(other.soa.chunks.len())
}

/// `a b + c`, fused where the target has FMA (`FMA`, chosen per target-feature version).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// [`exp_neg_f32`] with the polynomial's products fused where the target has FMA (the same
/// reduction and polynomial; the rounding differs by a few ulp).
#[inline(always)]
fn exp_neg_f32_with<const FMA: bool>(x: f32) -> f32 {
    if !FMA {
        return exp_neg_f32(x);
    }
    const SHIFT: f32 = 12_582_912.0;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.max(-87.0);
    let t = x.mul_add(std::f32::consts::LOG2_E, SHIFT);
    let k = t - SHIFT;
    let r = (-k).mul_add(LN2_LO, (-k).mul_add(LN2_HI, x));
    let r2 = r * r;
    let p = (1.0 / 720.0f32).mul_add(r2, r.mul_add(1.0 / 120.0, 1.0 / 24.0));
    let p = p.mul_add(r2, r.mul_add(1.0 / 6.0, 0.5));
    let p = p.mul_add(r2, 1.0 + r);
    let scale = f32::from_bits(t.to_bits().wrapping_add(127) << 23);
    p * scale
}

/// The body of [`pair_pass`] (`DISTANCE`: with the margin norms), [`pair_pass_draw`],
/// [`pair_pass_draw_into`] and [`pair_pass_contact`] (`RISK` false: the certificate alone),
/// inlined into each of their target-feature versions (`FMA`: fused multiply-adds);
/// `factors(c, f)` receives chunk c's factors `1 - risk_i(t_j)` of a pair that does not
/// touch.
#[inline(always)]
fn pair_pass_impl<const DISTANCE: bool, const RISK: bool, const FMA: bool>(
    w: &RiskWeights,
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    (step_s, tolerance_m, temporal): (&[f32], f32, &[f32]),
    spatial: &mut [f32],
    lb_sq_m2: &mut [f32],
    mut factors: impl FnMut(usize, &[f32; 8]),
) -> PairPass {
    // Chunks of eight samples (the buffers are padded to whole chunks, see
    // `Context::padded_len`); the tracks' lanes past the last sample repeat it, with no step
    // ahead, so they change neither the first sub-step without a proof nor the smallest bound.
    let nc = n_chunks(ego, other);
    let (ec, oc) = (&ego.soa.chunks[..nc], &other.soa.chunks[..nc]);
    let step = &step_s.as_chunks::<8>().0[..nc];
    let temporal = &temporal.as_chunks::<8>().0[..nc];
    let spatial = spatial.as_chunks_mut::<8>().0;
    let spatial = if RISK { &mut spatial[..nc] } else { spatial };
    let lb_sq = lb_sq_m2.as_chunks_mut::<8>().0;
    let lb_sq = if DISTANCE { &mut lb_sq[..nc] } else { lb_sq };
    // The arrays are relative to each track's origin; the offset between the origins is
    // taken once, in f64.
    let off_x = (other.soa.origin_m[0] - ego.soa.origin_m[0]) as f32;
    let off_y = (other.soa.origin_m[1] - ego.soa.origin_m[1]) as f32;
    let (le, we) = (ego.half_length_m as f32, ego.half_width_m as f32);
    let (lo, wo) = (other.half_length_m as f32, other.half_width_m as f32);
    let (k3, k4) = (w.inv_2s3_sq as f32, w.inv_2s4_sq as f32);
    let w_mdm = w.weight_mdm as f32;
    // f32 positions a few hundred metres from their origin resolve about 3e-5 m.
    let tol = tolerance_m + 1e-3;
    let sign = |x: f32| x.to_bits() & 0x8000_0000;
    let mut first = [u32::MAX; 8];
    let mut min_lb = [f32::INFINITY; 8];
    let mut min_at = [0u32; 8];
    for c in 0..nc {
        let (e, o, h, t) = (&ec[c], &oc[c], &step[c], &temporal[c]);
        let mut unused = [0f32; 8];
        let sp_out = if RISK { &mut spatial[c] } else { &mut unused };
        let mut f = [0f32; 8];
        for l in 0..8 {
            let (ca, sa, cb, sb) = (e.ux[l], e.uy[l], o.ux[l], o.uy[l]);
            let c_ab = madd::<FMA>(ca, cb, sa * sb).abs();
            let s_ab = madd::<FMA>(ca, sb, -(sa * cb)).abs();
            let dx = (o.x_m[l] - e.x_m[l]) + off_x;
            let dy = (o.y_m[l] - e.y_m[l]) + off_y;
            let tx = madd::<FMA>(ca, dx, sa * dy);
            let ty = madd::<FMA>(ca, dy, -(sa * dx));
            let gx = tx.abs() - madd::<FMA>(lo, c_ab, madd::<FMA>(wo, s_ab, le));
            let gy = ty.abs() - madd::<FMA>(lo, s_ab, madd::<FMA>(wo, c_ab, we));
            // The relative velocity along each of the ego's axes, signed so that positive
            // closes the gap on that axis (the other box lies on the side of tx, ty's sign).
            let (vx, vy) = (o.vx_mps[l] - e.vx_mps[l], o.vy_mps[l] - e.vy_mps[l]);
            let px = madd::<FMA>(vx, ca, vy * sa);
            let py = madd::<FMA>(vy, ca, -(vx * sa));
            let close_x = f32::from_bits((-px).to_bits() ^ sign(tx)).max(0.0);
            let close_y = f32::from_bits((-py).to_bits() ^ sign(ty)).max(0.0);
            let slack = e.slack_m[l] + o.slack_m[l] + tol;
            let apart =
                (gx > madd::<FMA>(close_x, h[l], slack)) | (gy > madd::<FMA>(close_y, h[l], slack));
            let touch = if apart { u32::MAX } else { (8 * c + l) as u32 };
            first[l] = first[l].min(touch);
            if !RISK {
                continue;
            }
            let (mx, my) = (gx.max(0.0), gy.max(0.0));
            let my2k = my * my * k4;
            let sp = w_mdm * exp_neg_f32_with::<FMA>(-madd::<FMA>(mx * k3, mx, my2k));
            sp_out[l] = sp;
            if DISTANCE {
                let lb = madd::<FMA>(mx, mx, my * my);
                lb_sq[c][l] = lb;
                // Per lane the first sample with the smallest bound.
                let lower = lb < min_lb[l];
                min_at[l] = if lower { (8 * c + l) as u32 } else { min_at[l] };
                min_lb[l] = if lower { lb } else { min_lb[l] };
            }
            // Clamped so that rounding can never push a factor below 0 (a risk above 1).
            f[l] = (1.0 - (t[l] + sp)).max(0.0);
        }
        if RISK {
            factors(c, &f);
        }
    }
    let first = first.iter().copied().min().unwrap_or(u32::MAX);
    let min_lb_sq_m2 = min_lb.iter().copied().fold(f32::INFINITY, f32::min);
    // The first sample overall: the earliest of the lanes' first samples with that bound.
    let min_lb_at = (0..8)
        .filter(|&l| min_lb[l] == min_lb_sq_m2)
        .map(|l| min_at[l])
        .min()
        .unwrap_or(0) as usize;
    PairPass {
        first_touch: (first != u32::MAX).then_some(first as usize),
        min_lb_sq_m2,
        min_lb_at,
    }
}

/// For a pair that touches: `keep_out[j] = keep_in[j] (1 - risk_i(t_j))` again, with its
/// temporal term and the spatial term stored by [`pair_pass`].
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
pub(crate) fn rescale_pair(
    temporal: &[f32],
    spatial: &[f32],
    keep_in: &[f32],
    keep_out: &mut [f32],
) {
    let n = keep_out.len();
    let (temporal, spatial, keep_in) = (&temporal[..n], &spatial[..n], &keep_in[..n]);
    for j in 0..n {
        keep_out[j] = keep_in[j] * (1.0 - (temporal[j] + spatial[j])).max(0.0);
    }
}

/// One draw's factors `keep[j] = 1 - risk_i(t_j)` of a vehicle drawn once into the sum over
/// its draws and into the product of every scene (`scenes`: whole rows of `keep.len()`, a
/// multiple of eight: the padded length).
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
pub(crate) fn accumulate_draw(keep: &[f32], sum: &mut [f32], scenes: &mut [f32]) {
    let keep = keep.as_chunks::<8>().0;
    let nc = keep.len();
    let sum = &mut sum.as_chunks_mut::<8>().0[..nc];
    for (s, k) in sum.iter_mut().zip(keep) {
        for l in 0..8 {
            s[l] += k[l];
        }
    }
    for row in scenes.as_chunks_mut::<8>().0.chunks_exact_mut(nc) {
        for (r, k) in row.iter_mut().zip(keep) {
            for l in 0..8 {
                r[l] *= k[l];
            }
        }
    }
}

/// The smallest of `xs` (infinite when empty; NaN-free data), eight lanes at a time.
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
pub(crate) fn min_of(xs: &[f32]) -> f32 {
    let (chunks, rest) = xs.as_chunks::<8>();
    let mut acc = [f32::INFINITY; 8];
    for chunk in chunks {
        for l in 0..8 {
            acc[l] = if chunk[l] < acc[l] { chunk[l] } else { acc[l] };
        }
    }
    let lanes = acc.iter().copied().fold(f32::INFINITY, f32::min);
    rest.iter().copied().fold(lanes, f32::min)
}
