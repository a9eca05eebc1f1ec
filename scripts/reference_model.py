#!/usr/bin/env python3
"""PyTorch reference of the CSP-GAN-LSTM in crates/trajrisk-model (same architecture, same
parameter names), used to generate the golden test file and to time PyTorch side by side.

Never needed by the README commands, the tests or CI: the golden file it writes is committed.

    python scripts/reference_model.py golden testdata/golden/csp_gan_lstm_small.safetensors
    python scripts/reference_model.py golden --manoeuvres lateral_longitudinal \
        testdata/golden/csp_gan_lstm_modes_small.safetensors
    python scripts/reference_model.py bench --threads 2      # PyTorch eager timings
    python scripts/reference_model.py bench --threads 2 --manoeuvres lateral_longitudinal

Needs torch, numpy and safetensors (pip install torch numpy safetensors).
Conventions mirrored from the Rust crate (see its module docs):
- inputs in the sample cache's layout: ov_hist [B,T,6], sv_hist [B,11,T,12], sv_mask [B,11],
  sv_hist_valid [B,11,T]; features selected by the feature set, standardised with the run's
  normalisation, absent SV steps exactly zero;
- social grid rows (lff, eff, rff), (lf, ef, rf), (la, OV, ra), (lb, eb, rb), empty cells zero;
  MaxPool2d((2, 1), padding=(1, 0)) as CS-LSTM;
- attention score: scaled dot product <W h_i, W h_ov> / sqrt(A), softmax over present SVs,
  output LeakyReLU(sum alpha_i W h_i), zero when no SV is present;
- head: mu = base + scale * raw, log sigma = log scale + clamp(raw, -8, 8),
  rho = tanh(clamp(raw, -3.8, 3.8)); base zero (target "position") or the constant-velocity
  extrapolation (target "cv_residual"); scale per step and axis from the normalisation;
- manoeuvres "lateral_longitudinal" (CS-LSTM(M)): op_lat (3: keep, left, right) and op_lon
  (2: normal, braking) on the context, class probabilities their softmax; the decoder's input
  at every step is [ctx, onehot(lat), onehot(lon)]; mode m = lon * 3 + lat with probability
  p_lat[lat] * p_lon[lon]; training conditions the decoder on the true labels and adds the
  cross-entropy of both classifiers to the path loss. Config key absent means "none".
"""
import argparse
import json
import math
import time

import numpy as np
import torch
from torch import nn
import torch.nn.functional as F

SLOTS = 11
GRID = [[4, 1, 8], [3, 0, 7], [5, None, 9], [6, 2, 10]]
OV_COLS = {"pos": [0, 1], "pos_rel": [0, 1], "pos_vel": [0, 1, 2, 3], "pos_vel_rel": [0, 1, 2, 3],
           "pos_vel_acc": list(range(6)), "pos_vel_acc_rel": list(range(6))}
SV_COLS = {"pos": [0, 1], "pos_rel": [0, 1, 6, 7], "pos_vel": [0, 1, 2, 3],
           "pos_vel_rel": [0, 1, 2, 3, 6, 7, 8, 9], "pos_vel_acc": list(range(6)),
           "pos_vel_acc_rel": list(range(12))}
DEFAULT = dict(channels="1+2+3", features="pos_vel_acc_rel", embedding_size=32, encoder_size=64,
               decoder_size=128, dyn_embedding_size=32, conv1_depth=64, conv2_depth=16,
               attention_size=32, history_steps=16, future_steps=25, step_s=0.2, target="position")
MANOEUVRES = ("none", "lateral_longitudinal")
N_LAT, N_LON = 3, 2  # lateral: keep, left, right; longitudinal: normal, braking
N_MODES = N_LAT * N_LON  # mode m = lon * N_LAT + lat


def leaky(x):
    return F.leaky_relu(x, 0.1)


class CspGanLstm(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg
        e, h = cfg["embedding_size"], cfg["encoder_size"]
        ch = cfg["channels"]
        self.social = ch in ("1+2", "1+2+3")
        self.attention = ch in ("1+3", "1+2+3")
        self.ov_cols = OV_COLS[cfg["features"]]
        self.sv_cols = SV_COLS[cfg["features"]]
        self.ov_emb = nn.Linear(len(self.ov_cols), e)
        self.ov_enc = nn.LSTM(e, h)
        if self.social or self.attention:
            self.sv_emb = nn.Linear(len(self.sv_cols), e)
            self.sv_enc = nn.LSTM(e, h)
        self.dyn_emb = nn.Linear(h, cfg["dyn_embedding_size"])
        ctx = cfg["dyn_embedding_size"]
        if self.social:
            self.soc_conv1 = nn.Conv2d(h, cfg["conv1_depth"], (2, 2))
            self.soc_conv2 = nn.Conv2d(cfg["conv1_depth"], cfg["conv2_depth"], (1, 2))
            self.pool = nn.MaxPool2d((2, 1), padding=(1, 0))
            ctx += 2 * cfg["conv2_depth"]
        if self.attention:
            self.gat_proj = nn.Linear(h, cfg["attention_size"])
            ctx += cfg["attention_size"]
        self.manoeuvres = cfg.get("manoeuvres", "none")
        assert self.manoeuvres in MANOEUVRES, self.manoeuvres
        self.modes = self.manoeuvres == "lateral_longitudinal"
        extra = N_LAT + N_LON if self.modes else 0
        self.dec = nn.LSTM(ctx + extra, cfg["decoder_size"])
        self.op = nn.Linear(cfg["decoder_size"], 5)
        # Registered after op: every layer before dec draws the unimodal network's initial values.
        if self.modes:
            self.op_lat = nn.Linear(ctx, N_LAT)
            self.op_lon = nn.Linear(ctx, N_LON)

    def forward(self, ov_hist, sv_hist, sv_mask, sv_valid, norm, manoeuvre=None):
        """Manoeuvres "none": the head outputs in metres, [F, B, 5]: mu_x, mu_y, ln sigma_x,
        ln sigma_y, rho. "lateral_longitudinal": (out, lat_logp [B, 3], lon_logp [B, 2]), out
        conditioned on `manoeuvre` ([B, 2] long: lat, lon) when given ([F, B, 5]), else every
        mode's ([M, F, B, 5], m = lon * 3 + lat)."""
        ctx = self.context(ov_hist, sv_hist, sv_mask, sv_valid, norm)
        if not self.modes:
            return self.decode(ctx, ov_hist, norm)
        lat_logp = torch.log_softmax(self.op_lat(ctx), 1)
        lon_logp = torch.log_softmax(self.op_lon(ctx), 1)
        b = ctx.shape[0]
        if manoeuvre is not None:
            onehot = torch.cat([F.one_hot(manoeuvre[:, 0], N_LAT), F.one_hot(manoeuvre[:, 1], N_LON)], 1)
            return self.decode(ctx, ov_hist, norm, onehot.to(ctx.dtype)), lat_logp, lon_logp
        # All modes in one decoder batch (mode-major), the same as one decoder run per mode.
        eye_lat, eye_lon = torch.eye(N_LAT, dtype=ctx.dtype), torch.eye(N_LON, dtype=ctx.dtype)
        onehot = torch.stack([torch.cat([eye_lat[m % N_LAT], eye_lon[m // N_LAT]]) for m in range(N_MODES)])
        onehot = onehot[:, None].expand(N_MODES, b, N_LAT + N_LON).reshape(N_MODES * b, -1)
        rep = lambda x: x[None].expand(N_MODES, *x.shape).reshape(N_MODES * b, *x.shape[1:])
        out = self.decode(rep(ctx), rep(ov_hist), norm, onehot)
        return out.view(out.shape[0], N_MODES, b, 5).transpose(0, 1), lat_logp, lon_logp

    def context(self, ov_hist, sv_hist, sv_mask, sv_valid, norm):
        """The context vector [B, C]: dynamics embedding, social pooling, attention."""
        cfg = self.cfg
        b, t = ov_hist.shape[0], ov_hist.shape[1]
        h = cfg["encoder_size"]
        oc, sc = self.ov_cols, self.sv_cols
        x_ov = (ov_hist[..., oc] - norm["ov_mean"][oc]) / norm["ov_std"][oc]
        _, (h_ov, _) = self.ov_enc(leaky(self.ov_emb(x_ov.transpose(0, 1))))
        h_ov = h_ov[0]
        parts = [leaky(self.dyn_emb(h_ov))]
        if self.social or self.attention:
            x_sv = (sv_hist[..., sc] - norm["sv_mean"][sc]) / norm["sv_std"][sc] * sv_valid[..., None]
            x_sv = x_sv.permute(2, 0, 1, 3).reshape(t, b * SLOTS, len(sc))
            _, (h_sv, _) = self.sv_enc(leaky(self.sv_emb(x_sv)))
            h_sv = h_sv[0].view(b, SLOTS, h)
        if self.social:
            cells = []
            for row in GRID:
                for slot in row:
                    cells.append(h_ov if slot is None else h_sv[:, slot] * sv_mask[:, slot, None])
            grid = torch.stack(cells, 1).view(b, 4, 3, h).permute(0, 3, 1, 2)
            c2 = self.pool(leaky(self.soc_conv2(leaky(self.soc_conv1(grid)))))
            parts.append(c2.flatten(1))
        if self.attention:
            p_ov = self.gat_proj(h_ov)
            p_sv = self.gat_proj(h_sv)
            score = (p_sv * p_ov[:, None]).sum(-1) / math.sqrt(cfg["attention_size"])
            score = score.masked_fill(sv_mask <= 0.5, float("-inf"))
            alpha = torch.nan_to_num(torch.softmax(score, 1), nan=0.0)
            parts.append(leaky((alpha[..., None] * p_sv).sum(1)))
        return torch.cat(parts, 1)

    def decode(self, ctx, ov_hist, norm, onehot=None):
        """Decoder and head: [F, B, 5] in metres, the context (and the one-hots) at every step."""
        cfg = self.cfg
        b = ctx.shape[0]
        if onehot is not None:
            ctx = torch.cat([ctx, onehot], 1)
        fsteps = cfg["future_steps"]
        h_dec, _ = self.dec(ctx[None].expand(fsteps, b, ctx.shape[1]).contiguous())
        raw = self.op(h_dec)
        scale = norm["target_scale_m"][:, None, :]  # [F, 1, 2]
        if cfg["target"] == "cv_residual":
            x0, v0 = ov_hist[:, -1, 0:2], ov_hist[:, -1, 2:4]
            tau = torch.arange(1, fsteps + 1, dtype=ov_hist.dtype)[:, None, None] * cfg["step_s"]
            base = x0[None] + v0[None] * tau
        else:
            base = torch.zeros(fsteps, b, 2, dtype=ov_hist.dtype)
        mu = base + scale * raw[..., 0:2]
        log_sigma = torch.log(scale) + raw[..., 2:4].clamp(-8.0, 8.0)
        rho = torch.tanh(raw[..., 4:5].clamp(-3.8, 3.8))
        return torch.cat([mu, log_sigma, rho], -1)


def rmse_loss(out, fut):
    """Eq. (3) per sample, averaged: sqrt(mean_k |mu - y|^2 + 1e-4)."""
    d = out[..., 0:2] - fut.transpose(0, 1)
    return torch.sqrt((d ** 2).sum(-1).mean(0) + 1e-4).mean()


def nll_loss(out, fut):
    """Eq. (4): bivariate Gaussian NLL summed over steps, averaged over samples (ln 2 pi included)."""
    y = fut.transpose(0, 1)
    zx = (y[..., 0] - out[..., 0]) * torch.exp(-out[..., 2])
    zy = (y[..., 1] - out[..., 1]) * torch.exp(-out[..., 3])
    rho = out[..., 4]
    q = 1 - rho ** 2
    z = zx ** 2 + zy ** 2 - 2 * rho * zx * zy
    nll = math.log(2 * math.pi) + out[..., 2] + out[..., 3] + 0.5 * torch.log(q) + z / (2 * q)
    return nll.sum(0).mean()


def manoeuvre_ce(lat_logp, lon_logp, manoeuvre):
    """Cross-entropy of both classifiers, each averaged over the batch: (ce_lat, ce_lon)."""
    ce_lat = -lat_logp.gather(1, manoeuvre[:, 0:1]).mean()
    ce_lon = -lon_logp.gather(1, manoeuvre[:, 1:2]).mean()
    return ce_lat, ce_lon


def synthetic_labels(b):
    """Manoeuvre labels [B, 2] uint8 (lat, lon) for synthetic samples: the modes 0, 4, 2, 3, 1, 5
    in turn (m = lon * 3 + lat), so six samples hold every class pair once."""
    m = np.array([0, 4, 2, 3, 1, 5] * (b // 6 + 1))[:b]
    return np.stack([m % N_LAT, m // N_LAT], 1).astype(np.uint8)


def synthetic(b, t, f, seed):
    """Highway-like samples in the cache layout (numpy, float32)."""
    rng = np.random.default_rng(seed)
    dt = 0.2
    ov = np.zeros((b, t, 6), np.float32)
    sv = np.zeros((b, SLOTS, t, 12), np.float32)
    mask = np.zeros((b, SLOTS), np.float32)
    valid = np.zeros((b, SLOTS, t), np.float32)
    fut = np.zeros((b, f, 2), np.float32)
    dxs = [25, 50, -25, 25, 50, 0, -25, 25, 50, 0, -25]
    dys = [0, 0, 0, 3.75, 3.75, 3.75, 3.75, -3.75, -3.75, -3.75, -3.75]
    for i in range(b):
        v, a, vy = rng.uniform(20, 35), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)
        st = lambda tau: [v * tau + 0.5 * a * tau * tau, vy * tau, v + a * tau, vy, a, 0.0]
        for k in range(t):
            ov[i, k] = st((k - (t - 1)) * dt)
        for k in range(f):
            fut[i, k] = st((k + 1) * dt)[:2]
        for s in range(SLOTS):
            if i == b - 1 or rng.uniform() < 0.25:  # the last sample has no SVs at all
                continue
            mask[i, s] = 1
            sv_v = v + rng.uniform(-3, 3)
            x0, y0 = dxs[s] + rng.uniform(-8, 8), dys[s] + rng.uniform(-0.5, 0.5)
            first = int(rng.integers(0, t)) if rng.uniform() < 0.2 else 0
            for k in range(first, t):
                tau = (k - (t - 1)) * dt
                a6 = np.array([x0 + sv_v * tau, y0, sv_v, 0, 0, 0], np.float32)
                sv[i, s, k, :6] = a6
                sv[i, s, k, 6:] = a6 - ov[i, k]
                valid[i, s, k] = 1
    return ov, sv, mask, valid, fut


def fit_norm(ov, sv, valid, fut, cfg):
    flat_sv = sv[valid > 0.5]
    base = np.zeros_like(fut)
    if cfg["target"] == "cv_residual":
        tau = np.arange(1, fut.shape[1] + 1)[None, :, None] * cfg["step_s"]
        base = ov[:, -1, None, 0:2] + ov[:, -1, None, 2:4] * tau
    return {
        "ov_mean": ov.reshape(-1, 6).mean(0), "ov_std": np.maximum(ov.reshape(-1, 6).std(0), 1e-2),
        "sv_mean": flat_sv.mean(0), "sv_std": np.maximum(flat_sv.std(0), 1e-2),
        "target_scale_m": np.maximum(np.sqrt(((fut - base) ** 2).mean(0)), 1e-2),
    }


def golden(path, manoeuvres="none"):
    from safetensors.numpy import save_file
    cfg = dict(DEFAULT, embedding_size=8, encoder_size=16, decoder_size=24, dyn_embedding_size=8,
               conv1_depth=12, conv2_depth=4, attention_size=8, target="cv_residual")
    if manoeuvres != "none":  # "none" leaves the key out: the unimodal file's config has none
        cfg["manoeuvres"] = manoeuvres
    torch.manual_seed(0)
    model = CspGanLstm(cfg).double()  # float64 reference: the comparison measures Rust's error only
    b = 6
    ov, sv, mask, valid, fut = synthetic(b, cfg["history_steps"], cfg["future_steps"], seed=1)
    norm = {k: v.astype(np.float32) for k, v in fit_norm(ov, sv, valid, fut, cfg).items()}
    t = lambda a: torch.from_numpy(np.asarray(a, np.float64))
    with torch.no_grad():
        # Round the weights to float32 so that both sides start from the same values.
        for p in model.parameters():
            p.copy_(p.float().double())
        inputs = (t(ov), t(sv), t(mask), t(valid), {k: t(v) for k, v in norm.items()})
        extra = {}
        if model.modes:
            labels = synthetic_labels(b)
            lab = torch.from_numpy(labels.astype(np.int64))
            out, lat_logp, lon_logp = model(*inputs, manoeuvre=lab)  # teacher: the true labels
            out_modes, lat_logp2, lon_logp2 = model(*inputs)
            assert torch.equal(lat_logp, lat_logp2) and torch.equal(lon_logp, lon_logp2)
            ce_lat, ce_lon = manoeuvre_ce(lat_logp, lon_logp, lab)
            # Contiguous copies: safetensors writes a strided array's buffer, not its values.
            extra = {"manoeuvre": labels, "out_modes": np.ascontiguousarray(out_modes.numpy()),
                     "lat_prob": lat_logp.exp().numpy(), "lon_prob": lon_logp.exp().numpy()}
        else:
            out = model(*inputs)
        losses = {"rmse": rmse_loss(out, t(fut)).item(), "nll": nll_loss(out, t(fut)).item()}
        if model.modes:
            ce = ce_lat.item() + ce_lon.item()
            losses.update({"ce_lat": ce_lat.item(), "ce_lon": ce_lon.item(),
                           "total_rmse": losses["rmse"] + ce, "total_nll": losses["nll"] + ce})
    tensors = {f"param.{k}": v.float().numpy() for k, v in model.state_dict().items()}
    tensors.update({"ov_hist": ov, "sv_hist": sv, "sv_mask": mask, "sv_hist_valid": valid, "fut": fut})
    tensors.update({f"norm.{k}": v for k, v in norm.items()})
    tensors["out"] = out.numpy()  # float64, [F, B, 5]; with manoeuvres the teacher output
    tensors.update(extra)
    meta = {"config": json.dumps(cfg), "losses": json.dumps(losses), "generator": "scripts/reference_model.py golden",
            "torch": torch.__version__}
    save_file(tensors, path, metadata=meta)
    print(f"wrote {path}: {b} samples, losses {losses}")


def bench(threads, steps, manoeuvres="none"):
    torch.set_num_threads(threads)
    cfg = dict(DEFAULT, manoeuvres=manoeuvres)
    model = CspGanLstm(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    ov, sv, mask, valid, fut = synthetic(256, 16, 25, seed=7)
    norm = {k: torch.from_numpy(v.astype(np.float32)) for k, v in fit_norm(ov, sv, valid, fut, cfg).items()}
    a = [torch.from_numpy(x) for x in (ov, sv, mask, valid, fut)]
    lab = torch.from_numpy(synthetic_labels(256).astype(np.int64))

    def median(fn, n):
        for _ in range(3):
            fn()
        ts = []
        for _ in range(n):
            s = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - s)
        return sorted(ts)[len(ts) // 2]

    def step():
        opt.zero_grad()
        if model.modes:  # teacher: decoder on the true labels, path NLL plus both cross-entropies
            out, lat_logp, lon_logp = model(*a[:4], norm, manoeuvre=lab)
            ce_lat, ce_lon = manoeuvre_ce(lat_logp, lon_logp, lab)
            loss = nll_loss(out, a[4]) + ce_lat + ce_lon
        else:
            loss = nll_loss(model(*a[:4], norm), a[4])
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()

    def infer(n):  # with manoeuvres: all six modes and both classifiers
        with torch.no_grad():
            model(a[0][:n], a[1][:n], a[2][:n], a[3][:n], norm)

    res = {"train_samples_per_s": 256 / median(step, steps),
           "infer_scene12_ms": 1e3 * median(lambda: infer(12), steps * 2),
           "infer_batch256_ms": 1e3 * median(lambda: infer(256), steps * 2), "threads": threads,
           "manoeuvres": manoeuvres, "torch": torch.__version__}
    print(json.dumps(res))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("golden")
    g.add_argument("path")
    g.add_argument("--manoeuvres", choices=MANOEUVRES, default="none")
    bp = sub.add_parser("bench")
    bp.add_argument("--threads", type=int, default=2)
    bp.add_argument("--steps", type=int, default=15)
    bp.add_argument("--manoeuvres", choices=MANOEUVRES, default="none")
    args = ap.parse_args()
    if args.cmd == "golden":
        golden(args.path, args.manoeuvres)
    else:
        bench(args.threads, args.steps, args.manoeuvres)
