// RunExperiment: train what is missing (resumable), evaluate on the held-out scene, write a table.
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/core/timing.h"
#include "geosem/io/rdms.h"
#include "geosem/net/model_file.h"
#include "geosem/net/predictor.h"
#include "geosem/net/raw_depth.h"
#include "geosem/net/train.h"
#include "geosem/netexp/tables_2d.h"

namespace geosem::netexp {

namespace fs = std::filesystem;

void ExperimentOptions::Check() const {
  GEOSEM_CHECK(table == "table2" || table == "table3", "experiment must be table2 or table3, got '", table, "'");
  GEOSEM_CHECK(!train.empty(), "experiment ", table, " needs --train DIR (the training sequences)");
  GEOSEM_CHECK(!val.empty(), "experiment ", table, " needs --val DIR (the held-out scene)");
  GEOSEM_CHECK(!out.empty(), "experiment ", table, " needs --out DIR");
  GEOSEM_CHECK(!cams.empty(), "experiment needs at least one camera");
  budget.Check();
  GEOSEM_CHECK(max_steps >= 0, "max_steps must be >= 0");
}

namespace {

std::string Stamp(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return "";
  return std::to_string(st.st_size) + ":" + std::to_string(st.st_mtim.tv_sec) + "." + std::to_string(st.st_mtim.tv_nsec);
}

nlohmann::json ReadJson(const std::string& path) {
  try {
    return nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": corrupt JSON (" + e.what() + "); a killed run leaves none (files are written atomically): remove it");
  }
}

void WriteJson(const std::string& path, const nlohmann::json& j) {
  WriteFileAtomic(path, [&](std::ostream& os) { os << j.dump(1) << "\n"; });
}

net::ModelConfig SpecConfig(const MethodSpec& m, const Budget& b) {
  net::ModelConfig c;
  c.arch = m.arch;
  c.width = b.width;
  c.residual = m.residual;
  c.hole_prior = m.depth_input != "none";
  c.depth_input = m.depth_input;
  c.work_width = b.work_width;
  c.work_height = b.work_height;
  return c;
}

// The training settings of one model under the experiment's budget.
net::TrainOptions SpecTrainOptions(const MethodSpec& m, const ExperimentOptions& o, const std::string& model_path) {
  net::TrainOptions t;
  t.model = SpecConfig(m, o.budget);
  t.raw.method = m.depth_input == "none" ? "sgbm" : m.depth_input;
  t.model.stereo_config = m.depth_input == "none" ? "" : t.raw.ToString();
  t.data = o.train;
  t.cams = o.cams;
  t.epochs = o.budget.epochs;
  t.max_images = o.budget.images;
  t.batch = o.budget.batch;
  t.crop_width = o.budget.crop_width;
  t.crop_height = o.budget.crop_height;
  t.lr = o.lr;
  t.lr_min = o.lr_min;
  t.class_weights = o.class_weights;
  t.seed = o.seed;
  t.out = model_path;
  t.checkpoint_minutes = o.checkpoint_minutes;
  t.resume = true;
  t.threads = o.threads;
  t.progress = o.progress;
  t.max_steps = o.max_steps;
  return t;
}

struct Trained {
  bool complete = false;
  nlohmann::json train;
};

// Trains `m` unless its model file exists (then checks that it is the model the spec asks for).
Trained EnsureTrained(const MethodSpec& m, const ExperimentOptions& o, ExperimentSummary* summary, int index, int count) {
  const std::string dir = o.out + "/models";
  const std::string path = dir + "/" + m.name + ".pt", state_path = dir + "/" + m.name + ".state.json";
  const net::ModelConfig want = SpecConfig(m, o.budget);
  Trained t;
  nlohmann::json state = FileExists(state_path) ? ReadJson(state_path) : nlohmann::json::object();
  if (FileExists(path)) {
    const net::ModelFileInfo info = net::ReadModelFileInfo(path);
    GEOSEM_CHECK(info.config.SameArchitecture(want) && info.config.depth_input == want.depth_input &&
                     info.config.work_width == want.work_width && info.config.work_height == want.work_height,
                 path, ": is not the ", m.name, " model of this budget (it is a ", info.config.arch, " of width ",
                 info.config.width, " at ", info.config.work_width, "x", info.config.work_height,
                 "); remove it or use another --out");
    if (state.value("status", "") != "done") {  // killed between the model file and the state file
      state["status"] = "done";
      WriteJson(state_path, state);
    }
    if (o.progress)
      std::fprintf(stderr, "%s: [%d/%d] %s: already trained (%s), not retrained\n", o.table.c_str(), index, count,
                   m.name.c_str(), path.c_str());
    summary->skipped.push_back(m.name);
    t.complete = true;
    t.train = state.value("train", nlohmann::json::object());
    return t;
  }
  EnsureDirectory(dir);
  const net::TrainOptions to = SpecTrainOptions(m, o, path);
  const bool resuming = FileExists(path + ".ckpt");
  if (o.progress)
    std::fprintf(stderr, "%s: [%d/%d] %s (%s -> %s, %s): %s\n", o.table.c_str(), index, count, m.name.c_str(),
                 m.input.c_str(), m.output.c_str(), m.arch.c_str(), resuming ? "resuming from its checkpoint" : "training");
  state["status"] = "training";
  state["budget"] = o.budget.ToJson();
  state["model"] = nlohmann::json::parse(want.ToJson());
  WriteJson(state_path, state);
  const net::TrainResult r = net::Train(to);
  (resuming ? summary->resumed : summary->trained).push_back(m.name);
  nlohmann::json tr = state.value("train", nlohmann::json::object());
  tr["seconds"] = tr.value("seconds", 0.0) + r.train_seconds;
  tr["steps"] = r.steps;
  tr["images"] = r.num_images;
  tr["batch"] = o.budget.batch;
  if (r.steps > 0) tr["seconds_per_step_last_run"] = r.train_seconds / std::max<int64_t>(1, r.steps - tr.value("steps_before", int64_t(0)));
  tr["steps_before"] = r.steps;
  state["train"] = tr;
  if (!FileExists(path)) {  // stopped at max_steps (tests): the checkpoint holds the state
    WriteJson(state_path, state);
    return t;
  }
  state["status"] = "done";
  WriteJson(state_path, state);
  t.complete = true;
  t.train = tr;
  return t;
}

struct ValSequence {
  io::Sequence seq;
  std::vector<std::pair<int, int>> jobs;
};

}  // namespace

ExperimentSummary RunExperiment(const ExperimentOptions& o) {
  o.Check();
  ExperimentSummary summary;
  EnsureDirectory(o.out);
  // ---- The folder's setup: another budget, data or seed is refused, never silently retrained.
  nlohmann::json setup;
  setup["budget"] = o.budget.ToJson();
  setup["budget_text"] = o.budget.ToString();
  setup["train"] = o.train;
  setup["val"] = o.val;
  setup["cams"] = o.cams;
  setup["seed"] = o.seed;
  setup["class_weights"] = o.class_weights;
  setup["lr"] = {o.lr, o.lr_min};
  const std::string setup_path = o.out + "/experiment.json";
  if (FileExists(setup_path)) {
    const nlohmann::json old = ReadJson(setup_path);
    for (auto it = setup.begin(); it != setup.end(); ++it)
      GEOSEM_CHECK(old.contains(it.key()) && old[it.key()] == it.value(), setup_path, ": this folder holds results of other settings ('",
                   it.key(), "' was ", old.contains(it.key()) ? old[it.key()].dump() : "absent", ", now ", it.value().dump(),
                   "); use another --out or the same settings");
  } else {
    WriteJson(setup_path, setup);
  }
  const std::vector<MethodSpec> methods = o.table == "table2" ? Table2Methods() : Table3Methods();

  // ---- Training, one model at a time.
  std::map<std::string, nlohmann::json> train_info;
  int count = 0, index = 0;
  for (const auto& m : methods) count += !m.arch.empty();
  bool complete = true;
  for (const auto& m : methods) {
    if (m.arch.empty()) continue;
    const Trained t = EnsureTrained(m, o, &summary, ++index, count);
    if (!t.complete) {
      complete = false;
      break;
    }
    train_info[m.name] = t.train;
  }
  if (!complete) {
    if (o.progress) std::fprintf(stderr, "%s: stopped before the end (max steps); run again to resume\n", o.table.c_str());
    return summary;
  }

  // ---- Evaluation on the held-out scene (cached per model file).
  const std::string eval_dir = o.out + "/eval";
  EnsureDirectory(eval_dir);
  std::vector<MethodResult> results(methods.size());
  std::vector<std::string> stamps(methods.size());
  std::vector<size_t> to_evaluate;  // methods whose metrics are not cached yet
  for (size_t i = 0; i < methods.size(); ++i) {
    results[i].spec = methods[i];
    results[i].train = train_info.count(methods[i].name) ? train_info[methods[i].name] : nlohmann::json::object();
    stamps[i] = methods[i].arch.empty() ? "raw:" + net::RawDepthOptions{methods[i].depth_input}.ToString()
                                        : Stamp(o.out + "/models/" + methods[i].name + ".pt");
    const std::string p = eval_dir + "/" + methods[i].name + ".json";
    if (FileExists(p)) {
      const nlohmann::json j = ReadJson(p);
      // depth_state 2: eval::DepthEvaluator's state (earlier caches held netexp's own statistics).
      if (j.value("stamp", "") == stamps[i] && j.value("val", nlohmann::json()) == nlohmann::json(o.val) &&
          j.value("depth_state", 0) == 2) {
        MethodResult& r = results[i];
        r.has_depth = j.at("has_depth");
        r.has_semantics = j.at("has_semantics");
        r.frames = j.at("frames");
        if (r.has_depth) {
          r.own = eval::DepthEvaluator::FromStateJson(j.at("own"), DepthProtocol(false), p);
          r.filled = eval::DepthEvaluator::FromStateJson(j.at("filled"), DepthProtocol(true), p);
        }
        if (r.has_semantics) {
          const auto& c = j.at("confusion");
          for (int g = 0; g < r.confusion.num_ids(); ++g)
            for (int p2 = 0; p2 < r.confusion.num_ids(); ++p2)
              if (c[g][p2].get<uint64_t>()) r.confusion.Add(uint8_t(g), uint8_t(p2), c[g][p2].get<uint64_t>());
        }
        continue;
      }
    }
    to_evaluate.push_back(i);
  }
  if (!to_evaluate.empty()) {
    std::vector<ValSequence> val;
    size_t frames = 0;
    for (const auto& d : net::ExpandSequences(o.val)) {
      ValSequence v{io::Sequence::Open(d), {}};
      for (int k : o.cams) {
        const auto cams = v.seq.cameras();
        if (std::find(cams.begin(), cams.end(), k) == cams.end()) continue;
        for (int f : v.seq.frames(k)) {
          for (const char* suf : {io::kImageSuffix, io::kLabelSuffix, io::kDepthSuffix})
            GEOSEM_CHECK(v.seq.Has(k, f, suf), v.seq.Path(k, f, suf), ": missing (the held-out frames need image, labels and GT depth)");
          GEOSEM_CHECK(v.seq.Has(k + 1, f, io::kImageSuffix), v.seq.Path(k + 1, f, io::kImageSuffix),
                       ": missing (the right image of the stereo pair)");
          v.jobs.push_back({k, f});
        }
      }
      frames += v.jobs.size();
      val.push_back(std::move(v));
    }
    GEOSEM_CHECK(frames > 0, "--val: no held-out frame of the selected cameras");
    std::vector<std::unique_ptr<net::DepthSemanticsPredictor>> preds(methods.size());
    net::PredictorOptions po;
    po.threads = o.threads;
    for (size_t i : to_evaluate) {
      if (!methods[i].arch.empty())
        preds[i] = std::make_unique<net::DepthSemanticsPredictor>(
            net::DepthSemanticsPredictor::Load(o.out + "/models/" + methods[i].name + ".pt", po));
      results[i].has_depth = methods[i].arch.empty() || preds[i]->config().HasDepth();
      results[i].has_semantics = !methods[i].arch.empty() && preds[i]->config().HasSemantics();
    }
    if (o.progress) std::fprintf(stderr, "%s: evaluating %zu method(s) on %zu held-out frames\n", o.table.c_str(), to_evaluate.size(), frames);
    Progress progress(o.table + " eval", frames * to_evaluate.size(), "predictions", o.progress);
    for (const auto& v : val) {
      std::map<std::string, std::vector<DepthImage>> raws;
      for (size_t i : to_evaluate) {
        const std::string di = methods[i].depth_input;
        if (di != "none" && !raws.count(di)) {
          net::RawDepthOptions ro;
          ro.method = di;
          raws[di] = net::CachedRawDepth(v.seq, v.jobs, ro, false);
        }
      }
      for (size_t j = 0; j < v.jobs.size(); ++j) {
        const View view = v.seq.LoadView(v.jobs[j].first, v.jobs[j].second);
        for (size_t i : to_evaluate) {
          MethodResult& r = results[i];
          const std::string& di = methods[i].depth_input;
          const DepthImage& raw = di == "none" ? DepthImage() : raws[di][j];
          ++r.frames;
          if (methods[i].arch.empty()) {
            AddDepthFrame(raw, view.depth, view.labels, &r.own, &r.filled, v.seq.Path(view.cam, view.frame, "_dmap.bin"));
          } else {
            const net::Prediction p = preds[i]->Predict(view.rgb, raw);
            if (r.has_depth) AddDepthFrame(p.depth, view.depth, view.labels, &r.own, &r.filled, v.seq.Path(view.cam, view.frame, "_dmap.bin"));
            if (r.has_semantics) {
              LabelImage g = view.labels;
              for (auto& id : g.vec()) id = ClassTable::ToChallengeId(id);
              r.confusion.AddImages(g, p.labels, v.seq.Path(view.cam, view.frame, io::kLabelSuffix).c_str());
            }
          }
          progress.Advance();
        }
      }
    }
    progress.Finish();
    for (size_t i : to_evaluate) {
      const MethodResult& r = results[i];
      nlohmann::json j;
      j["stamp"] = stamps[i];
      j["val"] = o.val;
      j["depth_state"] = 2;
      j["has_depth"] = r.has_depth;
      j["has_semantics"] = r.has_semantics;
      j["frames"] = r.frames;
      if (r.has_depth) {
        j["own"] = r.own.StateJson();
        j["filled"] = r.filled.StateJson();
      }
      if (r.has_semantics) {
        nlohmann::json c = nlohmann::json::array();
        for (int g = 0; g < r.confusion.num_ids(); ++g) {
          nlohmann::json row = nlohmann::json::array();
          for (int p2 = 0; p2 < r.confusion.num_ids(); ++p2) row.push_back(r.confusion.at(g, p2));
          c.push_back(row);
        }
        j["confusion"] = c;
      }
      WriteJson(eval_dir + "/" + methods[i].name + ".json", j);
    }
  }

  // ---- Tables.
  const std::string stem = o.out + "/" + o.table;
  nlohmann::json t = o.table == "table2" ? Table2Json(results, setup) : Table3Json(results, setup);
  std::string md = o.table == "table2" ? Table2Markdown(t) : Table3Markdown(t);
  if (o.table == "table2") {
    const std::string note = WriteFig4(results, o.out);
    t["fig4"] = note;
    md += "\nFig. 4 (all GT-valid pixels, holes filled): fig4_error_cdf.dat, fig4_rms_by_distance.dat, fig4.gp; " + note + ".\n";
  }
  WriteJson(stem + ".json", t);
  WriteFileAtomic(stem + ".md", [&](std::ostream& os) { os << md; });
  summary.complete = true;
  summary.json_path = stem + ".json";
  summary.md_path = stem + ".md";
  return summary;
}

}  // namespace geosem::netexp
