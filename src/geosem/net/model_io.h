// Saving and loading geosem model files (internal to net/: uses LibTorch). Format: model_file.h.
#pragma once

#include <torch/torch.h>

#include <string>

#include "geosem/net/model.h"
#include "geosem/net/model_file.h"

namespace geosem::net {

// Writes the meta and the weights into `archive` (float16 weights when `half`).
void WriteModel(torch::serialize::OutputArchive& archive, const Net& net, const std::string& info_json, bool half);
// Builds a network from the archive's meta and loads its weights (converted to float32).
// `where` names the file in errors.
Net ReadModel(torch::serialize::InputArchive& archive, const std::string& where, ModelFileInfo* info = nullptr);

// Whole files, written atomically (temporary name, then rename).
void SaveModelFile(const std::string& path, const Net& net, const std::string& info_json, bool half = true);
Net LoadModelFile(const std::string& path, ModelFileInfo* info = nullptr);

// Copies every parameter and buffer of `src` into the same-named one of `dst` (same architecture).
void CopyWeights(const Net& src, const Net& dst);
// The same for a concrete module holder (MultiTaskNet).
template <class T>
void SaveModelFile(const std::string& path, torch::nn::ModuleHolder<T>& net, const std::string& info_json, bool half = true) {
  SaveModelFile(path, Net(net.ptr()), info_json, half);
}

// The first non-blank line of a LibTorch (c10) message: they carry a C++ backtrace after it, and
// some start with a newline.
std::string FirstLine(const std::string& message);

// Opens a LibTorch archive; throws geosem::Error naming the file when it is missing, truncated
// or not an archive.
void OpenArchive(torch::serialize::InputArchive& archive, const std::string& path);
// archive.save_to(path) through a temporary name.
void SaveArchiveAtomic(torch::serialize::OutputArchive& archive, const std::string& path);

}  // namespace geosem::net
