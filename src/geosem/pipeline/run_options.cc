#include "geosem/pipeline/run_options.h"

#include <cmath>

#include "geosem/core/error.h"
#ifdef GEOSEM_HAVE_TORCH
#include "geosem/net/model_file.h"
#endif

namespace geosem::pipeline {

void ParseWeighting(const std::string& s, DepthWeighting* range, UncertaintyWeighting* unc) {
  *range = DepthWeighting::kConstant;
  *unc = UncertaintyWeighting::kNone;
  bool have_range = false, have_unc = false;
  size_t b = 0;
  while (true) {
    const size_t e = std::min(s.find(',', b), s.size());
    const std::string t = s.substr(b, e - b);
    if (t == "auto" && s == "auto") break;  // constant, no uncertainty weighting (ApplyRunChoices decides)
    const bool is_range = t == "constant" || t == "inverse-square";
    const bool is_unc = t == "none" || t == "uncertainty" || t == "uncertainty-depth" || t == "uncertainty-classes" ||
                        t == "stereo-distance";
    GEOSEM_CHECK(is_range || is_unc, "--weighting '", s, "': unknown part '", t,
                 "' (range: constant or inverse-square; uncertainty: uncertainty, uncertainty-depth, "
                 "uncertainty-classes, stereo-distance or none; e.g. inverse-square,uncertainty)");
    GEOSEM_CHECK(!(is_range && have_range) && !(is_unc && have_unc), "--weighting '", s, "': give each part once");
    if (is_range) {
      have_range = true;
      *range = t == "constant" ? DepthWeighting::kConstant : DepthWeighting::kInverseSquare;
    } else {
      have_unc = true;
      *unc = t == "uncertainty"           ? UncertaintyWeighting::kBoth
             : t == "uncertainty-depth"   ? UncertaintyWeighting::kDepth
             : t == "uncertainty-classes" ? UncertaintyWeighting::kClasses
             : t == "stereo-distance"     ? UncertaintyWeighting::kStereoDistance
                                          : UncertaintyWeighting::kNone;
    }
    if (e == s.size()) break;
    b = e + 1;
  }
}

DepthWeighting ParseWeighting(const std::string& s) {
  DepthWeighting r;
  UncertaintyWeighting u;
  ParseWeighting(s, &r, &u);
  return r;
}

OptionList RunChoiceOptions(RunChoices* c) {
  OptionList l;
  l.Add("--depth", "Depth fused: net, sgbm, elas or gt", &c->depth)
      .Add("--labels", "Labels fused: net, gt or none", &c->labels)
      .Add("--filter", "Depth filter: none, gradient (Background + |grad d|/d) or erosion", &c->filter)
      .Add("--stereo-support", "Filter: fuse network depth only where the raw stereo depth is valid", &c->stereo_support)
      .Add("--stereo-agreement",
           "Filter: drop network depth differing from the raw stereo depth by more than this, relative (0 = off)",
           &c->stereo_agreement)
      .Add("--hard-labels", "Fuse the network's argmax labels, not its probabilities", &c->hard_labels)
      .Add("--bayes", "Bayesian log-probability label fusion instead of averaging", &c->bayes)
      .Add("--weighting",
           "Observation weight: constant or inverse-square (min(1, (ref/d)^2)), and / or by the network's uncertainty: "
           "uncertainty (depth and classes), uncertainty-depth, uncertainty-classes, stereo-distance (baseline); "
           "comma-separated, e.g. inverse-square,uncertainty",
           &c->weighting);
  return l;
}

void CheckRange(double min_range, double max_range) {
  GEOSEM_CHECK(std::isfinite(min_range) && std::isfinite(max_range) && min_range > 0 && max_range > min_range,
               "--range expects 0 < min < max metres, got ", min_range, ",", max_range);
}

void ApplyRunChoices(const RunChoices& c, MapperOptions* o) {
  // A threshold the chosen filter does not use is a mistake, not something to ignore.
  GEOSEM_CHECK(!c.gradient || c.filter != "none", "--gradient needs --filter gradient or erosion");
  GEOSEM_CHECK(!c.erosion_radius || c.filter == "erosion", "--erosion-radius needs --filter erosion");
  CheckRange(c.min_range, c.max_range);
  o->integrate.min_range = c.min_range;
  o->integrate.max_range = c.max_range;
  ParseWeighting(c.weighting, &o->integrate.weighting, &o->uncertainty_weighting.mode);  // weight_ref_depth: checked by the Mapper
  if (c.weighting == "auto" && c.depth == "net" && c.labels == "net") {
#ifdef GEOSEM_HAVE_TORCH
    const std::string model = o->model.empty() ? net::DefaultModelPath() : o->model;
    if (net::ReadModelFileInfo(model).config.HasUncertainty()) {
      // Depth only: on the held-out gardens the class weight changed no geometry and moved the
      // labels by at most 0.015 point, for the worse on four of five (docs/pipeline.md).
      o->uncertainty_weighting.mode = UncertaintyWeighting::kDepth;
      if (!c.min_weight_given) o->min_weight = kUncertaintyMinWeight;
    }
#endif
  }
  const UncertaintyWeightOptions& uw = o->uncertainty_weighting;
  o->uncertainty = uw.NeedsDepthSigma();
  o->class_confidence = uw.NeedsConfidence();
  // The preset's thresholds, or the values given (checked under their names: a NaN or negative
  // --gradient is refused, never replaced by the default).
  const double gradient = c.gradient.value_or(filter::DepthFilterOptions::kPaperGradient);
  const int radius = c.erosion_radius.value_or(filter::DepthFilterOptions::kDefaultErosionRadius);
  GEOSEM_CHECK(std::isfinite(gradient) && gradient >= 0, "--gradient must be a relative threshold >= 0 (0 = off), got ",
               gradient);
  o->filter = filter::DepthFilterOptions::Preset(c.filter, gradient, radius);
  o->filter.require_stereo_support = c.stereo_support;
  o->filter.max_stereo_disagreement = c.stereo_agreement;
  o->depth = ParseDepthSource(c.depth);
  o->labels = ParseLabelSource(c.labels);
  GEOSEM_CHECK(o->depth == DepthSource::kNet || (c.stereo_agreement == 0 && o->check_stereo.empty()),
               "--stereo-agreement and --check-stereo judge network depth: they need --depth net");
  o->fuse_scores = !c.hard_labels;
  o->overlap = c.overlap;
  if (c.bayes) o->map.semantic_fusion = SemanticFusion::kBayesian;
  GEOSEM_CHECK(!uw.NeedsDepthSigma() || o->depth == DepthSource::kNet, "--weighting ", UncertaintyWeightingName(uw.mode),
               " weights the network's depth by its uncertainty: it needs --depth net");
  GEOSEM_CHECK(!uw.NeedsConfidence() || o->labels == LabelSource::kNet, "--weighting ", UncertaintyWeightingName(uw.mode),
               " weights the network's labels by their confidence: it needs --labels net");
  GEOSEM_CHECK(!uw.NeedsStereo() || o->depth == DepthSource::kNet, "--weighting stereo-distance weights the network's depth: it needs --depth net");
}

}  // namespace geosem::pipeline
