#include "geosem/net/model_file.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <new>
#include <nlohmann/json.hpp>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/io/json_number.h"
#include "geosem/net/archive_check.h"
#include "geosem/net/model_io.h"

namespace geosem::net {

namespace {
constexpr int kFormatVersion = 1;


std::string Key(std::string name) {
  for (char& c : name)
    if (c == '.') c = '_';
  return "w_" + name;
}
}  // namespace

void ModelConfig::Check() const {
  GEOSEM_CHECK(KnownArch(arch), "model arch must be multitask, unet, fusenet, fusenet-d or d3net, got '", arch, "'");
  GEOSEM_CHECK(width > 0 && width <= 4 && std::isfinite(width), "model width must be in (0, 4], got ", width);
  GEOSEM_CHECK(num_classes >= 2 && num_classes <= 64, "model num_classes must be in 2..64, got ", num_classes);
  GEOSEM_CHECK(work_width >= 16 && work_height >= 16 && work_width <= 4096 && work_height <= 4096,
               "model working resolution must be 16..4096 pixels per side, got ", work_width, "x", work_height);
  if (UsesDepthInput())
    GEOSEM_CHECK(depth_input == "sgbm" || depth_input == "elas" || depth_input == "gt", "model depth_input of ", arch,
                 " must be sgbm, elas or gt, got '", depth_input, "'");
  else
    GEOSEM_CHECK(depth_input == "none", "the ", arch, " model takes no depth input: depth_input must be none, got '",
                 depth_input, "'");
  GEOSEM_CHECK(arch != "d3net" || !residual, "the d3net model is monocular: it predicts depth outright (residual must be false)");
  GEOSEM_CHECK(!uncertainty || arch == "multitask", "the uncertainty head is built for the multitask model only, not ", arch);
  GEOSEM_CHECK(uncertainty_kernel == 1 || uncertainty_kernel == 3, "the uncertainty head's kernel must be 1 or 3, got ",
               uncertainty_kernel);
}

std::string ModelConfig::ToJson() const {
  nlohmann::json j;
  j["arch"] = arch;
  j["width"] = width;
  j["num_classes"] = num_classes;
  j["residual"] = residual;
  j["hole_prior"] = hole_prior;
  j["work_width"] = work_width;
  j["work_height"] = work_height;
  j["depth_input"] = depth_input;
  j["stereo_config"] = stereo_config;
  if (uncertainty) {  // absent in files without the head (older geosem reads them)
    j["uncertainty"] = true;
    j["uncertainty_kernel"] = uncertainty_kernel;
  }
  return j.dump();
}

ModelConfig ModelConfig::FromJson(const std::string& text, const std::string& where) {
  ModelConfig c;
  try {
    const auto j = nlohmann::json::parse(text);
    c.arch = j.at("arch").get<std::string>();
    c.width = j.at("width").get<double>();
    c.num_classes = io::JsonInteger<int>(j.at("num_classes"), "num_classes");
    c.residual = j.at("residual").get<bool>();
    c.hole_prior = j.value("hole_prior", false);
    c.work_width = io::JsonInteger<int>(j.at("work_width"), "work_width");
    c.work_height = io::JsonInteger<int>(j.at("work_height"), "work_height");
    c.depth_input = j.at("depth_input").get<std::string>();
    c.stereo_config = j.value("stereo_config", std::string());
    c.uncertainty = j.value("uncertainty", false);
    c.uncertainty_kernel = j.value("uncertainty_kernel", 3);
  } catch (const std::exception& e) {
    throw Error(where + ": bad model config (" + e.what() + ")");
  }
  try {
    c.Check();
  } catch (const Error& e) {
    throw Error(where + ": " + e.what());
  }
  return c;
}

void OpenArchive(torch::serialize::InputArchive& archive, const std::string& path) {
  RequireRegularFile(path, "model file");
  // Sizes and indices LibTorch would trust (a memo of billions of entries, a record of many GB).
  CheckTorchArchive(path);
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    throw Error(path + ": not a readable model file (corrupt or truncated LibTorch archive: " +
                FirstLine(e.what_without_backtrace()) + ")");
  } catch (const std::bad_alloc&) {
    // A corrupt archive can declare a record of many GB (found by fuzz_model).
    throw Error(path + ": not a readable model file (it declares a record too large to load: corrupt, or not a geosem model)");
  } catch (const std::exception& e) {
    throw Error(path + ": not a readable model file (" + FirstLine(e.what()) + ")");
  }
}

void SaveArchiveAtomic(torch::serialize::OutputArchive& archive, const std::string& path) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  try {
    archive.save_to(tmp);
  } catch (const c10::Error& e) {
    std::remove(tmp.c_str());
    throw Error(path + ": cannot write (" + FirstLine(e.what_without_backtrace()) + ")");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw Error(path + ": cannot write (" + ec.message() + ")");
  }
}

void WriteModel(torch::serialize::OutputArchive& archive, const Net& net, const std::string& info_json, bool half) {
  nlohmann::json meta;
  meta["format"] = "geosem-model";
  meta["version"] = kFormatVersion;
  meta["config"] = nlohmann::json::parse(net->config().ToJson());
  meta["info"] = info_json.empty() ? nlohmann::json::object() : nlohmann::json::parse(info_json);
  archive.write("geosem_meta", c10::IValue(meta.dump()));
  torch::NoGradGuard ng;
  auto put = [&](const std::string& name, const torch::Tensor& t, bool buffer) {
    torch::Tensor v = t.detach().to(torch::kCPU).contiguous();
    if (half && v.is_floating_point()) v = v.to(torch::kHalf);
    archive.write(Key(name), v, buffer);
  };
  for (const auto& p : net->named_parameters()) put(p.key(), p.value(), false);
  for (const auto& b : net->named_buffers()) put(b.key(), b.value(), true);
}

namespace {
ModelFileInfo ReadMeta(torch::serialize::InputArchive& archive, const std::string& where) {
  c10::IValue v;
  bool ok = false;
  try {
    ok = archive.try_read("geosem_meta", v) && v.isString();
  } catch (const c10::Error&) {
    ok = false;
  }
  GEOSEM_CHECK(ok, where, ": not a geosem model file (no geosem_meta record)");
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(v.toStringRef());
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": corrupt geosem_meta record (" + e.what() + ")");
  }
  GEOSEM_CHECK(meta.value("format", "") == "geosem-model", where, ": not a geosem model file (format '",
               meta.value("format", ""), "')");
  int version = 0;
  try {
    if (meta.contains("version")) version = io::JsonInteger<int>(meta["version"], "version");
  } catch (const std::exception& e) {
    throw Error(where + ": corrupt geosem_meta record (" + e.what() + ")");
  }
  GEOSEM_CHECK(version == kFormatVersion, where, ": model file version ", version, ", this geosem reads version ",
               kFormatVersion);
  ModelFileInfo info;
  GEOSEM_CHECK(meta.contains("config"), where, ": model file has no config");
  info.config = ModelConfig::FromJson(meta["config"].dump(), where);
  info.info_json = meta.contains("info") ? meta["info"].dump() : "{}";
  return info;
}
}  // namespace

Net ReadModel(torch::serialize::InputArchive& archive, const std::string& where, ModelFileInfo* info_out) {
  const ModelFileInfo info = ReadMeta(archive, where);
  Net net = MakeNet(info.config);
  torch::NoGradGuard ng;
  auto get = [&](const std::string& name, torch::Tensor& dst, bool buffer) {
    torch::Tensor t;
    bool ok = false;
    try {
      ok = archive.try_read(Key(name), t, buffer);
    } catch (const c10::Error& e) {
      throw Error(where + ": corrupt weight '" + name + "' (" + FirstLine(e.what_without_backtrace()) + ")");
    }
    GEOSEM_CHECK(ok && t.defined(), where, ": weight '", name, "' missing (the file is not a ", info.config.arch,
                 " model of width ", info.config.width, " with ", info.config.num_classes, " classes)");
    GEOSEM_CHECK(t.sizes() == dst.sizes(), where, ": weight '", name, "' has shape ", t.sizes(), ", the ",
                 info.config.arch, " model of width ", info.config.width, " with ", info.config.num_classes,
                 " classes needs ", dst.sizes());
    dst.copy_(t.to(dst.dtype()));
  };
  for (auto& p : net->named_parameters()) get(p.key(), p.value(), false);
  for (auto& b : net->named_buffers()) get(b.key(), b.value(), true);
  if (info_out) *info_out = info;
  return net;
}

void SaveModelFile(const std::string& path, const Net& net, const std::string& info_json, bool half) {
  torch::serialize::OutputArchive archive;
  WriteModel(archive, net, info_json, half);
  SaveArchiveAtomic(archive, path);
}

namespace {
// A training checkpoint holds a model archive under "model": accept it where a model is asked for.
bool CheckpointModel(torch::serialize::InputArchive& archive, torch::serialize::InputArchive* model) {
  c10::IValue meta;
  try {
    if (archive.try_read("geosem_meta", meta)) return false;
    return archive.try_read("model", *model);
  } catch (const c10::Error&) {
    return false;
  }
}
}  // namespace

Net LoadModelFile(const std::string& path, ModelFileInfo* info) {
  torch::serialize::InputArchive archive, model;
  OpenArchive(archive, path);
  if (CheckpointModel(archive, &model)) return ReadModel(model, path + " (checkpoint)", info);
  return ReadModel(archive, path, info);
}

ModelFileInfo ReadModelFileInfo(const std::string& path) {
  torch::serialize::InputArchive archive, model;
  OpenArchive(archive, path);
  if (CheckpointModel(archive, &model)) return ReadMeta(model, path + " (checkpoint)");
  return ReadMeta(archive, path);
}

void CopyWeights(const Net& src, const Net& dst) {
  torch::NoGradGuard ng;
  auto p = dst->named_parameters();
  for (auto& q : src->named_parameters()) p[q.key()].copy_(q.value());
  auto b = dst->named_buffers();
  for (auto& q : src->named_buffers()) b[q.key()].copy_(q.value());
}

std::string FirstLine(const std::string& s) {
  size_t b = 0;
  while (b < s.size()) {
    const size_t e = std::min(s.find('\n', b), s.size());
    if (s.find_first_not_of(" \t\r", b) < e) return s.substr(b, e - b);
    b = e + 1;
  }
  return "LibTorch gives no reason";
}

WeightDiff DiffModelFiles(const std::string& a, const std::string& b) {
  ModelFileInfo ia, ib;
  const Net na = LoadModelFile(a, &ia);
  const Net nb = LoadModelFile(b, &ib);
  GEOSEM_CHECK(ia.config.SameArchitecture(ib.config), "--diff: ", a, " is a ", ia.config.arch, " of width ", ia.config.width,
               " with ", ia.config.num_classes, " classes, ", b, " a ", ib.config.arch, " of width ", ib.config.width, " with ",
               ib.config.num_classes, " classes (residual ", ia.config.residual, "/", ib.config.residual, ", hole prior ",
               ia.config.hole_prior, "/", ib.config.hole_prior, "): not the same architecture");
  WeightDiff d;
  double sq_diff = 0, sq_norm = 0;
  auto compare = [&](const torch::OrderedDict<std::string, torch::Tensor>& ta,
                     const torch::OrderedDict<std::string, torch::Tensor>& tb) {
    for (const auto& kv : ta) {
      const torch::Tensor* other = tb.find(kv.key());
      GEOSEM_CHECK(other != nullptr && other->sizes() == kv.value().sizes(), "--diff: ", b, " has no tensor '", kv.key(),
                   "' of the shape ", a, " has");
      const torch::Tensor x = kv.value().to(torch::kDouble), y = other->to(torch::kDouble);
      const double diff = x.numel() ? (x - y).abs().max().item<double>() : 0.0;
      const double scale = x.numel() ? x.abs().max().item<double>() : 0.0;
      const double rel = diff == 0 ? 0.0 : diff / std::max(scale, 1e-30);
      d.max_abs = std::max(d.max_abs, diff);
      sq_diff += (x - y).pow(2).sum().item<double>();
      sq_norm += x.pow(2).sum().item<double>();
      if (rel > d.max_rel || d.worst.empty()) {
        d.max_rel = std::max(d.max_rel, rel);
        d.worst = kv.key();
      }
      ++d.tensors;
    }
  };
  torch::NoGradGuard ng;
  compare(na->named_parameters(), nb->named_parameters());
  compare(na->named_buffers(), nb->named_buffers());
  d.rel_rms = sq_norm > 0 ? std::sqrt(sq_diff / sq_norm) : 0.0;
  return d;
}

int64_t NetworkMacs(const std::string& path, int width, int height) {
  ModelFileInfo info;
  const Net net = LoadModelFile(path, &info);
  if (width <= 0 || height <= 0) {
    width = info.config.work_width;
    height = info.config.work_height;
  }
  return CountMacs(net, width, height);
}

void RewriteWorkingResolution(const std::string& in, int width, int height, const std::string& out) {
  ModelFileInfo info;
  Net src = LoadModelFile(in, &info);
  ModelConfig c = info.config;
  c.work_width = width;
  c.work_height = height;
  c.Check();
  Net dst = MakeNet(c);
  CopyWeights(src, dst);
  nlohmann::json extra = nlohmann::json::parse(info.info_json);
  extra["working_resolution_changed"] = {{"from", {info.config.work_width, info.config.work_height}},
                                         {"to", {width, height}}};
  SaveModelFile(out, dst, extra.dump(), true);
}

std::string DefaultModelPath() {
  std::vector<std::string> tried;
  if (const char* env = std::getenv("GEOSEM_MODEL"); env && *env) {
    RequireRegularFile(env, "model file (from $GEOSEM_MODEL)");
    return env;
  }
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (auto dir = exe.parent_path(); !dir.empty() && dir != dir.root_path(); dir = dir.parent_path())
      for (const char* name : {kShippedModelName, kShippedBaseModelName}) {
        const auto p = dir / "models" / name;
        tried.push_back(p.string());
        if (std::filesystem::is_regular_file(p)) return p.string();
      }
  }
#ifdef GEOSEM_SOURCE_DIR
  for (const char* name : {kShippedModelName, kShippedBaseModelName}) {
    const std::string p = std::string(GEOSEM_SOURCE_DIR) + "/models/" + name;
    tried.push_back(p);
    if (std::filesystem::is_regular_file(p)) return p;
  }
#endif
  std::string list;
  for (const auto& t : tried) list += (list.empty() ? "" : ", ") + t;
  throw Error("no shipped model found (looked at " + list + "); pass --model FILE or set GEOSEM_MODEL");
}

}  // namespace geosem::net
