#!/usr/bin/env python3
"""Summarises scripts/eval_uncertainty.sh's per-sequence geosem infer runs into one JSON (stdout):
per garden x lighting the 2D metrics (refined vs hole-filled SGBM), AUSE of each uncertainty, the
stereo-support split and ECE; the worst sequence of each ratio; pixel-weighted pooled AUSE is not
derivable from per-sequence curves, so the pooled numbers are the mean over sequences."""
import json, os, sys

def main():
    root = sys.argv[1]
    rows = []
    for name in sorted(os.listdir(root)):
        p = os.path.join(root, name, "metrics.json")
        if not os.path.isfile(p):
            continue
        m = json.load(open(p))
        u = m.get("uncertainty", {})
        row = {"sequence": name}
        net, sgbm = m.get("depth_refined", {}), m.get("depth_raw_hole_filled", {})
        row["miou_1_8"] = m.get("semantics", {}).get("miou_1_8")
        row["net_rel"], row["net_rms_m"] = net.get("abs_rel"), net.get("rms_m")
        row["sgbm_filled_rel"], row["sgbm_filled_rms_m"] = sgbm.get("abs_rel"), sgbm.get("rms_m")
        if row["net_rel"] and row["sgbm_filled_rel"]:
            row["gain_rel"] = row["sgbm_filled_rel"] / row["net_rel"]
            row["gain_rms"] = row["sgbm_filled_rms_m"] / row["net_rms_m"]
        for k, c in u.get("depth", {}).items():
            row[k] = {"ause_rel": c["ause_rel"], "ause_rms_m": c["ause_rms_m"],
                      "rel_at_20pct_removed": c["rel"][10], "rms_at_20pct_removed": c["rms_m"][10]}
            if k == "learned" and "stereo_holes" in c:
                row["learned"]["mean_sigma_supported_m"] = c["stereo_supported"]["mean_score"]
                row["learned"]["mean_sigma_holes_m"] = c["stereo_holes"]["mean_score"]
                row["learned"]["mean_abs_err_supported_m"] = c["stereo_supported"]["mean_abs_err_m"]
                row["learned"]["mean_abs_err_holes_m"] = c["stereo_holes"]["mean_abs_err_m"]
        if "semantics" in u:
            row["ece"] = u["semantics"]["ece"]
            row["mce"] = u["semantics"]["mce"]
        rows.append(row)

    def mean(key, sub=None):
        v = [(r[key][sub] if sub else r[key]) for r in rows if key in r and (sub is None or sub in r[key])]
        v = [x for x in v if x is not None]
        return sum(v) / len(v) if v else None

    summary = {"sequences": len(rows)}
    for k in ("learned", "stereo_distance", "flip"):
        summary[k] = {"mean_ause_rel": mean(k, "ause_rel"), "mean_ause_rms_m": mean(k, "ause_rms_m")}
    summary["learned_beats_both_baselines_on"] = sum(
        1 for r in rows if all(b in r for b in ("learned", "stereo_distance", "flip"))
        and r["learned"]["ause_rel"] < min(r["stereo_distance"]["ause_rel"], r["flip"]["ause_rel"])
        and r["learned"]["ause_rms_m"] < min(r["stereo_distance"]["ause_rms_m"], r["flip"]["ause_rms_m"]))
    summary["holes_less_certain_on"] = sum(
        1 for r in rows if "learned" in r and r["learned"].get("mean_sigma_holes_m", 0) > r["learned"].get("mean_sigma_supported_m", 1e9))
    summary["mean_ece"] = mean("ece")
    if rows and all("gain_rel" in r for r in rows):
        w_rel = min(rows, key=lambda r: r["gain_rel"])
        w_rms = min(rows, key=lambda r: r["gain_rms"])
        summary["worst_gain_rel"] = {"sequence": w_rel["sequence"], "gain": w_rel["gain_rel"]}
        summary["worst_gain_rms"] = {"sequence": w_rms["sequence"], "gain": w_rms["gain_rms"]}
    json.dump({"summary": summary, "per_sequence": rows}, sys.stdout, indent=1)
    print()



def svg_curves(path, title, curves, xlabel, ylabel):
    """A plain SVG line plot: curves = [(label, colour, xs, ys, dashed)]."""
    W, H, L, R, T, B = 560, 380, 70, 170, 40, 50
    xs = [x for c in curves for x in c[2]]
    ys = [y for c in curves for y in c[3] if y is not None]
    x0, x1, y0, y1 = min(xs), max(xs), 0.0, max(ys) * 1.05
    px = lambda x: L + (x - x0) / (x1 - x0) * (W - L - R)
    py = lambda y: H - B - (y - y0) / (y1 - y0) * (H - T - B)
    out = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" font-size="12">' % (W, H),
           '<rect width="100%" height="100%" fill="white"/>',
           '<text x="%d" y="20" font-size="14">%s</text>' % (L, title),
           '<line x1="%d" y1="%d" x2="%d" y2="%d" stroke="black"/>' % (L, H - B, W - R, H - B),
           '<line x1="%d" y1="%d" x2="%d" y2="%d" stroke="black"/>' % (L, T, L, H - B),
           '<text x="%d" y="%d">%s</text>' % ((L + W - R) // 2 - 60, H - 12, xlabel),
           '<text x="14" y="%d" transform="rotate(-90 14 %d)">%s</text>' % ((T + H - B) // 2 + 40, (T + H - B) // 2 + 40, ylabel)]
    for k in range(6):
        xv, yv = x0 + (x1 - x0) * k / 5, y0 + (y1 - y0) * k / 5
        out.append('<text x="%.0f" y="%d" text-anchor="middle">%.2g</text>' % (px(xv), H - B + 16, xv))
        out.append('<text x="%d" y="%.0f" text-anchor="end">%.3g</text>' % (L - 6, py(yv) + 4, yv))
        out.append('<line x1="%d" y1="%.0f" x2="%d" y2="%.0f" stroke="#ddd"/>' % (L, py(yv), W - R, py(yv)))
    for i, (label, colour, cx, cy, dashed) in enumerate(curves):
        pts = " ".join("%.1f,%.1f" % (px(a), py(b)) for a, b in zip(cx, cy) if b is not None)
        out.append('<polyline fill="none" stroke="%s" stroke-width="2"%s points="%s"/>' %
                   (colour, ' stroke-dasharray="5,4"' if dashed else "", pts))
        out.append('<line x1="%d" y1="%d" x2="%d" y2="%d" stroke="%s" stroke-width="2"%s/>' %
                   (W - R + 10, T + 18 * i + 6, W - R + 34, T + 18 * i + 6, colour, ' stroke-dasharray="5,4"' if dashed else ""))
        out.append('<text x="%d" y="%d">%s</text>' % (W - R + 40, T + 18 * i + 10, label))
    out.append("</svg>")
    open(path, "w").write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
if __name__ == "__main__" and len(sys.argv) > 2:  # summarise_uncertainty.py ROOT SVG_DIR SEQ...: sparsification and reliability plots
    svg_dir = sys.argv[2]
    for name in sys.argv[3:]:
        m = json.load(open(os.path.join(sys.argv[1], name, "metrics.json")))["uncertainty"]
        d = m["depth"]
        x = [100 * f for f in d["learned"]["removed"]]
        for metric, key, okey, unit in (("rms", "rms_m", "oracle_rms_m", "RMS of the rest (m)"),
                                        ("rel", "rel", "oracle_rel", "rel of the rest")):
            curves = [("learned sigma", "#d62728", x, d["learned"][key], False),
                      ("mirrored pass", "#1f77b4", x, d["flip"][key], False),
                      ("stereo distance", "#2ca02c", x, d["stereo_distance"][key], False),
                      ("oracle", "black", x, d["learned"][okey], True)]
            svg_curves(os.path.join(svg_dir, "sparsification_%s_%s.svg" % (metric, name)),
                       "Sparsification, %s (%s)" % (name, metric), curves, "% of pixels removed (most uncertain first)", unit)
        bins = [b for b in m["semantics"]["bins"] if b["count"] > 0]
        svg_curves(os.path.join(svg_dir, "reliability_%s.svg" % name),
                   "Class confidence reliability, %s (ECE %.4f)" % (name, m["semantics"]["ece"]),
                   [("accuracy per bin", "#d62728", [b["mean_confidence"] for b in bins], [b["accuracy"] for b in bins], False),
                    ("calibrated", "black", [0, 1], [0, 1], True)], "confidence", "accuracy")
