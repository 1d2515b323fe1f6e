#include "geosem/netexp/tables_2d.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/depth_fill.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/io/rdms.h"
#include "geosem/net/model_file.h"
#include "geosem/net/predictor.h"
#include "geosem/net/raw_depth.h"
#include "geosem/net/train.h"

namespace geosem::netexp {

namespace fs = std::filesystem;

// ---------------------------------------------------------------- budget

void Budget::Check() const {
  GEOSEM_CHECK(epochs >= 1, "--budget epochs must be >= 1, got ", epochs);
  GEOSEM_CHECK(images >= 0, "--budget images must be >= 0 (0 = all), got ", images);
  GEOSEM_CHECK(work_width >= 16 && work_height >= 16, "--budget size must be at least 16x16, got ", work_width, "x",
               work_height);
  GEOSEM_CHECK(crop_width >= 16 && crop_height >= 16 && crop_width <= work_width && crop_height <= work_height,
               "--budget crop ", crop_width, "x", crop_height, " must be at least 16x16 and fit the size ", work_width, "x",
               work_height);
  GEOSEM_CHECK(width > 0 && width <= 4, "--budget width must be in (0, 4], got ", width);
  GEOSEM_CHECK(batch >= 1, "--budget batch must be >= 1, got ", batch);
}

namespace {
void ParseWxH(const std::string& v, const std::string& key, int* w, int* h) {
  const auto x = v.find('x');
  try {
    GEOSEM_CHECK(x != std::string::npos, "");
    size_t a = 0, b = 0;
    *w = std::stoi(v.substr(0, x), &a);
    *h = std::stoi(v.substr(x + 1), &b);
    GEOSEM_CHECK(a == x && b == v.size() - x - 1, "");
  } catch (const std::exception&) {
    Fail("--budget ", key, "='", v, "': expected WxH, e.g. 160x120");
  }
}
}  // namespace

Budget Budget::Parse(const std::string& text) {
  Budget b;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    GEOSEM_CHECK(eq != std::string::npos, "--budget '", item, "': expected key=value (keys: epochs, images, size, crop, width, batch)");
    const std::string k = item.substr(0, eq), v = item.substr(eq + 1);
    try {
      if (k == "epochs") b.epochs = std::stoi(v);
      else if (k == "images") b.images = std::stoi(v);
      else if (k == "width") b.width = std::stod(v);
      else if (k == "batch") b.batch = std::stoi(v);
      else if (k == "size") ParseWxH(v, k, &b.work_width, &b.work_height);
      else if (k == "crop") ParseWxH(v, k, &b.crop_width, &b.crop_height);
      else Fail("--budget: unknown key '", k, "' (keys: epochs, images, size, crop, width, batch)");
    } catch (const std::invalid_argument&) {
      Fail("--budget ", k, "='", v, "': not a number");
    } catch (const std::out_of_range&) {
      Fail("--budget ", k, "='", v, "': out of range");
    }
  }
  b.Check();
  return b;
}

std::string Budget::ToString() const {
  char buf[256];
  std::snprintf(buf, sizeof buf, "epochs=%d,images=%d,size=%dx%d,crop=%dx%d,width=%g,batch=%d", epochs, images, work_width,
                work_height, crop_width, crop_height, width, batch);
  return buf;
}

nlohmann::json Budget::ToJson() const {
  return {{"epochs", epochs}, {"images", images}, {"size", {work_width, work_height}}, {"crop", {crop_width, crop_height}},
          {"width", width}, {"batch", batch}};
}

// ---------------------------------------------------------------- methods

std::vector<MethodSpec> Table2Methods() {
  return {
      {"sgbm", "SGBM (raw)", "RGBx2", "D", "", "sgbm", true},
      {"elas", "ELAS (raw)", "RGBx2", "D", "", "elas", true},
      {"d3net", "D3-Net mono", "RGB", "D", "d3net", "none", false},
      {"fusenet_d", "FuseNet-D", "RGB+D_SGBM", "D", "fusenet-d", "sgbm", true},
      {"multitask_sgbm", "Multi-task", "RGB+D_SGBM", "D+S", "multitask", "sgbm", true},
      {"multitask_elas", "Multi-task", "RGB+D_ELAS", "D+S", "multitask", "elas", true},
      {"multitask_sgbm_nonres", "Multi-task, non-residual depth head", "RGB+D_SGBM", "D+S", "multitask", "sgbm", false},
  };
}

std::vector<MethodSpec> Table3Methods() {
  return {
      {"unet", "U-Net", "RGB", "S", "unet", "none", true},
      {"fusenet", "FuseNet", "RGB+D_SGBM", "S", "fusenet", "sgbm", true},
      {"multitask_sgbm", "Multi-task", "RGB+D_SGBM", "D+S", "multitask", "sgbm", true},
      {"multitask_elas", "Multi-task", "RGB+D_ELAS", "D+S", "multitask", "elas", true},
  };
}

// ---------------------------------------------------------------- depth statistics

eval::DepthMetricsOptions DepthProtocol(bool filled) {
  eval::DepthMetricsOptions o = eval::DepthMetricsOptions::SurfaceProtocol(filled);
  o.error_histogram_bin_m = 0.01;  // Fig. 4: |error| < t for t = 0 .. 3 m in 5 cm steps
  o.error_histogram_bins = 300;
  return o;
}

void AddDepthFrame(const DepthImage& pred, const DepthImage& gt, const LabelImage& labels, eval::DepthEvaluator* own,
                   eval::DepthEvaluator* filled, const std::string& where) {
  own->Add(pred, gt, where, &labels);
  filled->Add(pred, gt, where, &labels);
}

// ---------------------------------------------------------------- writers

namespace {
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

std::string Fmt(const nlohmann::json& v, const char* f) {
  if (v.is_null()) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v.get<double>());
  return buf;
}

nlohmann::json DepthProtocolJson(const eval::DepthEvaluator& e) {
  const eval::DepthMetrics s = e.Result();
  return {{"rel", Num(s.abs_rel)}, {"rms_m", Num(s.rms_m)}, {"delta_1_25", Num(s.delta_1_25)}, {"density", Num(s.density)},
          {"evaluated_pixels", s.evaluated}};
}
}  // namespace

nlohmann::json Table2Json(const std::vector<MethodResult>& rows, const nlohmann::json& setup) {
  nlohmann::json t;
  t["table"] = "2";
  t["setup"] = setup;
  t["protocol"] = "GT-valid pixels of classes 1-8 with GT depth in 0.5-10 m, pooled over all frames; "
                  "own_pixels: over each method's own predicted pixels (density = their share); "
                  "hole_filled: every GT-valid pixel, the method's holes filled by the KITTI devkit's background interpolation";
  nlohmann::json r = nlohmann::json::array();
  for (const auto& m : rows) {
    if (!m.has_depth) continue;
    r.push_back({{"name", m.spec.name}, {"method", m.spec.label}, {"input", m.spec.input}, {"output", m.spec.output},
                 {"frames", m.frames}, {"own_pixels", DepthProtocolJson(m.own)}, {"hole_filled", DepthProtocolJson(m.filled)},
                 {"train", m.train}});
  }
  t["rows"] = r;
  return t;
}

std::string Table2Markdown(const nlohmann::json& t) {
  std::ostringstream os;
  os << "# Table 2: depth on the held-out scene\n\n" << t.value("protocol", "") << ".\n\n";
  if (t.contains("setup") && t["setup"].contains("budget_text"))
    os << "Budget (every trained model): `" << t["setup"]["budget_text"].get<std::string>() << "`.\n\n";
  os << "| method | input | output | rel | RMS (m) | δ < 1.25 | density | rel (filled) | RMS (filled, m) | δ < 1.25 (filled) |\n";
  os << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const auto& r : t["rows"]) {
    const auto& a = r["own_pixels"];
    const auto& b = r["hole_filled"];
    os << "| " << r["method"].get<std::string>() << " | " << r["input"].get<std::string>() << " | "
       << r["output"].get<std::string>() << " | " << Fmt(a["rel"], "%.4f") << " | " << Fmt(a["rms_m"], "%.3f") << " | "
       << Fmt(a["delta_1_25"], "%.4f") << " | " << Fmt(a["density"], "%.3f") << " | " << Fmt(b["rel"], "%.4f") << " | "
       << Fmt(b["rms_m"], "%.3f") << " | " << Fmt(b["delta_1_25"], "%.4f") << " |\n";
  }
  return os.str();
}

nlohmann::json Table3Json(const std::vector<MethodResult>& rows, const nlohmann::json& setup) {
  nlohmann::json t;
  t["table"] = "3";
  t["setup"] = setup;
  t["protocol"] = "every labelled pixel (GT not Unknown) of the held-out frames at full resolution; mIoU over classes 1-8 "
                  "(and 1-9 with Background); per-class IoU of classes 1-9";
  nlohmann::json r = nlohmann::json::array();
  double best = -1;
  const MethodResult* best_m = nullptr;
  for (const auto& m : rows) {
    if (!m.has_semantics) continue;
    const auto s = m.confusion.Scores();
    const double miou = eval::MeanIouOver(s, ClassTable::SurfaceIds());
    nlohmann::json pc = nlohmann::json::object();
    for (const auto& c : s.per_class) pc[ClassTable::Name(c.id)] = Num(c.iou);
    r.push_back({{"name", m.spec.name}, {"method", m.spec.label}, {"input", m.spec.input}, {"output", m.spec.output},
                 {"frames", m.frames}, {"overall_accuracy", Num(s.overall_accuracy)}, {"mean_accuracy", Num(s.mean_accuracy)},
                 {"miou_1_8", Num(miou)}, {"miou_1_9", Num(eval::MeanIouOver(s, ClassTable::FusedIds()))}, {"iou", pc},
                 {"train", m.train}});
    if (std::isfinite(miou) && miou > best) best = miou, best_m = &m;
  }
  t["rows"] = r;
  if (best_m) {
    nlohmann::json c;
    c["name"] = best_m->spec.name;
    c["method"] = best_m->spec.label + " (" + best_m->spec.input + ")";
    c["ids"] = ClassTable::FusedIds();
    nlohmann::json counts = nlohmann::json::array();
    for (uint8_t g : ClassTable::FusedIds()) {
      nlohmann::json row = nlohmann::json::array();
      for (int p = 0; p < best_m->confusion.num_ids(); ++p) row.push_back(best_m->confusion.at(g, p));
      counts.push_back(row);
    }
    c["counts"] = counts;  // rows: GT ids 1..9; columns: predicted ids 0..9
    t["best_confusion"] = c;
  }
  return t;
}

std::string Table3Markdown(const nlohmann::json& t) {
  std::ostringstream os;
  os << "# Table 3: semantics on the held-out scene\n\n" << t.value("protocol", "") << ".\n\n";
  if (t.contains("setup") && t["setup"].contains("budget_text"))
    os << "Budget (every trained model): `" << t["setup"]["budget_text"].get<std::string>() << "`.\n\n";
  os << "| method | input | output | OA | mean acc. | mIoU (1-8) | mIoU (1-9) |";
  const auto ids = ClassTable::FusedIds();
  for (uint8_t id : ids) os << " " << ClassTable::Name(id) << " |";
  os << "\n| --- | --- | --- | --- | --- | --- | --- |";
  for (size_t i = 0; i < ids.size(); ++i) os << " --- |";
  os << "\n";
  for (const auto& r : t["rows"]) {
    os << "| " << r["method"].get<std::string>() << " | " << r["input"].get<std::string>() << " | "
       << r["output"].get<std::string>() << " | " << Fmt(r["overall_accuracy"], "%.4f") << " | "
       << Fmt(r["mean_accuracy"], "%.4f") << " | " << Fmt(r["miou_1_8"], "%.4f") << " | " << Fmt(r["miou_1_9"], "%.4f") << " |";
    for (uint8_t id : ids) {
      const std::string n = ClassTable::Name(id);
      os << " " << (r["iou"].contains(n) ? Fmt(r["iou"][n], "%.3f") : std::string("-")) << " |";
    }
    os << "\n";
  }
  if (t.contains("best_confusion")) {
    const auto& c = t["best_confusion"];
    os << "\n## Confusion matrix of the best model (mIoU 1-8): " << c["method"].get<std::string>()
       << "\n\nRows: GT class; columns: predicted class; each row in % of its GT pixels.\n\n| GT \\ predicted |";
    for (uint8_t id : ids) os << " " << ClassTable::Name(id) << " |";
    os << "\n| --- |";
    for (size_t i = 0; i < ids.size(); ++i) os << " --- |";
    os << "\n";
    for (size_t g = 0; g < ids.size(); ++g) {
      const auto& row = c["counts"][g];
      uint64_t n = 0;
      for (const auto& v : row) n += v.get<uint64_t>();
      os << "| " << ClassTable::Name(ids[g]) << " |";
      for (uint8_t p : ids) {
        char buf[32];
        std::snprintf(buf, sizeof buf, " %.1f |", n ? 100.0 * row[p].get<uint64_t>() / n : 0.0);
        os << buf;
      }
      os << "\n";
    }
  }
  return os.str();
}

std::string WriteFig4(const std::vector<MethodResult>& rows, const std::string& dir) {
  std::vector<const MethodResult*> m;
  for (const auto& r : rows)
    if (r.has_depth) m.push_back(&r);
  auto title = [](const MethodResult* r) {
    std::string s = r->spec.label + " (" + r->spec.input + ")";
    for (char& c : s)
      if (c == '"') c = '\'';
    return s;
  };
  WriteFileAtomic(dir + "/fig4_error_cdf.dat", [&](std::ostream& os) {
    os << "# fraction of GT-valid pixels (classes 1-8, 0.5-10 m; holes filled by background interpolation) with "
          "|depth error| < t\n# t_m";
    for (auto* r : m) os << " " << r->spec.name;
    os << "\n";
    std::vector<eval::DepthMetrics> filled;
    for (auto* r : m) filled.push_back(r->filled.Result());
    for (int i = 0; i <= 60; ++i) {
      const double t = i * 0.05;
      os << t;
      for (const auto& f : filled) os << " " << f.FractionUnder(t);
      os << "\n";
    }
  });
  WriteFileAtomic(dir + "/fig4_rms_by_distance.dat", [&](std::ostream& os) {
    os << "# RMS depth error (m) per 1 m GT-distance bin (same pixels); bin [k, k+1) m (first bin from 0.5 m)\n# centre_m";
    for (auto* r : m) os << " " << r->spec.name;
    os << "\n";
    for (int k = 0; k < 10; ++k) {
      os << (k == 0 ? 0.75 : k + 0.5);
      for (auto* r : m) {
        const double v = r->filled.Result().bin_rms_m[k];
        os << " " << (std::isfinite(v) ? std::to_string(v) : std::string("NaN"));
      }
      os << "\n";
    }
  });
  WriteFileAtomic(dir + "/fig4.gp", [&](std::ostream& os) {
    os << "# gnuplot fig4.gp (run in this folder): the paper's Fig. 4 from the .dat files\n"
          "set terminal pngcairo size 800,560 noenhanced\nset datafile missing 'NaN'\nset key bottom right\nset grid\n"
          "set output 'fig4_error_cdf.png'\nset xlabel 'depth error threshold (m)'\nset ylabel 'fraction of pixels with error below'\n"
          "set yrange [0:1]\nplot ";
    for (size_t i = 0; i < m.size(); ++i)
      os << (i ? ", \\\n     " : "") << "'fig4_error_cdf.dat' using 1:" << i + 2 << " with lines lw 2 title \"" << title(m[i]) << "\"";
    os << "\nset output 'fig4_rms_by_distance.png'\nset key top left\nset xlabel 'GT distance (m)'\nset ylabel 'RMS (m)'\n"
          "set yrange [0:*]\nset xrange [0:10]\nplot ";
    for (size_t i = 0; i < m.size(); ++i)
      os << (i ? ", \\\n     " : "") << "'fig4_rms_by_distance.dat' using 1:" << i + 2 << " with linespoints lw 2 title \""
         << title(m[i]) << "\"";
    os << "\n";
  });
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0)
    return "gnuplot not found: wrote fig4_*.dat and fig4.gp, no PNG (run `gnuplot fig4.gp` there)";
  const std::string cmd = "cd '" + dir + "' && gnuplot fig4.gp 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) {
    // pngcairo may be missing: fall back to the plain png terminal.
    const std::string cmd2 = "cd '" + dir + "' && sed 's/pngcairo/png/' fig4.gp | gnuplot 2>/dev/null";
    if (std::system(cmd2.c_str()) != 0) return "gnuplot failed: wrote fig4_*.dat and fig4.gp, no PNG";
  }
  return "fig4_error_cdf.png, fig4_rms_by_distance.png (gnuplot)";
}

}  // namespace geosem::netexp
