#include "geosem/core/output_guard.h"

#include <filesystem>

#include "geosem/core/error.h"

namespace geosem {
namespace fs = std::filesystem;

std::string ResolvePath(const std::string& path) {
  std::error_code ec;
  fs::path abs = fs::absolute(path.empty() ? fs::path(".") : fs::path(path), ec);
  if (ec) return path;
  fs::path canon = fs::weakly_canonical(abs, ec);
  if (ec) return abs.lexically_normal().string();
  std::string s = canon.lexically_normal().string();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

bool PathIsInside(const std::string& inner, const std::string& outer) {
  if (inner == outer) return true;
  if (outer == "/") return true;
  return inner.size() > outer.size() && inner.compare(0, outer.size(), outer) == 0 && inner[outer.size()] == '/';
}

void OutputGuard::InputFile(const std::string& path, const std::string& what) {
  inputs_.push_back({path, ResolvePath(path), what, false});
}
void OutputGuard::InputFolder(const std::string& path, const std::string& what) {
  inputs_.push_back({path, ResolvePath(path), what, true});
}
void OutputGuard::OutputFile(const std::string& path, const std::string& what) {
  outputs_.push_back({path, ResolvePath(path), what, false});
}
void OutputGuard::OutputFolder(const std::string& path, const std::string& what) {
  outputs_.push_back({path, ResolvePath(path), what, true});
}

void OutputGuard::Check() const {
  for (const Entry& out : outputs_) {
    for (const Entry& in : inputs_) {
      if (out.resolved == in.resolved)
        Fail(out.what, " ", out.path, " is the input ", in.what, " ", in.path,
             ": it would be overwritten; choose another output path");
      if (in.folder && PathIsInside(out.resolved, in.resolved))
        Fail(out.what, " ", out.path, " lies inside the input ", in.what, " ", in.path,
             ": writing there would change the input; choose an output outside it");
    }
  }
  for (size_t i = 0; i < outputs_.size(); ++i)
    for (size_t j = i + 1; j < outputs_.size(); ++j) {
      const Entry& a = outputs_[i];
      const Entry& b = outputs_[j];
      if (a.resolved == b.resolved)
        Fail(a.what, " ", a.path, " and ", b.what, " ", b.path,
             " are the same file: one output would overwrite the other");
    }
}

}  // namespace geosem
