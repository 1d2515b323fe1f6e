// Small helpers shared by the cmd_*.cc files.
#pragma once

#include <CLI/CLI.hpp>
#include <algorithm>
#include <map>
#include <type_traits>
#include <variant>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "geosem/core/error.h"
#include "geosem/core/options.h"
#include "geosem/core/output_guard.h"
#include "geosem/integrate/integrator.h"
#include "geosem/io/rdms.h"
#include "geosem/io/run_folder.h"
#include "geosem/pipeline/run_options.h"

namespace geosem::cli {

// Throws geosem::Error "<flag> lists <what> <v> twice ..." when `values` repeats one.
inline void RequireDistinct(const std::vector<int>& values, const std::string& flag, const char* what) {
  for (size_t i = 0; i < values.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      GEOSEM_CHECK(values[j] != values[i], flag, " lists ", what, " ", values[i], " twice: each ", what,
                   " is used once");
}

// Parses "0,2,4" into camera indices. An empty string gives an empty list; an item that is not a
// non-negative integer, or a camera listed twice, throws geosem::Error "<command>: --cams expects ...", or "--cams expects
// ..." when `command` is empty (main.cc already prefixes "geosem <command>: error: ").
inline std::vector<int> ParseCamList(const std::string& s, const std::string& command) {
  std::vector<int> out;
  if (s.empty()) return out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t pos = 0;
    int v = -1;
    try {
      v = std::stoi(item, &pos);
    } catch (const std::exception&) {
      pos = 0;
    }
    GEOSEM_CHECK(pos == item.size() && !item.empty() && v >= 0, command, command.empty() ? "" : ": ",
                 "--cams expects comma-separated camera indices, got '", s, "'");
    out.push_back(v);
  }
  RequireDistinct(out, command.empty() ? "--cams" : command + ": --cams", "camera");
  return out;
}

// The left cameras of `seq`'s stereo pairs selected by a --cams list ("" = every pair's left
// camera). Throws geosem::Error for an odd index, a pair the sequence lacks, or no pair at all.
// Without --cams every camera of the sequence is implied: a vcam_k folder whose partner (vcam_k+1
// of an even k, vcam_k-1 of an odd k) is missing is an error unless `skip_bad` (--skip-bad-frames),
// which leaves that camera out with a note on stderr.
inline std::vector<int> SelectLeftCams(const io::Sequence& seq, const std::string& cams_flag, bool skip_bad = false) {
  std::vector<int> cams;
  const auto pairs = seq.StereoPairs();
  if (cams_flag.empty()) {
    for (const auto& p : pairs) cams.push_back(p.first);
    const std::vector<int> all = seq.cameras();
    for (int k : all) {
      const int partner = k % 2 == 0 ? k + 1 : k - 1;
      if (std::binary_search(all.begin(), all.end(), partner)) continue;
      const std::string msg = seq.dir() + "/vcam_" + std::to_string(k) + ": its stereo partner vcam_" +
                              std::to_string(partner) + " is missing";
      GEOSEM_CHECK(skip_bad, msg, "; pass --skip-bad-frames to go on without this camera, or --cams to choose pairs");
      std::fprintf(stderr, "geosem: %s: left out (--skip-bad-frames)\n", msg.c_str());
    }
  } else {
    cams = ParseCamList(cams_flag, "");
    GEOSEM_CHECK(!cams.empty(), "--cams is empty");
    for (int k : cams) {
      GEOSEM_CHECK(k % 2 == 0, "--cams lists left cameras (even indices), got ", k);
      bool found = false;
      for (const auto& p : pairs) found |= p.first == k;
      GEOSEM_CHECK(found, seq.dir(), ": stereo pair (vcam_", k, ", vcam_", k + 1, ") is not in the sequence");
    }
  }
  GEOSEM_CHECK(!cams.empty(), seq.dir(), ": no stereo pair (vcam_2i with vcam_2i+1)");
  return cams;
}

// The (left camera, frame) pairs of `cams` in `seq`, in order. Every selected camera must have
// every frame (rig position) of the sequence, and every left image its right image: a camera
// without frames, or a missing image, is a damaged sequence and an error naming it, never a
// frame skipped silently. With `skip_bad` (--skip-bad-frames) such frames are left out, each
// named on stderr.
inline std::vector<std::pair<int, int>> StereoFrames(const io::Sequence& seq, const std::vector<int>& cams,
                                                     bool skip_bad = false) {
  std::vector<std::pair<int, int>> out;
  const std::vector<int> all = seq.frames();
  const char* how = "; pass --skip-bad-frames to go on without it";
  for (int k : cams) {
    const std::vector<int> fk = seq.frames(k);
    for (int f : all) {
      std::string problem;
      if (!std::binary_search(fk.begin(), fk.end(), f) || !seq.Has(k, f, io::kImageSuffix))
        problem = seq.Path(k, f, io::kImageSuffix) + ": missing (rig position " + std::to_string(f) +
                  " has images of other cameras" + (fk.empty() ? "; vcam_" + std::to_string(k) + " has no frames)" : ")");
      else if (!seq.Has(k + 1, f, io::kImageSuffix))
        problem = seq.Path(k + 1, f, io::kImageSuffix) + ": missing (the right image of " +
                  seq.Path(k, f, io::kImageSuffix) + ")";
      if (problem.empty()) {
        out.emplace_back(k, f);
        continue;
      }
      GEOSEM_CHECK(skip_bad, problem, how);
      std::fprintf(stderr, "geosem: skipped %s\n", problem.c_str());
    }
  }
  return out;
}

// "0,2,4": the cameras a summary line names.
inline std::string CamListString(const std::vector<int>& cams) {
  std::string s;
  for (int k : cams) s += (s.empty() ? "" : ",") + std::to_string(k);
  return s;
}

// `--weighting constant|inverse-square` (fuse, run); throws geosem::Error naming the flag.
// The flags of settings declared in the library (core/options.h): one CLI11 option per setting,
// its default the field's value now. Returns each flag's option (count() > 0: given).
// `only`: just these flags of the list (empty: all).
inline std::map<std::string, CLI::Option*> AddFlags(CLI::App& app, const OptionList& list,
                                                    const std::vector<std::string>& only = {}) {
  std::map<std::string, CLI::Option*> out;
  for (const OptionSpec& s : list.specs())
    if (only.empty() || std::find(only.begin(), only.end(), s.flag) != only.end())
      out[s.flag] = std::visit(
        [&](auto* field) -> CLI::Option* {
          using T = std::remove_pointer_t<decltype(field)>;
          if constexpr (std::is_same_v<T, bool>) return app.add_flag(s.flag, *field, s.help);
          else return app.add_option(s.flag, *field, s.help)->capture_default_str();
        },
        s.field);
  return out;
}

// run's and fuse's --min-weight: not given, it is relaxed on short sequences (SemanticMapperOptions::adapt_min_weight).
inline OptionList WithAdaptiveMinWeight(OptionList list) {
  return list.AppendHelp("--min-weight",
                         " (not given: relaxed on short sequences that see too few voxels this often, with a warning)");
}

// A list default as the flag takes it ("0.5,5"): the help shows the struct's own value.
template <typename T>
std::string ListDefault(const std::vector<T>& v) {
  std::ostringstream os;
  for (size_t i = 0; i < v.size(); ++i) os << (i ? "," : "") << v[i];
  return os.str();
}

// The depth range default, from the integrator's.
inline std::vector<double> DefaultRange() { return {IntegratorOptions().min_range, IntegratorOptions().max_range}; }


// Option validators with plain messages ("must be > 0, got -3"; CLI11's own print the range up
// to the largest double). `bound` is "> 0" or ">= 0".
inline CLI::Validator NumberAtLeast(bool strict) {
  const std::string bound = strict ? "> 0" : ">= 0";
  return CLI::Validator(
      [strict, bound](std::string& v) -> std::string {
        double x = 0;
        size_t pos = 0;
        try {
          x = std::stod(v, &pos);
        } catch (const std::exception&) {
          pos = 0;
        }
        if (pos == 0 || pos != v.size()) return "expects a number " + bound + ", got '" + v + "'";
        return (strict ? x > 0 : x >= 0) ? std::string() : "must be " + bound + ", got " + v;
      },
      bound);
}
inline CLI::Validator Positive() { return NumberAtLeast(true); }
inline CLI::Validator NonNegative() { return NumberAtLeast(false); }

// The largest network working or crop size a flag accepts (each side): 4096 pixels, about 70x the
// shipped model's 240x180 in pixels (a 4096x4096 frame needs several GB of activations).
inline constexpr int kMaxWorkSide = 4096;

// Parses "320x240" into width and height (both in 8..kMaxWorkSide); throws geosem::Error naming `flag`.
inline void ParseSize(const std::string& s, const char* flag, int* w, int* h) {
  const auto x = s.find('x');
  bool ok = x != std::string::npos;
  try {
    if (ok) {
      size_t p1 = 0, p2 = 0;
      *w = std::stoi(s.substr(0, x), &p1);
      *h = std::stoi(s.substr(x + 1), &p2);
      ok = p1 == x && p2 == s.size() - x - 1 && *w >= 1 && *h >= 1;
    }
  } catch (const std::exception&) {
    ok = false;
  }
  GEOSEM_CHECK(ok, flag, " expects WIDTHxHEIGHT, e.g. 320x240, got '", s, "'");
  GEOSEM_CHECK(*w >= 8 && *h >= 8 && *w <= kMaxWorkSide && *h <= kMaxWorkSide, flag, " ", s,
               ": each side must be 8 to ", kMaxWorkSide, " pixels (the network's working resolution, e.g. 240x180)");
}

// `eval depth` / `eval semantics`: the prediction folder must be a finished run, the GT sequence
// verified when geosem wrote it; the default report is an annex of the prediction run
// (io::WriteRunFolderAnnex), an explicit --json must lie outside both inputs.
inline void GuardPredictionEval(const std::string& pred, const std::string& sequence, const std::string& json) {
  OutputGuard guard;
  guard.InputFolder(sequence, "--sequence");
  if (!json.empty()) {
    guard.InputFolder(pred, "--pred");
    guard.OutputFile(json, "--json");
  }
  guard.Check();
  if (!json.empty()) io::CheckAnnexable(json);
  io::VerifyRunFolder(pred, "--pred");
  io::VerifyIfGeosemFolder(sequence, "--sequence");
}

}  // namespace geosem::cli
