#!/usr/bin/env python3
"""Summarises scripts/eval_uncertainty.sh's per-sequence geosem infer runs into one JSON (stdout):
per garden x lighting the 2D metrics (refined vs hole-filled SGBM), AUSE of each uncertainty, the
stereo-support split and ECE; the worst sequence of each ratio; pixel-weighted pooled AUSE is not
derivable from per-sequence curves, so the pooled numbers are the mean over sequences."""
import json, os, sys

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
