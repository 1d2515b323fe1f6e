#!/usr/bin/env python3
"""Post-training int8 quantisation of the shipped network, measured (issue 25, item 1's "int8"
lever; docs/net.md "Tried and not kept").

The network is the one bench/pytorch_side_by_side.py writes in torch.nn (the same architecture and
weights as the geosem model file, without the uncertainty head). PyTorch 1.13's FX graph mode
quantisation (static, the `onednn` engine: Debian's torch has no FBGEMM; `qnnpack` was 5-8x
slower than float here) is calibrated on 12 training frames and compared with the float network
on held-out frames (0288, 0301, 0302, 0303): the composed log inverse depth (raw lambda +
correction where stereo is valid, filled lambda + hole value elsewhere, at the working size),
depth abs rel and RMS against GT depth there, and argmax agreement and mIoU (classes 1-8) against
GT labels. The network's inputs are built here as geosem builds them (SGBM from geosem.stereo,
lambda area-averaged, validity mask, rows filled with the farther neighbour), close to but not bit
for bit geosem's (its fill also fills whole rows); both networks get the same tensors. Variants
keep some layers in float. Timing: medians of alternating runs, traced and frozen, 2 threads,
beside the float network on channels-last (frozen), in the same process.

    PYTHONPATH=build/python python3 bench/int8_probe.py [--reps 20] [--out int8_probe.json]
"""
import argparse
import copy
import glob
import json
import pathlib
import platform
import statistics
import time

import numpy as np
import torch
import torch.nn.functional as F

import geosem

REPO = pathlib.Path(__file__).resolve().parents[1]
SBS = REPO / "bench" / "pytorch_side_by_side.py"
ns = {"__file__": str(SBS), "__name__": "sbs"}
exec(compile(SBS.read_text(), str(SBS), "exec"), ns)  # the torch.nn architecture and weight loader
C = float(ns["LAMBDA_CENTER"])
W, H = 240, 180


def area(a):
    return F.interpolate(torch.from_numpy(a)[None, None], size=(H, W), mode="area")[0, 0].numpy()


def fill_rows(lam, ok):
    out = lam.copy()
    for y in range(lam.shape[0]):
        xs = np.where(ok[y])[0]
        if len(xs) == 0:
            continue
        out[y, : xs[0]] = lam[y, xs[0]]
        out[y, xs[-1] + 1:] = lam[y, xs[-1]]
        for a, b in zip(xs[:-1], xs[1:]):
            if b > a + 1:
                out[y, a + 1: b] = min(lam[y, a], lam[y, b])  # the farther side
    return out


def frame_inputs(seq, cam, idx):
    L, R = seq.frame(cam, idx), seq.frame(cam + 1, idx)
    raw = geosem.stereo(L.rgb, R.rgb, L.K, 0.03)
    m = (raw > 0).astype(np.float32)
    ml = np.where(m > 0, -np.log(np.maximum(raw, 1e-6)), 0).astype(np.float32)
    a, b = area(ml), area(m)
    ok = b >= 0.5
    lam = np.where(ok, a / np.maximum(b, 1e-6), 0).astype(np.float32)
    fill = fill_rows(lam, ok)
    img = (F.interpolate(torch.from_numpy(L.rgb).permute(2, 0, 1)[None].float(), size=(H, W), mode="area")[0]
           .round().clamp(0, 255).byte().permute(1, 2, 0).numpy())
    rgb, _ = ns["to_tensors"](img)
    d = torch.from_numpy(np.stack([fill - C, ok.astype(np.float32)]))[None]
    d = F.pad(d, (0, rgb.shape[3] - W, 0, rgb.shape[2] - H), mode="replicate")
    gt = L.depth if L.depth is not None else np.zeros((L.height, L.width), np.float32)
    gz = F.interpolate(torch.from_numpy(np.where(np.isfinite(gt), gt, 0).astype(np.float32))[None, None],
                       size=(H, W), mode="nearest")[0, 0]
    gl = F.interpolate(torch.from_numpy(L.labels.astype(np.float32))[None, None], size=(H, W), mode="nearest")[0, 0]
    return dict(rgb=rgb, depth=d, lam=torch.from_numpy(lam), ok=torch.from_numpy(ok), fill=torch.from_numpy(fill),
                gt=gz, labels=gl.long())


def compose(out, f):
    c, p = out[1][0, 0, :H, :W], out[1][0, 1, :H, :W]
    return torch.where(f["ok"], f["lam"] + c, f["fill"] + p)


def miou(conf):
    ious = []
    for k in range(1, 9):
        tp = conf[k, k]
        den = conf[k, :].sum() + conf[:, k].sum() - tp
        if den > 0:
            ious.append(tp / den)
    return float(np.mean(ious))


def evaluate(model, frames):
    se = ae = n = 0.0
    conf = np.zeros((10, 10))
    preds = []
    with torch.no_grad():
        for f in frames:
            o = model(f["rgb"], f["depth"])
            z = torch.exp(-compose(o, f))
            v = (f["gt"] > 0.5) & (f["gt"] < 10) & (f["labels"] >= 1) & (f["labels"] <= 8)
            e = z[v] - f["gt"][v]
            se += float((e * e).sum()); ae += float((e.abs() / f["gt"][v]).sum()); n += int(v.sum())
            lab = o[0][0, :, :H, :W].argmax(0) + 1
            g = f["labels"]
            vv = (g >= 1) & (g <= 9)
            np.add.at(conf, (g[vv].numpy(), lab[vv].numpy()), 1)
            preds.append((lab, compose(o, f)))
    return dict(rel=ae / n, rms_m=float(np.sqrt(se / n)), miou_1_8=miou(conf)), preds


def quantised(net, skip, calib):
    from torch.ao.quantization import get_default_qconfig_mapping
    from torch.ao.quantization.quantize_fx import convert_fx, prepare_fx
    qm = get_default_qconfig_mapping("onednn")
    for name in skip:
        qm = qm.set_module_name(name, None)
    p = prepare_fx(copy.deepcopy(net), qm, (calib[0]["rgb"], calib[0]["depth"]))
    with torch.no_grad():
        for f in calib:
            p(f["rgb"], f["depth"])
    return convert_fx(p)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=str(REPO / "models" / "multitask_3way.pt"))
    ap.add_argument("--train", default=str(REPO.parent / "geosem-data" / "train"))
    ap.add_argument("--val", default=str(REPO.parent / "geosem-unc-data" / "val"))
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--out", default="int8_probe.json")
    a = ap.parse_args()
    torch.set_num_threads(2)
    torch.backends.quantized.engine = "onednn"
    net = ns["load_weights"](ns["MultiTask"](0.25, 9), a.model).eval()
    calib = [frame_inputs(geosem.Sequence(d), 0, 0) for d in sorted(glob.glob(a.train + "/*"))[:12]]
    frames = []
    for s in ("clear_0288", "twilight_0301", "clear_0302", "sunset_0303"):
        seq = geosem.Sequence(a.val + "/" + s)
        frames += [frame_inputs(seq, cam, idx) for cam in (0, 4, 8) for idx in (0, 2)]
    base, base_preds = evaluate(net, frames)
    result = {"cpu": platform.processor() or platform.machine(), "frames": len(frames), "float": base, "variants": {}}
    cl = lambda t: t.contiguous(memory_format=torch.channels_last)
    x, d = frames[0]["rgb"], frames[0]["depth"]
    with torch.no_grad():
        fz = torch.jit.freeze(torch.jit.trace(copy.deepcopy(net).to(memory_format=torch.channels_last), (cl(x), cl(d))))
    variants = {
        "all int8": [],
        "heads float": ["sem_head", "depth_head"],
        "first depth conv + heads float": ["dep.0.0", "sem_head", "depth_head"],
        "first depth block + heads float": ["dep.0", "sem_head", "depth_head"],
    }
    for name, skip in variants.items():
        q = quantised(net, skip, calib)
        m, preds = evaluate(q, frames)
        agree = np.mean([float((p[0] == b[0]).float().mean()) for p, b in zip(preds, base_preds)])
        dlam = np.mean([float((p[1] - b[1]).abs().mean()) for p, b in zip(preds, base_preds)])
        with torch.no_grad():
            qf = torch.jit.freeze(torch.jit.trace(q, (x, d)))
            tf, tq = [], []
            for _ in range(3):
                fz(cl(x), cl(d)); qf(x, d)
            for _ in range(a.reps):
                t = time.perf_counter(); fz(cl(x), cl(d)); tf.append(time.perf_counter() - t)
                t = time.perf_counter(); qf(x, d); tq.append(time.perf_counter() - t)
        r = dict(m, float_layers=skip, argmax_agreement=agree, mean_abs_dlambda=dlam,
                 int8_ms=1e3 * statistics.median(tq), float_channels_last_ms=1e3 * statistics.median(tf))
        r["speedup"] = r["float_channels_last_ms"] / r["int8_ms"]
        result["variants"][name] = r
        print(f"{name}: rel {m['rel']:.5f} ({m['rel'] - base['rel']:+.5f}) RMS {m['rms_m']:.4f} "
              f"({m['rms_m'] - base['rms_m']:+.4f}) mIoU {m['miou_1_8']:.4f} ({m['miou_1_8'] - base['miou_1_8']:+.4f}) "
              f"argmax agree {agree:.4f}; int8 {r['int8_ms']:.1f} ms vs float {r['float_channels_last_ms']:.1f} ms "
              f"({r['speedup']:.2f}x)", flush=True)
    print(f"float: rel {base['rel']:.5f} RMS {base['rms_m']:.4f} mIoU {base['miou_1_8']:.4f} ({len(frames)} frames)")
    pathlib.Path(a.out).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
