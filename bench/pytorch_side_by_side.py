#!/usr/bin/env python3
"""The shipped network in PyTorch (the paper's implementation language) beside geosem, in one run
on the same frames with the same weights (issue 25, "Side by side with the peer").

PyTorch: the multi-task architecture written here in torch.nn (the paper's shape at the shipped
width, docs/net.md), its weights read from the geosem model file (torch.jit.load reads the
LibTorch archive), torch.no_grad(), 2 threads, eager and torch.jit.freeze'd (which folds
BatchNorm, as geosem does at load). geosem: geosem.Predictor on the same frames.

Both get the same frames: RGB at the network's working size (240x180), so neither resizes, and
no raw stereo depth (its encoding is then all zeros in both), so both run the same tensors
through the same layers. First the outputs are compared (class probabilities and depth: the same
architecture and weights give the same numbers to float rounding), then each is timed, the runs
alternating frame by frame (REPS frames each), medians and ratios. geosem's time is its whole
predict call (input conversion, padding, forward, softmax, argmax, depth composition, the numpy
arrays returned); PyTorch's is the forward pass alone on ready tensors, so the ratio is on
PyTorch's side. The CPU model and the machine's SGEMM rate (NumPy, both cores) are measured in
the same run.

    PYTHONPATH=build/python python3 bench/pytorch_side_by_side.py [--model models/multitask_3way.pt] [--reps 30]
"""
import argparse
import json
import pathlib
import platform
import statistics
import subprocess
import time

import numpy as np
import torch
import torch.nn.functional as F

import geosem

REPO = pathlib.Path(__file__).resolve().parents[1]
LAMBDA_CENTER = -np.log(3.0)  # net/model.h kLambdaCenter: lambda of 3 m
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


class ConvBnRelu(torch.nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv = torch.nn.Conv2d(cin, cout, 3, padding=1, bias=False)
        self.bn = torch.nn.BatchNorm2d(cout)

    def forward(self, x):
        return F.relu(self.bn(self.conv(x)))


class Vgg(torch.nn.Sequential):
    def __init__(self, cin, cout, reps):
        super().__init__(*[ConvBnRelu(cin if i == 0 else cout, cout) for i in range(reps)])


class Decoder(torch.nn.Module):
    def __init__(self, ch):
        super().__init__()
        self.up = torch.nn.ModuleList([Vgg(ch[i + 1] + ch[i], ch[i], 2) for i in range(4)])

    def forward(self, skips):
        x = skips[4]
        for i in (3, 2, 1, 0):
            s = skips[i]
            x = F.interpolate(x, size=s.shape[2:], mode="bilinear", align_corners=False)
            x = self.up[i](torch.cat([x, s], 1))
        return x


class MultiTask(torch.nn.Module):
    """net/model.cc MultiTaskNetImpl: two VGG encoders (RGB, depth) with the depth features added
    into the RGB branch after every block, two decoders on the fused skips, 1x1 heads."""

    def __init__(self, width, num_classes):
        super().__init__()
        base = (64, 128, 256, 512, 512)
        ch = [max(4, int(round(b * width / 4.0)) * 4) for b in base]
        reps = (2, 2, 3, 3, 3)
        self.rgb = torch.nn.ModuleList([Vgg(3 if i == 0 else ch[i - 1], ch[i], reps[i]) for i in range(5)])
        self.dep = torch.nn.ModuleList([Vgg(2 if i == 0 else ch[i - 1], ch[i], reps[i]) for i in range(5)])
        self.sem_dec = Decoder(ch)
        self.depth_dec = Decoder(ch)
        self.sem_head = torch.nn.Conv2d(ch[0], num_classes, 1)
        self.depth_head = torch.nn.Conv2d(ch[0], 2, 1)

    def encode(self, rgb, depth):
        """The five fused skips of the two encoders."""
        skips = []
        for i in range(5):
            rgb = self.rgb[i](rgb)
            depth = self.dep[i](depth)
            rgb = rgb + depth
            skips.append(rgb)
            if i < 4:
                rgb = F.max_pool2d(rgb, 2)
                depth = F.max_pool2d(depth, 2)
        return skips

    def forward(self, rgb, depth):
        skips = self.encode(rgb, depth)
        return self.sem_head(self.sem_dec(skips)), self.depth_head(self.depth_dec(skips))


def geosem_name(torch_name):
    """PyTorch parameter name -> the model file's (w_ + the C++ module path with '_')."""
    n = torch_name.replace("rgb.", "rgb").replace("dep.", "dep").replace("up.", "up")
    parts = n.split(".")
    out = []
    for p in parts:
        out.append("c" + p if p.isdigit() else p)
    return "w_" + "_".join(out)


def load_weights(net, path):
    archive = torch.jit.load(str(path))
    src = dict(archive.named_parameters())
    src.update(dict(archive.named_buffers()))
    state = net.state_dict()
    missing = []
    for k in state:
        g = geosem_name(k)
        if g not in src:
            missing.append((k, g))
            continue
        state[k] = src[g].to(state[k].dtype).reshape(state[k].shape)
    if missing:
        raise SystemExit(f"{path}: no weights for {missing[:3]} ... ({len(missing)} missing)")
    net.load_state_dict(state)
    return net


def sgemm_gflops(n=2048, reps=5):
    a = np.random.default_rng(0).standard_normal((n, n), dtype=np.float32)
    b = a.copy()
    a @ b
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        a @ b
        ts.append(time.perf_counter() - t)
    return 2 * n**3 / statistics.median(ts) / 1e9


def frames(n, w, h):
    """Deterministic textured frames at the working size (the content does not change a dense
    network's cost; both sides get exactly the same pixels)."""
    rng = np.random.default_rng(7)
    out = []
    for k in range(n):
        yy, xx = np.mgrid[0:h, 0:w]
        img = np.stack([(xx * (3 + k)) % 256, (yy * 5) % 256, ((xx + yy) * 2 + 40 * k) % 256], axis=2)
        img = (img + rng.integers(0, 30, img.shape)).clip(0, 255).astype(np.uint8)
        out.append(img)
    return out


def to_tensors(img):
    t = torch.from_numpy(img).permute(2, 0, 1).float().div(255.0)
    for c in range(3):
        t[c] = (t[c] - MEAN[c]) / STD[c]
    rgb = t.unsqueeze(0)
    h, w = img.shape[:2]
    ph, pw = (16 - h % 16) % 16, (16 - w % 16) % 16
    rgb = F.pad(rgb, (0, pw, 0, ph), mode="replicate")
    depth = torch.zeros(1, 2, h + ph, w + pw)
    return rgb, depth


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=str(REPO / "models" / "multitask_3way.pt"))
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--json", default="", help="also write the results here")
    ap.add_argument("--malloc-default", action="store_true",
                    help="leave glibc's allocator as it is (default: keep freed memory, as geosem's CLI does: "
                         "core/allocator.h; applied to the whole process, so to both sides)")
    a = ap.parse_args()
    if not a.malloc_default:
        geosem.keep_freed_memory()
    torch.set_num_threads(2)
    torch.set_flush_denormal(True)
    info = json.loads(subprocess.run([str(REPO / "build" / "geosem"), "model-info", "--model", a.model],
                                     capture_output=True, text=True, check=True).stdout)
    cfg = info["config"]
    w, h = cfg["work_width"], cfg["work_height"]
    net = load_weights(MultiTask(cfg["width"], cfg["num_classes"]), a.model).eval()
    # PyTorch on channels-last tensors too (not the paper's code, which runs NCHW; what a user who
    # knows PyTorch's fast CPU layout would write), so geosem's default layout is compared with
    # PyTorch's in both.
    net_cl = load_weights(MultiTask(cfg["width"], cfg["num_classes"]), a.model).eval().to(memory_format=torch.channels_last)
    cl = lambda t: t.contiguous(memory_format=torch.channels_last)
    with torch.no_grad():
        r0, d0 = to_tensors(frames(1, w, h)[0])
        frozen = torch.jit.freeze(torch.jit.trace(net, (r0, d0)).eval())
        frozen_cl = torch.jit.freeze(torch.jit.trace(net_cl, (cl(r0), cl(d0))).eval())
    pred = geosem.Predictor(model=a.model, threads=2, work_size=(w, h))  # default: channels-last
    pred_nchw = geosem.Predictor(model=a.model, threads=2, work_size=(w, h), channels_last=False)
    zero = np.zeros((h, w), np.float32)

    # Same numbers: probabilities and depth of geosem against softmax(logits) and the composed depth.
    imgs = frames(4, w, h)
    worst_p = worst_d = 0.0
    agree = total = 0
    with torch.no_grad():
        for img in imgs:
            depth_g, probs_g = pred.predict(img, zero)
            rgb, dep = to_tensors(img)
            for m, x in ((net, (rgb, dep)), (frozen, (rgb, dep)), (net_cl, (cl(rgb), cl(dep))), (frozen_cl, (cl(rgb), cl(dep)))):
                logits, head = m(*x)
                p = torch.softmax(logits[0, :, :h, :w], 0).permute(1, 2, 0).numpy()
                lam = (head[0, 1, :h, :w] + LAMBDA_CENTER).clamp(-np.log(200.0), -np.log(0.05))
                z = torch.exp(-lam).numpy()
                worst_p = max(worst_p, float(np.abs(p - probs_g).max()))
                worst_d = max(worst_d, float((np.abs(z - depth_g) / depth_g).max()))
                agree += int((p.argmax(2) == probs_g.argmax(2)).sum())
                total += p.shape[0] * p.shape[1]
    print(f"same outputs: max |dp| {worst_p:.2e}, max depth rel diff {worst_d:.2e}, argmax agreement "
          f"{agree / total:.5f} ({len(imgs)} frames, eager and frozen, NCHW and channels-last)")

    # Timing, alternating.
    imgs = frames(a.reps, w, h)
    tens = [to_tensors(i) for i in imgs]
    tens_cl = [(cl(r), cl(d)) for r, d in tens]
    runs = {"geosem": lambda k: pred.predict(imgs[k], zero),
            "geosem_nchw": lambda k: pred_nchw.predict(imgs[k], zero),
            "eager": lambda k: net(*tens[k]),
            "frozen": lambda k: frozen(*tens[k]),
            "eager_cl": lambda k: net_cl(*tens_cl[k]),
            "frozen_cl": lambda k: frozen_cl(*tens_cl[k])}
    times = {name: [] for name in runs}
    with torch.no_grad():
        for _ in range(3):  # warm-up
            for f in runs.values():
                f(0)
        for k in range(len(imgs)):
            for name, f in runs.items():
                t = time.perf_counter()
                f(k)
                times[name].append(time.perf_counter() - t)
    med = {k: 1000 * statistics.median(v) for k, v in times.items()}
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
    sg = sgemm_gflops()
    res = {"cpu": cpu, "malloc": "glibc default" if a.malloc_default else "freed memory kept (both sides)", "sgemm_gflops_numpy": sg, "work_size": [w, h], "frames": a.reps, "torch": torch.__version__,
           "median_ms": med, "eager_over_geosem": med["eager"] / med["geosem"],
           "frozen_over_geosem": med["frozen"] / med["geosem"],
           "eager_cl_over_geosem": med["eager_cl"] / med["geosem"],
           "frozen_cl_over_geosem": med["frozen_cl"] / med["geosem"],
           "geosem_nchw_over_geosem": med["geosem_nchw"] / med["geosem"], "max_abs_prob_diff": worst_p,
           "max_depth_rel_diff": worst_d}
    print(f"{cpu}, NumPy SGEMM {sg:.0f} GFLOP/s (same run); {a.reps} frames of {w}x{h}, 2 threads, alternating, "
          f"allocator: {res['malloc']}:")
    print(f"  geosem predict (whole call) {med['geosem']:.1f} ms (NCHW: {med['geosem_nchw']:.1f} ms) | PyTorch "
          f"{torch.__version__} forward only, NCHW (the paper's): eager {med['eager']:.1f} ms "
          f"({res['eager_over_geosem']:.2f}x geosem), jit.freeze {med['frozen']:.1f} ms ({res['frozen_over_geosem']:.2f}x); "
          f"channels-last: eager {med['eager_cl']:.1f} ms ({res['eager_cl_over_geosem']:.2f}x), "
          f"jit.freeze {med['frozen_cl']:.1f} ms ({res['frozen_cl_over_geosem']:.2f}x)")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
