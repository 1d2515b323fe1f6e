"""Fuse class probabilities from your own model: any H x W x C array goes into Mapper.integrate.

The "model" here is a per-pixel colour classifier fitted on the first view's GT labels (a
1x1 convolution + softmax): a PyTorch module when torch is installed, the same arithmetic in
NumPy otherwise. Replace `probabilities` with your network's output (channel c = the map's
class ids[c], see mapper.info()["classes"]). The mesh's labels are compared with the mesh
fused from the GT labels.

    PYTHONPATH=build/python python3 examples/python/own_model_scores.py SEQUENCE
"""
import sys

import numpy as np

import geosem

seq = geosem.Sequence(sys.argv[1])
mapper = geosem.Mapper()
class_ids = list(mapper.info()["classes"])  # channel c <-> class id class_ids[c]

# "Training": the mean colour of each class in the first view.
first = seq.frame(0, 0)
rgb = first.rgb.reshape(-1, 3).astype(np.float32) / 255
lab = np.minimum(first.labels.reshape(-1), 9)
means = np.stack([rgb[lab == c].mean(0) if (lab == c).any() else np.full(3, 9.0, np.float32) for c in class_ids])
weight, bias = 2 * means * 20, -(means ** 2).sum(1) * 20  # softmax(-20 |x - mean|^2) as a linear layer

try:
    import torch

    net = torch.nn.Conv2d(3, len(class_ids), 1)
    with torch.no_grad():
        net.weight.copy_(torch.from_numpy(weight).view(len(class_ids), 3, 1, 1))
        net.bias.copy_(torch.from_numpy(bias))

    def probabilities(image):
        x = torch.from_numpy(image).permute(2, 0, 1)[None].float() / 255
        with torch.no_grad():
            return torch.softmax(net(x), 1)[0].permute(1, 2, 0).contiguous().numpy()  # H x W x C float32
    print("model: torch", torch.__version__)
except ImportError:
    def probabilities(image):
        logits = image.astype(np.float32) / 255 @ weight.T + bias
        e = np.exp(logits - logits.max(-1, keepdims=True))
        return (e / e.sum(-1, keepdims=True)).astype(np.float32)
    print("model: numpy (torch is not installed)")

reference = geosem.Mapper()
for i in range(len(seq)):
    for cam in seq.cameras[::2]:
        f = seq.frame(cam, i)
        mapper.integrate(f.depth, f.K, f.cam_from_world, scores=probabilities(f.rgb))
        reference.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
v, _, labels = mapper.mesh()
rv, _, rlabels = reference.mesh()
assert np.array_equal(v, rv)  # the same depth: the same geometry
print(f"{len(v)} vertices; labels agree with the GT-label mesh at {100 * np.mean(labels == rlabels):.1f} % of them")
