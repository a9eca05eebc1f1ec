//! What a forward pass predicted: each sample's modes, their probabilities and laws.

use super::*;

impl CspGanLstm {
    /// The predictions of the last forward pass, one per sample, in the OV frame at t0: the
    /// most probable mode's when the pass decoded several.
    pub fn predictions(&self, ws: &Workspace) -> Vec<Prediction> {
        (0..ws.rows)
            .map(|r| self.mode_prediction(ws, r, self.most_probable_mode(ws, r)))
            .collect()
    }

    /// Mode `mode`'s prediction of sample `row` of the last forward pass.
    pub fn mode_prediction(&self, ws: &Workspace, row: usize, mode: usize) -> Prediction {
        Prediction::gaussian(
            self.config.step_s,
            (0..self.config.future_len)
                .map(|k| self.mode_gaussian(ws, row, mode, k))
                .collect(),
        )
    }

    /// Modes of the last forward pass (1 for a training pass or without the head); unless the
    /// workspace decodes only the probable ones, each of them decoded (see [`Self::is_decoded`]).
    pub fn decoded_modes(ws: &Workspace) -> usize {
        ws.modes
    }

    /// The probability of mode `mode` for sample `row` of the last forward pass (1 for the
    /// one mode of a network without the head, or of a training pass).
    pub fn mode_probability(&self, ws: &Workspace, row: usize, mode: usize) -> f64 {
        if ws.modes == 1 {
            return 1.0;
        }
        let nl = LATERAL.len();
        let (lat, lon) = (mode % nl, mode / nl);
        f64::from(ws.lat_p[row * nl + lat]) * f64::from(ws.lon_p[row * LONGITUDINAL.len() + lon])
    }

    /// The lateral and longitudinal class probabilities of sample `row` of the last pass
    /// (with the manoeuvre head; empty without it).
    pub fn class_probabilities<'w>(&self, ws: &'w Workspace, row: usize) -> (&'w [f32], &'w [f32]) {
        if self.manoeuvre.is_none() {
            return (&[], &[]);
        }
        let (nl, ng) = (LATERAL.len(), LONGITUDINAL.len());
        (
            &ws.lat_p[row * nl..(row + 1) * nl],
            &ws.lon_p[row * ng..(row + 1) * ng],
        )
    }

    /// The most probable decoded mode of sample `row` (the first on ties).
    pub fn most_probable_mode(&self, ws: &Workspace, row: usize) -> usize {
        (0..ws.modes).fold(0, |best, m| {
            if self.mode_probability(ws, row, m) > self.mode_probability(ws, row, best) {
                m
            } else {
                best
            }
        })
    }

    /// The Gaussian of sample `row` at future step `step` of the last forward pass (the most
    /// probable mode's when it decoded several).
    pub fn gaussian(&self, ws: &Workspace, row: usize, step: usize) -> Gaussian2 {
        self.mode_gaussian(ws, row, self.most_probable_mode(ws, row), step)
    }

    /// Mode `mode`'s Gaussian of sample `row` at future step `step`.
    ///
    /// Panics when the pass did not decode that mode (see [`Workspace::decode_modes_above`]
    /// and [`Self::is_decoded`]).
    pub fn mode_gaussian(&self, ws: &Workspace, row: usize, mode: usize, step: usize) -> Gaussian2 {
        let Some(j) = ws.decoded_row(mode, row) else {
            panic!("mode {mode} of sample {row} was not decoded by the last pass");
        };
        gaussian_at(&ws.out, step * ws.decoded_rows + j)
    }

    /// Whether the last pass decoded mode `mode` of sample `row` (every mode unless the
    /// workspace decodes only the probable ones, [`Workspace::decode_modes_above`]).
    pub fn is_decoded(ws: &Workspace, row: usize, mode: usize) -> bool {
        ws.decoded_row(mode, row).is_some()
    }
}
