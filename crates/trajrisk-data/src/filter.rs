//! First-order Butterworth low-pass, applied forward and backward (zero phase, as scipy's
//! `filtfilt`), and finite-difference derivatives.

/// First-order digital Butterworth low-pass designed by the bilinear transform with
/// pre-warping, so that the gain at the cut-off is exactly -3 dB:
/// `H(z) = b0 (1 + z^-1) / (1 + a1 z^-1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth1 {
    b0: f64,
    a1: f64,
}

impl Butterworth1 {
    /// Designs the filter for `cutoff_hz` at sampling rate `sample_hz` (cut-off below Nyquist).
    pub fn new(cutoff_hz: f64, sample_hz: f64) -> Self {
        debug_assert!(cutoff_hz > 0.0 && cutoff_hz < sample_hz / 2.0);
        let k = (std::f64::consts::PI * cutoff_hz / sample_hz).tan();
        Self {
            b0: k / (1.0 + k),
            a1: (k - 1.0) / (k + 1.0),
        }
    }

    /// Magnitude of the frequency response of one pass at `freq_hz`.
    pub fn gain(&self, freq_hz: f64, sample_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * freq_hz / sample_hz;
        // |b0 (1 + e^-jw)| / |1 + a1 e^-jw|
        let num = self.b0 * ((1.0 + w.cos()).powi(2) + w.sin().powi(2)).sqrt();
        let den = ((1.0 + self.a1 * w.cos()).powi(2) + (self.a1 * w.sin()).powi(2)).sqrt();
        num / den
    }

    /// One causal pass, starting from the steady state of the first sample (as scipy's
    /// `lfilter_zi`), so a constant signal passes unchanged.
    fn pass(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        // Transposed direct form II: y = b0 x + z; z' = b1 x - a1 y (b1 = b0).
        let mut z = (1.0 - self.b0) * first;
        for v in x.iter_mut() {
            let y = self.b0 * *v + z;
            z = self.b0 * *v - self.a1 * y;
            *v = y;
        }
    }

    /// One causal (forward) pass in place, starting from the steady state of the first sample:
    /// each output depends only on the inputs up to it.
    pub fn forward(&self, x: &mut [f64]) {
        self.pass(x);
    }

    /// Zero-phase filtering in place: odd extension at both ends (length 6, as scipy's
    /// default for a first-order filter, shortened for very short signals), a forward pass,
    /// then a backward pass.
    pub fn filtfilt(&self, x: &mut Vec<f64>) {
        let n = x.len();
        if n < 2 {
            return;
        }
        let pad = 6.min(n - 1);
        let (first, last) = (x[0], x[n - 1]);
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((1..=pad).rev().map(|i| 2.0 * first - x[i]));
        ext.extend_from_slice(x);
        ext.extend((1..=pad).map(|i| 2.0 * last - x[n - 1 - i]));
        self.pass(&mut ext);
        ext.reverse();
        self.pass(&mut ext);
        ext.reverse();
        x.clear();
        x.extend_from_slice(&ext[pad..pad + n]);
    }
}

/// Derivative of uniformly sampled `x` with step `step_s`: central differences inside,
/// one-sided at the ends (as numpy's `gradient`).
pub fn derivative(x: &[f64], step_s: f64) -> Vec<f64> {
    let n = x.len();
    match n {
        0 => Vec::new(),
        1 => vec![0.0],
        _ => (0..n)
            .map(|i| {
                if i == 0 {
                    (x[1] - x[0]) / step_s
                } else if i == n - 1 {
                    (x[n - 1] - x[n - 2]) / step_s
                } else {
                    (x[i + 1] - x[i - 1]) / (2.0 * step_s)
                }
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_is_unity_at_dc_and_minus_3db_at_cutoff() {
        let f = Butterworth1::new(1.0, 10.0);
        assert!((f.gain(0.0, 10.0) - 1.0).abs() < 1e-12);
        let db = 20.0 * f.gain(1.0, 10.0).log10();
        assert!((db + 3.0103).abs() < 1e-3, "{db} dB");
        assert!(f.gain(4.0, 10.0) < 0.2);
    }

    fn sine(freq_hz: f64, sample_hz: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| (2.0 * std::f64::consts::PI * freq_hz * i as f64 / sample_hz).sin())
            .collect()
    }

    fn rms(x: &[f64]) -> f64 {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn filtfilt_squares_the_gain_and_keeps_phase() {
        let f = Butterworth1::new(1.0, 10.0);
        let x = sine(1.0, 10.0, 2000);
        let mut y = x.clone();
        f.filtfilt(&mut y);
        // Away from the ends the amplitude is the squared one-pass gain: -6 dB at cut-off.
        let mid = 200..1800;
        let ratio = rms(&y[mid.clone()]) / rms(&x[mid.clone()]);
        assert!((ratio - 0.5).abs() < 0.01, "{ratio}");
        // Zero phase: the filtered sine is in phase with the input.
        let corr: f64 = mid.clone().map(|i| x[i] * y[i]).sum::<f64>()
            / (rms(&x[mid.clone()]) * rms(&y[mid.clone()]) * mid.len() as f64);
        assert!(corr > 0.999, "{corr}");
    }

    #[test]
    fn filtfilt_keeps_constants_and_ramps() {
        let f = Butterworth1::new(1.0, 10.0);
        let mut c = vec![3.5; 50];
        f.filtfilt(&mut c);
        assert!(c.iter().all(|v| (v - 3.5).abs() < 1e-12));
        let mut ramp: Vec<f64> = (0..80).map(|i| 2.0 * i as f64).collect();
        f.filtfilt(&mut ramp);
        // A zero-phase filter keeps a ramp: the forward lag cancels the backward one once the
        // start-up transients (pole 0.51) have decayed; at the ends they stay well below a step.
        for (i, v) in ramp.iter().enumerate() {
            let tol = if (30..50).contains(&i) { 1e-6 } else { 0.25 };
            assert!((v - 2.0 * i as f64).abs() < tol, "{i}: {v}");
        }
    }

    #[test]
    fn filtfilt_handles_tiny_signals() {
        let f = Butterworth1::new(1.0, 10.0);
        let mut one = vec![1.0];
        f.filtfilt(&mut one);
        assert_eq!(one, vec![1.0]);
        let mut two = vec![1.0, 2.0];
        f.filtfilt(&mut two);
        assert!(two.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn derivative_of_quadratic() {
        let x: Vec<f64> = (0..10).map(|i| (i as f64 * 0.1).powi(2)).collect();
        let v = derivative(&x, 0.1);
        for (i, vi) in v.iter().enumerate().take(9).skip(1) {
            assert!((vi - 2.0 * i as f64 * 0.1).abs() < 1e-9);
        }
    }
}
