//! The backward pass of the network: the loss of the last forward pass and its gradient with
//! respect to every parameter, layer by layer in reverse (each layer's own backward is in its
//! module, with its gradient check).

use super::*;

impl CspGanLstm {
    /// The loss of the last forward pass against its ground truth, divided by `norm_rows`
    /// (the full batch size when the batch is split in shards), with its gradient accumulated
    /// into `grads`. Consumes the forward state: call once per [`Self::forward`].
    pub fn backward(
        &self,
        params: &[f32],
        grads: &mut [f32],
        loss_kind: LossKind,
        norm_rows: usize,
        ws: &mut Workspace,
    ) -> f64 {
        let c = &self.config;
        let b = ws.rows;
        let (t, f, h, s, e) = (
            c.history_len,
            c.future_len,
            c.encoder_size,
            SV_SLOTS,
            c.embedding_size,
        );
        let value = self.loss(loss_kind, norm_rows, ws);
        let map = OutputMap {
            base_m: Some(&ws.base[..b * f * 2]),
            scale_m: &ws.scale,
            min_sigma_m: self.config.min_sigma_m as f32,
        };
        let dec_h = &ws.dec_lstm.hidden[..f * b * c.decoder_size];
        self.head.backward(
            params,
            grads,
            dec_h,
            f,
            b,
            map,
            &ws.raw,
            &ws.out,
            &ws.dout,
            &mut ws.draw,
            &mut ws.dh_dec,
        );
        let ctx = self.ctx_size;
        let width = self.dec.input_size;
        let dec_input = if self.manoeuvre.is_some() {
            &ws.dec_in[..b * width]
        } else {
            &ws.ctx[..b * ctx]
        };
        self.dec.backward(
            params,
            grads,
            LstmInput::Repeated(dec_input),
            b,
            HiddenGrad::All(&ws.dh_dec[..f * b * c.decoder_size]),
            &mut ws.dec_lstm,
            true,
        );
        // The decoder's input gradient on the context (the manoeuvre code's is not needed),
        // plus the classifiers' with the manoeuvre head.
        for r in 0..b {
            ws.dctx[r * ctx..(r + 1) * ctx]
                .copy_from_slice(&ws.dec_lstm.dx[r * width..r * width + ctx]);
        }
        if let Some(mh) = &self.manoeuvre {
            let (nl, ng) = (LATERAL.len(), LONGITUDINAL.len());
            for (layer, d) in [(&mh.lat, &ws.dlat[..b * nl]), (&mh.lon, &ws.dlon[..b * ng])] {
                layer.backward(
                    params,
                    grads,
                    &ws.ctx[..b * ctx],
                    d,
                    b,
                    Some(&mut ws.dctx_head),
                );
                add(&mut ws.dctx[..b * ctx], &ws.dctx_head[..b * ctx]);
            }
        }
        ws.dh_ov[..b * h].fill(0.0);
        if self.sv.is_some() {
            ws.dh_sv[..b * s * h].fill(0.0);
        }
        let h_ov = ws.ov_lstm.last_hidden(b, h);
        // Channel 1.
        let d1 = c.dyn_embedding_size;
        for r in 0..b {
            ws.dctx_part[r * d1..(r + 1) * d1].copy_from_slice(&ws.dctx[r * ctx..r * ctx + d1]);
        }
        leaky_relu_backward_inplace(&ws.c1[..b * d1], &mut ws.dctx_part[..b * d1]);
        self.dyn_emb.backward(
            params,
            grads,
            h_ov,
            &ws.dctx_part[..b * d1],
            b,
            Some(&mut ws.dh_ov_part),
        );
        add(&mut ws.dh_ov[..b * h], &ws.dh_ov_part[..b * h]);
        let mut offset = d1;
        // Channel 2.
        if let Some(so) = &self.social {
            let (ph, pw) = so.pool.output_hw();
            let (cells, ch) = (ph * pw, so.pool.channels);
            let dpooled = &mut ws.dctx_part[..b * cells * ch];
            for r in 0..b {
                for cell in 0..cells {
                    for k in 0..ch {
                        dpooled[(r * cells + cell) * ch + k] =
                            ws.dctx[r * ctx + offset + k * cells + cell];
                    }
                }
            }
            offset += cells * ch;
            let n1 = b * so.conv1.output_hw().0 * so.conv1.output_hw().1 * so.conv1.out_channels;
            let n2 = b * so.conv2.output_hw().0 * so.conv2.output_hw().1 * so.conv2.out_channels;
            so.pool.backward(dpooled, &ws.argmax, b, &mut ws.dconv2);
            leaky_relu_backward_inplace(&ws.conv2[..n2], &mut ws.dconv2[..n2]);
            so.conv2.backward(
                params,
                grads,
                &ws.cols2,
                &ws.dconv2,
                b,
                &mut ws.dcols,
                Some(&mut ws.dconv1),
            );
            leaky_relu_backward_inplace(&ws.conv1[..n1], &mut ws.dconv1[..n1]);
            so.conv1.backward(
                params,
                grads,
                &ws.cols1,
                &ws.dconv1,
                b,
                &mut ws.dcols,
                Some(&mut ws.dgrid),
            );
            for r in 0..b {
                for (gy, cols) in GRID.iter().enumerate() {
                    for (gx, cell) in cols.iter().enumerate() {
                        let src = &ws.dgrid[((r * 4 + gy) * 3 + gx) * h..][..h];
                        match *cell {
                            None => add(&mut ws.dh_ov[r * h..(r + 1) * h], src),
                            Some(slot) if ws.mask[r * s + slot] > 0.5 => add(
                                &mut ws.dh_sv[(r * s + slot) * h..(r * s + slot + 1) * h],
                                src,
                            ),
                            Some(_) => {}
                        }
                    }
                }
            }
        }
        // Channel 3.
        if let (Some(gat), Some(att)) = (&self.gat, ws.att.as_mut()) {
            let a = c.attention_size;
            for r in 0..b {
                ws.dctx_part[r * a..(r + 1) * a]
                    .copy_from_slice(&ws.dctx[r * ctx + offset..r * ctx + offset + a]);
            }
            gat.backward(
                params,
                grads,
                h_ov,
                &ws.h_sv[..b * s * h],
                &ws.dctx_part[..b * a],
                b,
                att,
            );
            add(&mut ws.dh_ov[..b * h], &att.dh_ov[..b * h]);
            add(&mut ws.dh_sv[..b * s * h], &att.dh_sv[..b * s * h]);
        }
        // Encoders.
        if let (Some((emb, enc)), Some(sv_ws)) = (&self.sv, ws.sv_lstm.as_mut()) {
            let e_sv = &ws.e_sv[..t * b * s * e];
            enc.backward(
                params,
                grads,
                LstmInput::Sequence(e_sv),
                b * s,
                HiddenGrad::Last(&ws.dh_sv[..b * s * h]),
                sv_ws,
                true,
            );
            leaky_relu_backward_inplace(e_sv, &mut sv_ws.dx[..t * b * s * e]);
            emb.backward(
                params,
                grads,
                &ws.x_sv,
                &sv_ws.dx[..t * b * s * e],
                t * b * s,
                None,
            );
        }
        let e_ov = &ws.e_ov[..t * b * e];
        self.ov_enc.backward(
            params,
            grads,
            LstmInput::Sequence(e_ov),
            b,
            HiddenGrad::Last(&ws.dh_ov[..b * h]),
            &mut ws.ov_lstm,
            true,
        );
        leaky_relu_backward_inplace(e_ov, &mut ws.ov_lstm.dx[..t * b * e]);
        self.ov_emb.backward(
            params,
            grads,
            &ws.x_ov,
            &ws.ov_lstm.dx[..t * b * e],
            t * b,
            None,
        );
        value
    }
}

fn add(acc: &mut [f32], x: &[f32]) {
    for (a, b) in acc.iter_mut().zip(x) {
        *a += b;
    }
}
