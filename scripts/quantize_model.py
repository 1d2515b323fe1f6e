#!/usr/bin/env python3
"""Writes the int8 version of a geosem multitask model: MODEL.int8.pt beside MODEL.pt, which
`geosem run/infer/experiment --int8` and `geosem.Predictor(int8=True)` run (docs/net.md, "int8").

Post-training static quantisation with PyTorch's FX graph mode (Debian python3-torch 1.13, the
`onednn` engine: its x86 int8 kernels; this torch has no FBGEMM, and `qnnpack` was 5-8x slower
here). The architecture is the torch.nn one of bench/pytorch_side_by_side.py plus the uncertainty
head (net/model.cc), with the model file's weights; BatchNorm is fused into the convolutions.
Activation ranges are calibrated (histogram observers) on the network's own inputs for frames of
training gardens, built by geosem itself (Predictor.network_inputs on geosem.stereo's raw depth
with the model's SGBM variant), never on held-out ones. Kept in float: the depth branch's first
convolution (its input is the encoded depth, whose 8-bit steps would be 2.6 % in depth: measured
+0.0022 depth rel with it in int8, +0.0002 without) and the two 1x1 heads. The uncertainty head is
not in the int8 file: geosem runs it in float on the decoder features the int8 network returns.

The output is a frozen TorchScript module: forward(rgb, depth) on inputs padded to a multiple of
16 -> (class logits, depth head[, depth features, semantic features]); its "geosem_int8.json" records the float model file's
CRC-32 (geosem refuses an int8 file made from another model), the calibration frames and the
settings. Deterministic: the same inputs give the same network (checked: identical outputs; the
file's bytes differ only by the name torch.jit.save records).

    python3 scripts/quantize_model.py [--model models/multitask_3way_unc.pt]
        [--data ../geosem-data/train ...] [--frames 48] [--out MODEL.int8.pt]
"""
import argparse
import copy
import glob
import importlib.util
import json
import pathlib
import sys
import zlib

import numpy as np
import torch
import torch.nn.functional as F

REPO = pathlib.Path(__file__).resolve().parents[1]
try:
    import geosem
except ImportError:  # the module as built in this checkout
    sys.path.insert(0, str(REPO / "build" / "python"))
    import geosem

_spec = importlib.util.spec_from_file_location("sbs", REPO / "bench" / "pytorch_side_by_side.py")
sbs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sbs)
LOG_B_MIN, LOG_B_MAX = -9.2, 1.0  # net/model.h kLogBMin, kLogBMax
FLOAT_LAYERS = ["dep.0.0", "sem_head", "depth_head"]


class MultiTaskUnc(sbs.MultiTask):
    """sbs.MultiTask with net/model.cc's uncertainty head: conv(k) over [depth features, semantic
    features, the depth input, the depth head] -> ReLU -> 1x1 -> log b, clamped. With
    features_out, forward returns (logits, depth head, depth features, semantic features) instead:
    the int8 network's outputs, from which geosem runs the (small) head in float; in int8 the head
    cost more than the whole rest (its 36-channel full-resolution concatenation requantised)."""

    def __init__(self, width, num_classes, kernel, features_out=False):
        super().__init__(width, num_classes)
        c0 = self.sem_head.in_channels
        self.kernel = kernel
        self.features_out = features_out
        if kernel > 0:
            self.unc_conv = torch.nn.Conv2d(2 * c0 + 4, c0, kernel, padding=kernel // 2)
            self.unc_out = torch.nn.Conv2d(c0, 1, 1)

    def forward(self, rgb, depth):
        skips = self.encode(rgb, depth)
        sf = self.sem_dec(skips)
        df = self.depth_dec(skips)
        logits = self.sem_head(sf)
        dh = self.depth_head(df)
        if self.kernel == 0:
            return logits, dh
        if self.features_out:
            return logits, dh, df, sf
        x = torch.cat([df, sf, depth, dh], 1)
        log_b = self.unc_out(F.relu(self.unc_conv(x))).clamp(LOG_B_MIN, LOG_B_MAX)
        return logits, dh, log_b


def pad16(t):
    h, w = t.shape[2:]
    return F.pad(t, (0, (16 - w % 16) % 16, 0, (16 - h % 16) % 16), mode="replicate")


def baseline(left, right):
    c = lambda T: -T[:3, :3].T @ T[:3, 3]
    return float(np.linalg.norm(c(right.cam_from_world) - c(left.cam_from_world)))


def calibration_inputs(pred, dirs, n):
    seqs = sorted(p for d in dirs for p in glob.glob(str(pathlib.Path(d) / "*")) if pathlib.Path(p).is_dir())
    if not seqs:
        sys.exit(f"quantize_model: no sequences under {' '.join(dirs)}")
    settings = pred.stereo_settings
    out, names = [], []
    k = 0
    while len(out) < n and k < n * 4:
        seq = geosem.Sequence(seqs[k % len(seqs)])
        cams = [c for c in seq.cameras if c % 2 == 0 and c + 1 in seq.cameras]
        cam = cams[(k // len(seqs)) % len(cams)]
        idx = (k // len(seqs)) % len(seq.frame_numbers)
        k += 1
        L, R = seq.frame(cam, idx), seq.frame(cam + 1, idx)
        # The right camera in the left camera's frame (geosem.stereo's left camera is the identity).
        right_from_left = R.cam_from_world @ np.linalg.inv(L.cam_from_world)
        raw = geosem.stereo(L.rgb, R.rgb, L.K, baseline(L, R), right_cam_from_world=right_from_left, **settings)
        rgb, depth = pred.network_inputs(L.rgb, raw)
        out.append((pad16(torch.from_numpy(rgb)[None]), pad16(torch.from_numpy(depth)[None])))
        names.append(f"{seq.name}/{L.name}")
    return out, names


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=str(REPO / "models" / "multitask_3way_unc.pt"))
    ap.add_argument("--data", nargs="+", default=[str(REPO.parent / "geosem-data" / "train")],
                    help="folders of training sequences to calibrate on (never held-out gardens)")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--out", default=None, help="default: MODEL.int8.pt beside the model")
    ap.add_argument("--float-layers", nargs="*", default=FLOAT_LAYERS,
                    help="modules kept in float (torch.nn names; default: %(default)s)")
    a = ap.parse_args()
    model = pathlib.Path(a.model)
    out = pathlib.Path(a.out) if a.out else model.with_suffix(".int8.pt")
    torch.set_num_threads(2)
    torch.manual_seed(0)
    torch.backends.quantized.engine = "onednn"
    pred = geosem.Predictor(str(model), threads=2)
    cfg = pred.config
    if cfg["arch"] != "multitask" or cfg["depth_input"] in ("none", ""):
        sys.exit(f"quantize_model: {model}: a '{cfg['arch']}' model; only multitask models with a depth input")
    kernel = int(cfg.get("uncertainty_kernel", 0)) if cfg.get("uncertainty") else 0
    net = sbs.load_weights(MultiTaskUnc(cfg["width"], cfg["num_classes"], kernel), model).eval()
    qnet = copy.deepcopy(net)
    qnet.features_out = True
    calib, names = calibration_inputs(pred, a.data, a.frames)
    print(f"quantize_model: {model}: calibrating on {len(calib)} frames of {len(set(n.split('/')[0] for n in names))} sequences",
          flush=True)
    from torch.ao.quantization import get_default_qconfig_mapping
    from torch.ao.quantization.quantize_fx import convert_fx, prepare_fx
    qm = get_default_qconfig_mapping("onednn")
    for name in a.float_layers:
        qm = qm.set_module_name(name, None)
    prepared = prepare_fx(qnet, qm, calib[0])
    with torch.no_grad():
        for x in calib:
            prepared(*x)
        q = convert_fx(prepared)
        frozen = torch.jit.freeze(torch.jit.trace(q, calib[0]))
        # How far the int8 network is from the float one on the calibration frames.
        agree, dlam = [], []
        for x in calib[:8]:
            f, g = net(*x), frozen(*x)
            agree.append(float((f[0].argmax(1) == g[0].argmax(1)).float().mean()))
            dlam.append(float((f[1] - g[1]).abs().mean()))
    info = {
        "source": model.name,
        "source_crc32": f"{zlib.crc32(model.read_bytes()) & 0xffffffff:08x}",
        "qengine": "onednn",
        "float_layers": a.float_layers,
        "calibration_frames": names,
        "torch": torch.__version__,
        "outputs": ["logits", "depth_head"] + (["depth_features", "semantic_features"] if kernel else []),
        "check_on_calibration_frames": {"argmax_agreement": float(np.mean(agree)), "mean_abs_depth_head_diff": float(np.mean(dlam))},
    }
    tmp = out.with_name(out.name + ".tmp")
    torch.jit.save(frozen, str(tmp), _extra_files={"geosem_int8.json": json.dumps(info, indent=1)})
    tmp.replace(out)  # never a half-written file under the final name
    print(f"quantize_model: wrote {out} (argmax agreement with the float network {np.mean(agree):.4f}, "
          f"mean |depth head diff| {np.mean(dlam):.4f} on calibration frames)")


if __name__ == "__main__":
    main()
