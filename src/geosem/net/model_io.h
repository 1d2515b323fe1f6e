// Saving and loading geosem model files (internal to net/: uses LibTorch). Format: model_file.h.
#pragma once

#include <torch/torch.h>

#include <string>

#include "geosem/net/model.h"
#include "geosem/net/model_file.h"

namespace geosem::net {

// Writes the meta and the weights into `archive` (float16 weights when `half`).
void WriteModel(torch::serialize::OutputArchive& archive, MultiTaskNet& net, const std::string& info_json, bool half);
// Builds a network from the archive's meta and loads its weights (converted to float32).
// `where` names the file in errors.
MultiTaskNet ReadModel(torch::serialize::InputArchive& archive, const std::string& where, ModelFileInfo* info = nullptr);

// Whole files, written atomically (temporary name, then rename).
void SaveModelFile(const std::string& path, MultiTaskNet& net, const std::string& info_json, bool half = true);
MultiTaskNet LoadModelFile(const std::string& path, ModelFileInfo* info = nullptr);

// Copies every parameter and buffer of `src` into the same-named one of `dst` (same architecture).
void CopyWeights(MultiTaskNet& src, MultiTaskNet& dst);

// Opens a LibTorch archive; throws geosem::Error naming the file when it is missing, truncated
// or not an archive.
void OpenArchive(torch::serialize::InputArchive& archive, const std::string& path);
// archive.save_to(path) through a temporary name.
void SaveArchiveAtomic(torch::serialize::OutputArchive& archive, const std::string& path);

}  // namespace geosem::net
