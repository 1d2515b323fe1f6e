// 2D metrics of network predictions against GT (shared by `geosem train` validation,
// `geosem infer` and `geosem run`): semantics (OA, mean accuracy, mIoU over classes 1-8 and 1-9, per-class IoU)
// and depth (abs rel, RMS, density over GT-valid pixels of classes 1-8 in 0.5-10 m; the raw
// stereo input both on its own pixels and hole-filled with the KITTI background interpolation).
// A semantics-only model (empty predicted depth) adds no depth; a depth-only model (empty
// predicted labels) adds no semantics; Json / Line then leave that part out.
#pragma once

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "geosem/core/class_table.h"
#include "geosem/eval/depth_metrics.h"
#include "geosem/eval/semantic_metrics.h"

namespace geosem::eval {

struct NetEval {
  ConfusionMatrix confusion;
  // Depth by the paper's protocol (DepthMetricsOptions::SurfaceProtocol: classes 1-8, 0.5-10 m).
  DepthEvaluator refined, refined_on_raw, raw_sparse, raw_filled;
  bool has_semantics = false, has_depth = false;
  NetEval()
      : confusion(),
        refined(DepthMetricsOptions::SurfaceProtocol()),
        refined_on_raw(DepthMetricsOptions::SurfaceProtocol()),
        raw_sparse(DepthMetricsOptions::SurfaceProtocol()),
        raw_filled(DepthMetricsOptions::SurfaceProtocol(/*fill_holes=*/true)) {}

  void Add(const LabelImage& gt_labels, const DepthImage& gt_depth, const LabelImage& pred_labels,
           const DepthImage& pred_depth, const DepthImage* raw, const std::string& where) {
    if (!pred_labels.empty()) {
      LabelImage g = gt_labels;
      for (auto& v : g.vec()) v = ClassTable::ToChallengeId(v);
      confusion.AddImages(g, pred_labels, where.c_str());
      has_semantics = true;
    }
    if (!gt_depth.empty()) {
      const DepthImage& d = gt_depth;
      const LabelImage* l = &gt_labels;
      if (!pred_depth.empty()) {
        refined.Add(pred_depth, d, where, l);
        has_depth = true;
      }
      if (raw && !pred_depth.empty()) {
        DepthImage on_raw = pred_depth;  // refined depth on the raw input's own pixels
        for (size_t i = 0; i < on_raw.size(); ++i) {
          const float z = raw->data()[i];
          if (!(z > 0 && std::isfinite(z))) on_raw.data()[i] = 0;
        }
        refined_on_raw.Add(on_raw, d, where, l);
        raw_sparse.Add(*raw, d, where, l);
        raw_filled.Add(*raw, d, where, l);
      }
    }
  }
  static double MeanIou(const SemanticScores& s, bool with_background) {
    return MeanIouOver(s, with_background ? ClassTable::FusedIds() : ClassTable::SurfaceIds());
  }
  static nlohmann::json DepthJson(const DepthMetrics& m) {
    return {{"abs_rel", m.abs_rel}, {"rms_m", m.rms_m}, {"mae_m", m.mae_m}, {"density", m.density},
            {"density_raw", m.density_raw}, {"evaluated_pixels", m.evaluated}};
  }
  nlohmann::json Json(bool with_raw) const {
    const auto s = confusion.Scores();
    nlohmann::json j;
    if (has_semantics || !has_depth) {
      j["semantics"] = {{"overall_accuracy", s.overall_accuracy},
                        {"mean_accuracy", s.mean_accuracy},
                        {"miou_1_8", MeanIou(s, false)},
                        {"miou_1_9", MeanIou(s, true)}};
      nlohmann::json pc = nlohmann::json::object();
      for (const auto& c : s.per_class) pc[ClassTable::Name(c.id)] = std::isfinite(c.iou) ? nlohmann::json(c.iou) : nlohmann::json();
      j["semantics"]["iou"] = pc;
    }
    if (has_semantics && !has_depth) return j;
    j["depth_protocol"] = "GT-valid pixels of classes 1-8, 0.5-10 m";
    j["depth_refined"] = DepthJson(refined.Result());
    if (with_raw) {
      j["depth_refined_on_raw_pixels"] = DepthJson(refined_on_raw.Result());
      j["depth_raw_own_pixels"] = DepthJson(raw_sparse.Result());
      j["depth_raw_hole_filled"] = DepthJson(raw_filled.Result());
    }
    return j;
  }
  std::string Line(bool with_raw) const {
    const auto s = confusion.Scores();
    const auto r = refined.Result();
    char buf[512];
    if (has_semantics && !has_depth) {
      std::snprintf(buf, sizeof buf, "mIoU(1-8) %.4f OA %.4f", MeanIou(s, false), s.overall_accuracy);
      return buf;
    }
    int n = has_semantics || !has_depth
                ? std::snprintf(buf, sizeof buf, "mIoU(1-8) %.4f OA %.4f | depth rel %.4f RMS %.3f m", MeanIou(s, false),
                                s.overall_accuracy, r.abs_rel, r.rms_m)
                : std::snprintf(buf, sizeof buf, "depth rel %.4f RMS %.3f m", r.abs_rel, r.rms_m);
    if (with_raw) {
      const auto a = raw_sparse.Result(), b = raw_filled.Result(), c = refined_on_raw.Result();
      std::snprintf(buf + n, sizeof buf - n,
                    " | on raw pixels: refined rel %.4f RMS %.3f, raw rel %.4f RMS %.3f (density %.3f) | raw filled rel %.4f RMS %.3f",
                    c.abs_rel, c.rms_m, a.abs_rel, a.rms_m, a.density, b.abs_rel, b.rms_m);
    }
    return buf;
  }
};

}  // namespace geosem::eval
