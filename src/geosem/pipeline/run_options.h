// The settings of `geosem run` that are not one MapperOptions field each (source names, the
// filter preset and the thresholds given over it, label and fusion choices, the depth range),
// resolved into MapperOptions in one place for every front end: the CLI (apps/geosem/cmd_run.cc)
// and the Python module's Pipeline (python/). The other settings are MapperOptions fields, set
// directly.
#pragma once

#include <optional>
#include <string>

#include "geosem/core/options.h"
#include "geosem/integrate/integrator.h"
#include "geosem/pipeline/mapper.h"

namespace geosem::pipeline {

struct RunChoices {
  std::string depth = DepthSourceName(PerceptionOptions().depth);     // --depth net|sgbm|elas|gt
  std::string labels = LabelSourceName(PerceptionOptions().labels);   // --labels net|gt|none
  std::string filter = "gradient";          // --filter none|gradient|erosion (DepthFilterOptions::Preset)
  std::optional<double> gradient;           // --gradient (not given: the preset's 0.05)
  std::optional<int> erosion_radius;        // --erosion-radius (not given: the preset's 2)
  bool stereo_support = false;              // --stereo-support
  double stereo_agreement = 0;              // --stereo-agreement (relative; 0 = off)
  bool hard_labels = false;                 // --hard-labels: fuse argmax labels, not probabilities
  bool bayes = false;                       // --bayes: Bayesian label fusion
  bool overlap = true;                      // not --no-overlap
  // --weighting: the range weighting (constant | inverse-square) and / or the uncertainty
  // weighting (uncertainty | uncertainty-depth | uncertainty-classes | stereo-distance | none;
  // semantic_mapper.h), comma-separated, e.g. "inverse-square,uncertainty". The default "auto" is
  // constant range weighting, and uncertainty-depth weighting when the depth and labels are the
  // network's and its model has the uncertainty head (the shipped default model does; an older
  // model runs as before), with the evidence threshold kUncertaintyMinWeight unless --min-weight
  // is given (min_weight_given).
  std::string weighting = "auto";
  bool min_weight_given = false;
  double min_range = IntegratorOptions().min_range;  // --range min,max (metres)
  double max_range = IntegratorOptions().max_range;
};

// The choices that are one value each, declared once (core/options.h) for geosem run's flags and
// the Python Pipeline's keywords: --depth, --labels, --filter, --stereo-support,
// --stereo-agreement, --hard-labels, --bayes, --weighting, bound to the fields of `c`.
OptionList RunChoiceOptions(RunChoices* c);

// A depth range: geosem::Error "--range expects 0 < min < max metres" otherwise.
void CheckRange(double min_range, double max_range);

// The range part of --weighting (constant unless inverse-square is named); geosem::Error naming
// --weighting for an unknown or repeated part.
DepthWeighting ParseWeighting(const std::string& name);
// Both parts of --weighting.
void ParseWeighting(const std::string& name, DepthWeighting* range, UncertaintyWeighting* uncertainty);

// Writes `c` into `o` (the fields it covers; the others are left as they are) after checking it:
// geosem::Error naming the flag (a threshold the chosen filter does not use, NaN, a negative
// gradient, an unknown source or preset, stereo checks without network depth, a bad range).
void ApplyRunChoices(const RunChoices& c, MapperOptions* o);

}  // namespace geosem::pipeline
