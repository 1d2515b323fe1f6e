#!/usr/bin/env python3
"""Issue 20's 3D verdict from geosem experiment uncertainty's JSON files (one per garden):
  - the new default (uncertainty weighting at the default threshold) against GT depth's completeness;
  - whether the new default's accuracy-completeness curve lies below today's default (no
    weighting, swept) and raw ELAS + GT labels (swept) wherever their completeness ranges overlap
    (piecewise-linear in completeness between the swept thresholds);
  - the ablation: each weighting at about today's default completeness.
Writes a JSON summary to stdout and, with --svg DIR, one accuracy-completeness plot per garden.
  summarise_uncertainty_3d.py [--svg DIR] [--default-weight 0.75] FILE.json..."""
import json, os, sys

args = sys.argv[1:]
svg_dir, default_w = None, 0.75
if args and args[0] == "--svg":
    svg_dir, args = args[1], args[2:]
if args and args[0] == "--default-weight":
    default_w, args = float(args[1]), args[2:]


def curve(rows, depth, weighting):
    pts = [(r["rdms"]["completeness"], r["rdms"]["accuracy_m"], r["setting"]["min_weight"], r.get("vertex_label_agreement"))
           for r in rows if r["setting"]["depth"] == depth and r["setting"].get("weighting", "none") == weighting]
    # Only the thresholds that filter something: an unweighted map's thresholds <= 1 keep everything.
    seen, out = set(), []
    for p in sorted(pts, key=lambda p: -p[2]):  # of equal results, the highest threshold is kept
        if (round(p[0], 6), round(p[1], 6)) in seen:
            continue
        seen.add((round(p[0], 6), round(p[1], 6)))
        out.append(p)
    return sorted(out)  # by completeness


def interp(c, pts):
    """Accuracy of a curve at completeness c (linear between neighbours), None outside its range."""
    for (c0, a0, *_), (c1, a1, *_) in zip(pts, pts[1:]):
        if c0 <= c <= c1:
            return a0 + (a1 - a0) * (c - c0) / (c1 - c0) if c1 > c0 else min(a0, a1)
    return None


summary = []
for path in args:
    j = json.load(open(path))
    rows, gt = j["rows"], j["gt_completeness"]
    name = os.path.basename(path).replace("3d_", "").replace(".json", "")
    new, old, elas = curve(rows, "net", "uncertainty-depth"), curve(rows, "net", "none"), curve(rows, "elas", "none")
    d = [p for p in new if abs(p[2] - default_w) < 1e-9][0]
    today = [p for p in old if p[2] == 4.0][0]
    g = {"garden": name, "gt_completeness": gt,
         "new_default": {"accuracy_m": d[1], "completeness": d[0], "of_gt": d[0] / gt, "label_agreement": d[3],
                         "min_weight": d[2]},
         "today_default": {"accuracy_m": today[1], "completeness": today[0], "of_gt": today[0] / gt,
                           "label_agreement": today[3]}}
    for label, ref in (("today", old), ("elas_gt_labels", elas)):
        checks = []
        for c, a, w, _ in ref:
            an = interp(c, new)
            if an is not None:
                checks.append({"completeness": c, "reference_accuracy_m": a, "new_accuracy_m": an, "min_weight": w})
        g["below_" + label] = {"points_in_overlap": len(checks), "all_below": all(x["new_accuracy_m"] < x["reference_accuracy_m"] for x in checks),
                               "points": checks}
    abl = {}
    for wname in ("none", "uncertainty-depth", "uncertainty-classes", "uncertainty", "stereo-distance"):
        pts = curve(rows, "net", wname)
        a = interp(today[0], pts)
        best = min(pts, key=lambda p: abs(p[0] - today[0]))
        abl[wname] = {"accuracy_at_today_completeness_m": a, "nearest": {"completeness": best[0], "accuracy_m": best[1],
                      "min_weight": best[2], "label_agreement": best[3]}}
    g["ablation_at_today_completeness"] = abl
    summary.append(g)
    if svg_dir:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from summarise_uncertainty import svg_curves  # noqa: E402
        curves = [("uncertainty-depth (new default)", "#d62728", [100 * p[0] for p in new], [p[1] for p in new], False),
                  ("no weighting (today)", "#1f77b4", [100 * p[0] for p in old], [p[1] for p in old], False),
                  ("stereo distance", "#2ca02c", [100 * p[0] for p in curve(rows, "net", "stereo-distance")],
                   [p[1] for p in curve(rows, "net", "stereo-distance")], False),
                  ("raw ELAS + GT labels", "black", [100 * p[0] for p in elas], [p[1] for p in elas], True)]
        svg_curves(os.path.join(svg_dir, "accuracy_completeness_%s.svg" % name),
                   "3DRMS accuracy vs completeness over the evidence threshold, %s" % name, curves,
                   "completeness (% of the GT cloud within 5 cm)", "3DRMS accuracy (m, 90 %)")
json.dump(summary, sys.stdout, indent=1)
print()
