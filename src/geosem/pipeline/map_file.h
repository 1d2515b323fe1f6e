// What a saved map file carries besides its voxels (map/map_io.h format 2 metadata), written by
// every mapper that saves one (geosem run, geosem fuse, the Python module's Mapper.save) and read
// by every one that continues one (geosem run --map-in, Mapper.load).
//
// The map file holds the map as fused, before the evidence filter, so that it can be continued,
// merged (geosem map merge) and re-meshed at another threshold (geosem map mesh). Its metadata
// records what continuing needs (truncation, range, weighting, weight cap, class table) and
// where it came from: one provenance entry per run that integrated into it (sequence, frames,
// cameras, sources, command, time).
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "geosem/integrate/integrator.h"
#include "geosem/map/tsdf_map.h"
#include "geosem/pipeline/semantic_mapper.h"

namespace geosem::pipeline {

// What one run adds to a map's provenance.
struct MapInput {
  MapInput() = default;
  MapInput(std::string sequence_, std::vector<std::pair<int, int>> jobs_, std::string depth_, std::string labels_)
      : sequence(std::move(sequence_)), jobs(std::move(jobs_)), depth(std::move(depth_)), labels(std::move(labels_)) {}
  std::string sequence;                   // folder as given ("" when frames came from elsewhere)
  std::vector<std::pair<int, int>> jobs;  // (camera, frame) fused, in order
  std::string depth, labels;              // sources
  std::string command;                    // the command line (or "python: geosem.Mapper")
  std::string version;                    // geosem's version
  size_t inputs = 0;                      // depth maps fused when `jobs` is empty (a caller's loop)
  // How the observations were weighted by the network's uncertainty (--weighting's second part,
  // --sigma-ref): recorded in this run's provenance entry, since a continued map may be fused on
  // by a run that weights otherwise.
  UncertaintyWeightOptions uncertainty;
  MapInput& WithUncertainty(const UncertaintyWeightOptions& u) {
    uncertainty = u;
    return *this;
  }
};

// The metadata JSON of a map written now: the fusion settings, and `previous`'s provenance (the
// metadata of a continued map, "" for none) followed by this run's entry. `mesh_min_weight` >= 0:
// the evidence threshold the run's mesh used.
std::string MapMetadata(const TsdfMap& map, const IntegratorOptions& integrate, const MapInput& in,
                        const std::string& previous = "", double mesh_min_weight = -1);

// The fusion settings a map's metadata records (each absent when the metadata does not say:
// maps of format 1, or metadata written by something else). Throws geosem::Error naming `where`
// for a field of the wrong type.
struct MapFusionSettings {
  std::optional<double> truncation_m;
  std::optional<std::pair<double, double>> range_m;
  std::optional<DepthWeighting> weighting;
  std::optional<double> weight_ref_depth_m;
  std::optional<double> max_weight;
};
MapFusionSettings ReadMapFusionSettings(const std::string& metadata, const std::string& where);

// The settings a map continues with (geosem run --map-in, Mapper.load): its voxel size and
// semantic fusion, and the truncation, range, weighting and weight cap its metadata records,
// written into `o`. A setting the caller chose itself (`given`) that differs from the map's is
// a geosem::Error naming `where`, the flag and both values: one map, one set of fusion settings.
// semantic_fusion: the caller chose o->map.semantic_fusion (--bayes); it is kept, and
// SemanticMapper::StartFrom refuses a map fused the other way, naming both.
struct GivenFusionSettings {
  bool voxel = false, trunc = false, range = false, weighting = false, max_weight = false, ref_depth = false;
  bool semantic_fusion = false;
};
void ApplyMapSettings(const TsdfMap& map, const std::string& metadata, const std::string& where,
                      const GivenFusionSettings& given, SemanticMapperOptions* o);

}  // namespace geosem::pipeline
