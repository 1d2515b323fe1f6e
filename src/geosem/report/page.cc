#include "geosem/report/page.h"
#include "geosem/report/page_template.h"
#include "geosem/map/map_io.h"
#include "geosem/maptools/map_tools.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <optional>
#include <functional>
#include <set>
#include <sstream>
#include <string>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/timing.h"
#include "geosem/eval/mesh_metrics.h"
#include "geosem/io/ply.h"
#include "geosem/io/png.h"
#include "geosem/io/run_layout.h"
#include "geosem/io/rdms.h"
#include "geosem/report/images.h"
#include "geosem/stereo/visualize.h"

namespace geosem::report {

namespace fs = std::filesystem;
using nlohmann::json;

void ReportOptions::Check() const {
  GEOSEM_CHECK(!out.empty(), "report: --out must name a folder");
  GEOSEM_CHECK(sample_frames >= 0 && sample_frames <= 50, "report: --frames must be in 0..50, got ", sample_frames);
  GEOSEM_CHECK(top_down_width >= 64 && top_down_width <= 8192, "report: top-down width must be in 64..8192, got ",
               top_down_width);
  GEOSEM_CHECK(depth_error_max_m > 0, "report: depth error scale must be > 0 m");
  GEOSEM_CHECK(viewer_js.empty() || FileExists(viewer_js), viewer_js, ": viewer bundle does not exist");
  viewer.Check();
}

std::string HtmlEscape(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&#39;"; break;
      default: o += c;
    }
  }
  return o;
}

namespace {

std::string Fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"};

std::string Hex(const Rgb8& c) {
  char b[8];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", c.r, c.g, c.b);
  return b;
}

// ---- SVG charts ---------------------------------------------------------------------------

struct Series {
  std::string name;
  std::vector<double> x, y;  // NaN y: gap
  std::vector<std::string> point_labels;
  bool markers = false;
  bool line = true;
};
struct ChartOptions {
  std::string title, xlabel, ylabel;
  bool log_x = false;
  std::optional<double> ymin, ymax;
};

std::vector<double> NiceTicks(double lo, double hi, int n) {
  std::vector<double> t;
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / n, mag = std::pow(10, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) { step = m * mag; break; }
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 ? 0 : v);
  return t;
}

std::string SvgChart(const std::vector<Series>& series, const ChartOptions& o) {
  const double W = 540, H = 330, L = 62, R = 14, T = 28, B = 46;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const Series& s : series)
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]) || (o.log_x && s.x[i] <= 0)) continue;
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]), y0 = std::min(y0, s.y[i]), y1 = std::max(y1, s.y[i]);
    }
  if (!std::isfinite(x0)) return "<p class=\"missing\">" + HtmlEscape(o.title) + ": no data points.</p>";
  if (o.ymin) y0 = *o.ymin;
  if (o.ymax) y1 = *o.ymax;
  if (y1 <= y0) y1 = y0 + 1;
  if (x1 <= x0) x1 = x0 + 1;
  if (!o.ymin) y0 -= 0.05 * (y1 - y0);
  auto fx = [&](double x) {
    const double t = o.log_x ? (std::log10(x) - std::log10(x0)) / (std::log10(x1) - std::log10(x0)) : (x - x0) / (x1 - x0);
    return L + t * (W - L - R);
  };
  auto fy = [&](double y) { return T + (1 - (y - y0) / (y1 - y0)) * (H - T - B); };
  std::ostringstream s;
  s << "<svg class=\"chart\" viewBox=\"0 0 " << W << " " << H << "\" width=\"" << W << "\" height=\"" << H
    << "\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"11\">";
  s << "<text x=\"" << W / 2 << "\" y=\"16\" text-anchor=\"middle\" font-weight=\"bold\" font-size=\"13\">"
    << HtmlEscape(o.title) << "</text>";
  s << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << W - L - R << "\" height=\"" << H - T - B
    << "\" fill=\"none\" stroke=\"#999\"/>";
  std::vector<double> xt;
  if (o.log_x) {
    for (int e = static_cast<int>(std::floor(std::log10(x0))); e <= static_cast<int>(std::ceil(std::log10(x1))); ++e)
      for (double m : {1.0, 2.0, 5.0}) {
        const double v = m * std::pow(10, e);
        if (v >= x0 * 0.999 && v <= x1 * 1.001) xt.push_back(v);
      }
  } else {
    xt = NiceTicks(x0, x1, 6);
  }
  for (double v : xt)
    s << "<line x1=\"" << fx(v) << "\" x2=\"" << fx(v) << "\" y1=\"" << T << "\" y2=\"" << H - B
      << "\" stroke=\"#eee\"/><text x=\"" << fx(v) << "\" y=\"" << H - B + 14 << "\" text-anchor=\"middle\">"
      << Fmt("%g", v) << "</text>";
  for (double v : NiceTicks(y0, y1, 5))
    s << "<line x1=\"" << L << "\" x2=\"" << W - R << "\" y1=\"" << fy(v) << "\" y2=\"" << fy(v)
      << "\" stroke=\"#eee\"/><text x=\"" << L - 5 << "\" y=\"" << fy(v) + 4 << "\" text-anchor=\"end\">"
      << Fmt("%g", v) << "</text>";
  s << "<text x=\"" << (L + W - R) / 2 << "\" y=\"" << H - 8 << "\" text-anchor=\"middle\">" << HtmlEscape(o.xlabel)
    << "</text>";
  s << "<text transform=\"translate(14," << (T + H - B) / 2 << ") rotate(-90)\" text-anchor=\"middle\">"
    << HtmlEscape(o.ylabel) << "</text>";
  for (size_t k = 0; k < series.size(); ++k) {
    const Series& sr = series[k];
    const char* col = kPalette[k % 8];
    std::string path;
    bool pen = false;
    for (size_t i = 0; i < sr.x.size() && i < sr.y.size(); ++i) {
      if (!std::isfinite(sr.y[i]) || !std::isfinite(sr.x[i]) || (o.log_x && sr.x[i] <= 0)) { pen = false; continue; }
      path += (pen ? " L" : " M") + Fmt("%.1f", fx(sr.x[i])) + "," + Fmt("%.1f", fy(sr.y[i]));
      pen = true;
    }
    if (sr.line && !path.empty())
      s << "<path d=\"" << path << "\" fill=\"none\" stroke=\"" << col << "\" stroke-width=\"1.8\"/>";
    if (sr.markers)
      for (size_t i = 0; i < sr.x.size() && i < sr.y.size(); ++i) {
        if (!std::isfinite(sr.y[i]) || !std::isfinite(sr.x[i])) continue;
        s << "<circle cx=\"" << fx(sr.x[i]) << "\" cy=\"" << fy(sr.y[i]) << "\" r=\"3\" fill=\"" << col << "\">";
        if (i < sr.point_labels.size()) s << "<title>" << HtmlEscape(sr.point_labels[i]) << "</title>";
        s << "</circle>";
        if (i < sr.point_labels.size())
          s << "<text x=\"" << fx(sr.x[i]) + 4 << "\" y=\"" << fy(sr.y[i]) - 4 << "\" font-size=\"9\" fill=\"" << col
            << "\">" << HtmlEscape(sr.point_labels[i]) << "</text>";
      }
    s << "<rect x=\"" << L + 8 << "\" y=\"" << T + 8 + 14 * k << "\" width=\"10\" height=\"10\" fill=\"" << col
      << "\"/><text x=\"" << L + 22 << "\" y=\"" << T + 17 + 14 * k << "\">" << HtmlEscape(sr.name) << "</text>";
  }
  s << "</svg>";
  return s.str();
}

// Per-frame stacked bars of the stage lists (StageLists: load, stereo, net, filter, integrate,
// mesh, ...) with frame_ms (and frame_interval_ms) drawn over them as lines. Empty without
// stage lists.
std::string StackedTimings(const json& t, const std::string& prefix) {
  const std::vector<std::string> stages = StageLists(t);
  if (stages.empty()) return "";
  size_t n = 0;
  for (const auto& k : stages) n = std::max(n, t[k].size());
  auto at = [&](const std::string& k, size_t i) {
    return t.contains(k) && t[k].is_array() && i < t[k].size() && t[k][i].is_number() ? t[k][i].get<double>() : 0.0;
  };
  std::vector<std::string> lines;
  for (const char* k : {"frame_ms", "frame_interval_ms"})
    if (t.contains(k) && t[k].is_array() && !t[k].empty()) lines.push_back(k);
  double top = 0;
  for (size_t i = 0; i < n; ++i) {
    double sum = 0;
    for (const auto& k : stages) sum += at(k, i);
    top = std::max(top, sum);
    for (const auto& k : lines) top = std::max(top, at(k, i));
  }
  if (!(top > 0)) return "";
  const double W = 540, H = 330, L = 62, R = 14, T = 28, B = 46;
  const double bw = (W - L - R) / n;
  auto fy = [&](double y) { return T + (1 - y / top) * (H - T - B); };
  std::ostringstream s;
  s << "<svg class=\"chart stacked\" viewBox=\"0 0 " << W << " " << H << "\" width=\"" << W << "\" height=\"" << H
    << "\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"11\">";
  s << "<text x=\"" << W / 2 << "\" y=\"16\" text-anchor=\"middle\" font-weight=\"bold\" font-size=\"13\">"
    << HtmlEscape(prefix + "Per-frame stage times (stacked)") << "</text>";
  for (double v : NiceTicks(0, top, 5))
    s << "<line x1=\"" << L << "\" x2=\"" << W - R << "\" y1=\"" << fy(v) << "\" y2=\"" << fy(v)
      << "\" stroke=\"#eee\"/><text x=\"" << L - 5 << "\" y=\"" << fy(v) + 4 << "\" text-anchor=\"end\">" << Fmt("%g", v)
      << "</text>";
  for (size_t i = 0; i < n; ++i) {
    double base = 0;
    for (size_t k = 0; k < stages.size(); ++k) {
      const double v = at(stages[k], i);
      if (v <= 0) continue;
      s << "<rect x=\"" << Fmt("%.1f", L + i * bw) << "\" y=\"" << Fmt("%.1f", fy(base + v)) << "\" width=\""
        << Fmt("%.2f", std::max(0.5, bw * 0.85)) << "\" height=\"" << Fmt("%.2f", fy(base) - fy(base + v))
        << "\" fill=\"" << kPalette[k % 8] << "\"><title>pair " << i << " " << HtmlEscape(stages[k]) << " "
        << Fmt("%.1f", v) << " ms</title></rect>";
      base += v;
    }
  }
  const char* line_col[] = {"#000", "#777"};
  for (size_t li = 0; li < lines.size(); ++li) {
    std::string path;
    for (size_t i = 0; i < t[lines[li]].size() && i < n; ++i)
      path += (i ? " L" : "M") + Fmt("%.1f", L + (i + 0.425) * bw) + "," + Fmt("%.1f", fy(at(lines[li], i)));
    s << "<path d=\"" << path << "\" fill=\"none\" stroke=\"" << line_col[li] << "\" stroke-width=\"1.5\""
      << (li ? " stroke-dasharray=\"4 3\"" : "") << "/>";
  }
  s << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << W - L - R << "\" height=\"" << H - T - B
    << "\" fill=\"none\" stroke=\"#999\"/>";
  for (double v : NiceTicks(0, static_cast<double>(n - 1), 6))
    s << "<text x=\"" << Fmt("%.1f", L + (v + 0.425) * bw) << "\" y=\"" << H - B + 14 << "\" text-anchor=\"middle\">"
      << Fmt("%g", v) << "</text>";
  s << "<text x=\"" << (L + W - R) / 2 << "\" y=\"" << H - 8 << "\" text-anchor=\"middle\">stereo pair</text>";
  s << "<text transform=\"translate(14," << (T + H - B) / 2 << ") rotate(-90)\" text-anchor=\"middle\">ms</text>";
  size_t row = 0;
  s << "<rect x=\"" << W - R - 122 << "\" y=\"" << T + 3 << "\" width=\"118\" height=\""
    << 13 * (stages.size() + lines.size()) + 5 << "\" fill=\"#fff\" fill-opacity=\"0.85\" stroke=\"#ccc\"/>";
  for (size_t k = 0; k < stages.size(); ++k, ++row)
    s << "<rect x=\"" << W - R - 118 << "\" y=\"" << T + 6 + 13 * row << "\" width=\"10\" height=\"10\" fill=\""
      << kPalette[k % 8] << "\"/><text x=\"" << W - R - 104 << "\" y=\"" << T + 15 + 13 * row << "\">"
      << HtmlEscape(stages[k]) << "</text>";
  for (size_t li = 0; li < lines.size(); ++li, ++row)
    s << "<line x1=\"" << W - R - 118 << "\" x2=\"" << W - R - 108 << "\" y1=\"" << T + 11 + 13 * row << "\" y2=\""
      << T + 11 + 13 * row << "\" stroke=\"" << line_col[li] << "\" stroke-width=\"2\"/><text x=\"" << W - R - 104
      << "\" y=\"" << T + 15 + 13 * row << "\">" << HtmlEscape(lines[li]) << "</text>";
  s << "</svg>";
  return s.str();
}

std::vector<double> Numbers(const json& a) {
  std::vector<double> v;
  if (!a.is_array()) return v;
  for (const json& e : a) v.push_back(e.is_number() ? e.get<double>() : NAN);
  return v;
}

// ---- page parts ---------------------------------------------------------------------------

// The page's skeleton with its {{name}} slots filled, in one pass over the template (a value
// that holds "{{" is inserted as it is). A slot without a value, or a value without a slot, is a
// bug in page.html or here.
std::string FillTemplate(const std::string& tpl, const std::map<std::string, std::string>& slots) {
  std::string out;
  std::set<std::string> used;
  size_t at = 0;
  for (size_t open; (open = tpl.find("{{", at)) != std::string::npos;) {
    const size_t close = tpl.find("}}", open);
    GEOSEM_CHECK(close != std::string::npos, "report page template (web/src/page.html): unclosed {{ at ", open);
    const std::string name = tpl.substr(open + 2, close - open - 2);
    const auto it = slots.find(name);
    GEOSEM_CHECK(it != slots.end(), "report page template (web/src/page.html): no value for slot {{", name, "}}");
    out.append(tpl, at, open - at).append(it->second);
    used.insert(name);
    at = close + 2;
  }
  out.append(tpl, at, std::string::npos);
  for (const auto& [name, value] : slots)
    GEOSEM_CHECK(used.count(name), "report page template (web/src/page.html): no slot {{", name, "}}");
  return out;
}

struct RunAssets {
  std::optional<ViewerMesh> viewer;
  std::string data_js;  // relative path
  std::string top_down_png;
  std::string confidence_png;  // top-down fused confidence (mesh.ply's `confidence`), when present
  float confidence_max = 0;    // the weight shown red (the 95th percentile)
  std::vector<std::string> ply_files;
  // The whole-garden view from the run's saved map (map.gstsdf): the top-down class raster, the
  // GT cloud's on the same grid, and what `geosem map info` says.
  std::string raster_png, gt_raster_png;
  std::optional<maptools::MapSummary> map_info;
  double raster_resolution = 0;
  size_t provenance_runs = 0;
};

std::string Cell(const std::optional<double>& v, const std::string& f) {
  return v && std::isfinite(*v) ? Fmt(f.c_str(), *v) : "&ndash;";
}

std::string MetricTables(const std::vector<std::vector<MetricSection>>& per_run, const std::vector<LoadedRun>& runs) {
  std::ostringstream h;
  const size_t nsec = per_run[0].size();
  for (size_t s = 0; s < nsec; ++s) {
    const MetricSection& first = per_run[0][s];
    h << "<section id=\"" << first.id << "\"><h2>" << HtmlEscape(first.title) << "</h2>";
    // Row names in first-seen order over all runs.
    std::vector<std::string> names;
    std::map<std::string, MetricRow> proto;
    for (const auto& sections : per_run)
      for (const MetricRow& r : sections[s].rows)
        if (proto.emplace(r.name, r).second) names.push_back(r.name);
    for (size_t k = 0; k < runs.size(); ++k)
      if (!per_run[k][s].missing.empty())
        h << "<p class=\"missing\">" << (runs.size() > 1 ? HtmlEscape(runs[k].name) + ": " : "") << "missing &mdash; "
          << HtmlEscape(per_run[k][s].missing) << "</p>";
    if (names.empty()) {
      h << "</section>";
      continue;
    }
    h << "<table class=\"metrics\"><tr><th>metric</th>";
    for (const auto& r : runs) h << "<th>" << HtmlEscape(r.name) << "</th>";
    for (size_t k = 1; k < runs.size(); ++k) h << "<th>" << HtmlEscape(runs[k].name) << " &minus; " << HtmlEscape(runs[0].name) << "</th>";
    h << "</tr>";
    for (const std::string& n : names) {
      const MetricRow& p = proto[n];
      h << "<tr><td>" << HtmlEscape(n) << "</td>";
      std::vector<std::optional<double>> vals;
      for (const auto& sections : per_run) {
        std::optional<double> v;
        for (const MetricRow& r : sections[s].rows)
          if (r.name == n) v = r.value;
        vals.push_back(v);
        h << "<td>" << Cell(v, p.format) << "</td>";
      }
      for (size_t k = 1; k < vals.size(); ++k) {
        if (vals[k] && vals[0] && std::isfinite(*vals[k]) && std::isfinite(*vals[0])) {
          const double d = *vals[k] - *vals[0];
          const bool better = p.higher_is_better ? d > 0 : d < 0;
          h << "<td class=\"" << (d == 0 ? "" : better ? "better" : "worse") << "\">" << (d > 0 ? "+" : "")
            << Fmt(p.format.c_str(), d) << "</td>";
        } else {
          h << "<td>&ndash;</td>";
        }
      }
      h << "</tr>";
    }
    h << "</table>";
    for (size_t k = 0; k < runs.size(); ++k)
      for (const std::string& note : per_run[k][s].notes)
        h << "<p style=\"font-size:12px\">" << (runs.size() > 1 ? HtmlEscape(runs[k].name) + ": " : "")
          << HtmlEscape(note) << "</p>";
    h << "</section>";
  }
  return h.str();
}

std::string ConfusionTable(const json& cm, const std::string& title) {
  if (!cm.is_array() || cm.empty()) return "";
  std::ostringstream h;
  h << "<h3>" << HtmlEscape(title) << "</h3><table class=\"confusion\"><tr><th>GT \\ predicted</th>";
  const size_t n = cm.size();
  std::vector<size_t> used;
  for (size_t i = 0; i < n; ++i) {
    double row = 0, col = 0;
    for (size_t j = 0; j < n; ++j) row += cm[i][j].get<double>(), col += cm[j][i].get<double>();
    if (row > 0 || col > 0) used.push_back(i);
  }
  for (size_t j : used) h << "<th>" << HtmlEscape(ClassTable::Name(static_cast<uint8_t>(j))) << "</th>";
  h << "</tr>";
  for (size_t i : used) {
    double row = 0;
    for (size_t j = 0; j < n; ++j) row += cm[i][j].get<double>();
    h << "<tr><td>" << HtmlEscape(ClassTable::Name(static_cast<uint8_t>(i))) << "</td>";
    for (size_t j : used) {
      const double f = row > 0 ? cm[i][j].get<double>() / row : 0;
      const int shade = static_cast<int>(255 - 200 * f);
      h << "<td class=\"cm\" style=\"background:rgb(" << shade << "," << shade << ",255)\" title=\""
        << Fmt("%.0f", cm[i][j].get<double>()) << " points\">" << (row > 0 ? Fmt("%.2f", f) : "") << "</td>";
    }
    h << "</tr>";
  }
  h << "</table><p style=\"font-size:12px\">Rows normalised (each GT class sums to 1); hover a cell for its count.</p>";
  return h.str();
}

void WritePng(const std::string& out, const std::string& rel, const ImageRgb& img, ReportSummary* sum) {
  io::WritePngRgb(out + "/" + rel, img);
  sum->written.push_back(rel);
}

std::string FramePanels(const LoadedRun& r, int index, const ReportOptions& o, ReportSummary* sum) {
  std::ostringstream h;
  if (r.frames_dir.empty()) return "<p class=\"missing\">" + HtmlEscape(r.name) + ": no prediction frames.</p>";
  std::optional<io::Sequence> seq;
  if (!r.sequence.empty()) seq = io::Sequence::Open(r.sequence);
  const auto frames = SampleFrames(r.frames_dir, o.sample_frames);
  if (frames.empty()) return "<p class=\"missing\">" + HtmlEscape(r.name) + ": the frames folder has no frames.</p>";
  h << "<h3>" << HtmlEscape(r.name) << "</h3>";
  if (!seq) h << "<p class=\"missing\">No sequence: RGB, GT labels and depth error are not shown.</p>";
  for (const auto& [cam, frame] : frames) {
    const std::string stem = "img/run" + std::to_string(index) + "_" + io::FrameStem(cam, frame);
    int w = 0, hgt = 0;
    if (seq && seq->Has(cam, frame, io::kImageSuffix)) io::ReadPngSize(seq->Path(cam, frame, io::kImageSuffix), &w, &hgt);
    const std::string sem = io::FramePath(r.frames_dir, cam, frame, io::kPredLabelSuffix);
    if (w == 0 && FileExists(sem)) io::ReadPngSize(sem, &w, &hgt);
    h << "<div class=\"frames\"><div class=\"panel\" style=\"writing-mode:vertical-rl\">" << io::FrameStem(cam, frame)
      << "</div>";
    auto panel = [&](const std::string& suffix, const std::string& caption, const ImageRgb& img) {
      WritePng(o.out, stem + suffix, img, sum);
      h << "<div class=\"panel\"><img src=\"" << stem + suffix << "\" alt=\"" << HtmlEscape(caption) << "\">"
        << HtmlEscape(caption) << "</div>";
    };
    if (seq && seq->Has(cam, frame, io::kImageSuffix)) panel("_rgb.png", "RGB", io::ReadPngRgb(seq->Path(cam, frame, io::kImageSuffix)));
    if (seq && seq->Has(cam, frame, io::kLabelSuffix)) {
      LabelImage l = io::ReadLabelPng(seq->Path(cam, frame, io::kLabelSuffix));
      for (auto& v : l.vec()) v = ClassTable::ToChallengeId(v);
      panel("_gt_labels.png", "GT labels", ColorizeLabels(l));
    }
    if (FileExists(sem)) panel("_pred_labels.png", "predicted labels", ColorizeLabels(io::ReadLabelPng(sem)));
    std::optional<DepthImage> gt, refined;
    if (w > 0) {
      if (seq && seq->Has(cam, frame, io::kDepthSuffix)) gt = io::ReadDmap(seq->Path(cam, frame, io::kDepthSuffix), w, hgt);
      const std::string raw = io::FramePath(r.frames_dir, cam, frame, "_raw_dmap.bin");
      if (FileExists(raw)) panel("_raw_depth.png", "raw depth", stereo::ColorizeDepth(io::ReadDmap(raw, w, hgt, io::DepthRole::kPrediction), 0.5f, 10.f));
      const std::string ref = io::FramePath(r.frames_dir, cam, frame, io::kDepthSuffix);
      if (FileExists(ref)) {
        refined = io::ReadDmap(ref, w, hgt, io::DepthRole::kPrediction);
        panel("_refined_depth.png", "refined depth", stereo::ColorizeDepth(*refined, 0.5f, 10.f));
      }
      if (gt && refined)
        panel("_depth_error.png", "|refined - GT| 0.." + Fmt("%.2f", o.depth_error_max_m) + " m",
              DepthErrorImage(*refined, *gt, o.depth_error_max_m));
      // geosem run: the depth after the filters, i.e. what was fused into the map.
      const std::string fused = io::FramePath(r.frames_dir, cam, frame, "_fused_dmap.bin");
      if (FileExists(fused)) {
        const DepthImage f = io::ReadDmap(fused, w, hgt, io::DepthRole::kPrediction);
        panel("_fused_depth.png", "fused depth (after filters)", stereo::ColorizeDepth(f, 0.5f, 10.f));
        if (gt)
          panel("_fused_depth_error.png", "|fused - GT| 0.." + Fmt("%.2f", o.depth_error_max_m) + " m",
                DepthErrorImage(f, *gt, o.depth_error_max_m));
      }
    }
    h << "</div>";
  }
  return h.str();
}

// The calibration of the network's uncertainty (issue 20; docs/net.md, "How sure the network
// is"): sparsification curves of each depth uncertainty against its oracle, and the class
// confidence's reliability diagram, from metrics.json's "uncertainty" (geosem infer
// --uncertainty [--uncertainty-baselines]) or eval.json's (geosem eval depth on such a folder).
// Shown only for runs that have them.
const json* UncertaintyOf(const LoadedRun& r) {
  for (const std::optional<json>* j : {&r.metrics, &r.eval})
    if (*j && (*j)->is_object() && (*j)->contains("uncertainty") && (**j)["uncertainty"].is_object())
      return &(**j)["uncertainty"];
  return nullptr;
}

std::string CalibrationSection(const std::vector<LoadedRun>& runs) {
  const bool multi = runs.size() > 1;
  auto prefix = [&](const LoadedRun& r) { return multi ? r.name + ": " : std::string(); };
  std::vector<Series> rel, rms, reli;
  std::ostringstream notes;
  for (const LoadedRun& r : runs) {
    const json* u = UncertaintyOf(r);
    if (!u) continue;
    // infer's {"depth": {name: curve}, "semantics": reliability}; eval depth's {name: curve}.
    const json& depth = u->contains("depth") && (*u)["depth"].is_object() ? (*u)["depth"] : *u;
    bool oracle_drawn = false;
    for (const auto& [name, c] : depth.items()) {
      if (!c.is_object() || !c.contains("rel") || !c.contains("removed")) continue;
      const std::vector<double> x = Numbers(c["removed"]);
      Series a{prefix(r) + name, x, Numbers(c["rel"]), {}, false, true};
      Series b{prefix(r) + name, x, Numbers(c.value("rms_m", json::array())), {}, false, true};
      rel.push_back(a);
      rms.push_back(b);
      if (!oracle_drawn) {  // the oracle (sorted by the true error) is the same for every uncertainty
        rel.push_back({prefix(r) + "oracle", x, Numbers(c.value("oracle_rel", json::array())), {}, false, true});
        rms.push_back({prefix(r) + "oracle", x, Numbers(c.value("oracle_rms_m", json::array())), {}, false, true});
        oracle_drawn = true;
      }
      notes << "<li>" << HtmlEscape(prefix(r) + name) << ": AUSE rel "
            << Fmt("%.5f", c.value("ause_rel", NAN)) << ", RMS " << Fmt("%.4f", c.value("ause_rms_m", NAN)) << " m";
      if (c.contains("stereo_supported") && c.contains("stereo_holes"))
        notes << "; mean score where stereo supports the pixel "
              << Fmt("%.4g", c["stereo_supported"].value("mean_score", NAN)) << ", in stereo holes "
              << Fmt("%.4g", c["stereo_holes"].value("mean_score", NAN));
      notes << "</li>";
    }
    if (u->contains("semantics") && (*u)["semantics"].is_object() && (*u)["semantics"].contains("bins")) {
      const json& sm = (*u)["semantics"];
      Series s{prefix(r) + "class confidence", {}, {}, {}, true, true};
      for (const json& b : sm["bins"])
        if (b.value("count", 0) > 0) {
          s.x.push_back(b.value("mean_confidence", NAN));
          s.y.push_back(b.value("accuracy", NAN));
        }
      reli.push_back(s);
      notes << "<li>" << HtmlEscape(prefix(r)) << "class confidence: ECE " << Fmt("%.4f", sm.value("ece", NAN))
            << " (15 bins), MCE " << Fmt("%.4f", sm.value("mce", NAN)) << ", accuracy "
            << Fmt("%.4f", sm.value("accuracy", NAN)) << ", mean confidence "
            << Fmt("%.4f", sm.value("mean_confidence", NAN)) << "</li>";
    }
  }
  if (rel.empty() && reli.empty()) return "";
  std::ostringstream h;
  h << "<section id=\"calibration\"><h2>How sure the network is: calibration</h2>"
    << "<p style=\"font-size:12px\">Sparsification: the pixels each uncertainty ranks most uncertain are removed "
       "first; the closer a curve lies to the oracle (removing by the true error), the better the uncertainty "
       "ranks its errors (AUSE: the area between them). Reliability: accuracy of the pixels whose class "
       "confidence falls in each of 15 bins, against the diagonal of perfect calibration.</p>";
  h << "<div class=\"plots\">";
  if (!rel.empty())
    h << SvgChart(rel, {"Sparsification: abs rel of the rest", "fraction of pixels removed", "abs rel", false, 0.0,
                        std::nullopt})
      << SvgChart(rms, {"Sparsification: RMS of the rest", "fraction of pixels removed", "RMS (m)", false, 0.0,
                        std::nullopt});
  if (!reli.empty()) {
    reli.push_back({"perfect calibration", {0, 1}, {0, 1}, {}, false, true});
    h << SvgChart(reli, {"Class confidence reliability", "mean confidence in bin", "accuracy", false, 0.0, 1.0});
  }
  h << "</div><ul style=\"font-size:12px\">" << notes.str() << "</ul></section>";
  return h.str();
}

std::string PlotsSection(const std::vector<LoadedRun>& runs) {
  std::ostringstream h;
  const bool multi = runs.size() > 1;
  auto prefix = [&](const LoadedRun& r) { return multi ? r.name + ": " : std::string(); };
  // Fig. 4
  h << "<section id=\"fig4\"><h2>Depth error per method (Fig. 4)</h2>";
  std::vector<Series> cdf, rms;
  for (const LoadedRun& r : runs) {
    const json c = DepthCurves(r);
    if (c.is_null()) {
      h << "<p class=\"missing\">" << HtmlEscape(prefix(r))
        << "missing &mdash; no metrics.json `depth_curves` and no prediction frames with a GT sequence.</p>";
      continue;
    }
    for (const auto& [m, v] : c.items()) {
      if (v.contains("source")) h << "<p style=\"font-size:12px\">" << HtmlEscape(prefix(r) + m) << ": "
                                  << HtmlEscape(v["source"].get<std::string>()) << "</p>";
      Series s;
      s.name = prefix(r) + m;
      s.x = Numbers(v.value("cdf_thresholds_m", json::array()));
      s.y = Numbers(v.value("cdf", json::array()));
      cdf.push_back(s);
      Series b;
      b.name = s.name;
      const std::vector<double> e = Numbers(v.value("bin_edges_m", json::array()));
      b.y = Numbers(v.value("rms_per_bin", json::array()));
      for (size_t i = 0; i + 1 < e.size(); ++i) b.x.push_back(0.5 * (e[i] + e[i + 1]));
      b.markers = true;
      rms.push_back(b);
    }
  }
  if (!cdf.empty()) {
    h << "<div class=\"plots\">"
      << SvgChart(cdf, {"Depth error CDF", "absolute depth error (m)", "fraction of GT pixels", true, 0.0, 1.0})
      << SvgChart(rms, {"RMS depth error per GT-distance bin", "GT distance (m, bin centre)", "RMS error (m)", false, 0.0, std::nullopt})
      << "</div>";
  }
  h << "</section>";
  h << CalibrationSection(runs);
  // Fig. 5
  h << "<section id=\"fig5\"><h2>Completeness versus accuracy over clipping range (Fig. 5)</h2>";
  std::vector<Series> f5pct, f5rdms, f5old;
  for (const LoadedRun& r : runs) {
    if (!r.fig5) {
      h << "<p class=\"missing\">" << HtmlEscape(prefix(r)) << "missing &mdash; no fig5.json.</p>";
      continue;
    }
    const json curves = Fig5Curves(*r.fig5);
    if (curves.empty())
      h << "<p class=\"missing\">" << HtmlEscape(prefix(r))
        << "missing &mdash; fig5.json has no curves ({curves: {filter: [{range_m, accuracy_pct_5cm, "
           "completeness_pct_5cm, rdms_accuracy_m}]}}).</p>";
    if (r.fig5->contains("sequence") && (*r.fig5)["sequence"].is_string())
      h << "<p style=\"font-size:12px\">" << HtmlEscape(prefix(r)) << "sequence <code>"
        << HtmlEscape((*r.fig5)["sequence"].get<std::string>()) << "</code>"
        << ((*r.fig5).contains("frames") && (*r.fig5)["frames"].is_number()
                ? ", " + Fmt("%.0f", (*r.fig5)["frames"].get<double>()) + " frames"
                : std::string())
        << "</p>";
    for (const auto& [filter, pts] : curves.items()) {
      Series pct, rd, old;
      pct.name = rd.name = old.name = prefix(r) + filter;
      pct.markers = rd.markers = old.markers = true;
      for (const json& p : pts) {
        const std::string label = Fmt("%g m", p.value("range_m", NAN));
        if (p.contains("completeness_pct_5cm")) {
          pct.x.push_back(p.value("completeness_pct_5cm", NAN));
          pct.y.push_back(p.value("accuracy_pct_5cm", NAN));
          pct.point_labels.push_back(label);
          rd.x.push_back(p.value("completeness_pct_5cm", NAN));
          rd.y.push_back(p.value("rdms_accuracy_m", NAN));
          rd.point_labels.push_back(label);
        } else {
          old.x.push_back(p.value("accuracy", NAN));
          old.y.push_back(p.value("completeness", NAN));
          old.point_labels.push_back(label);
        }
      }
      if (!pct.x.empty()) f5pct.push_back(pct);
      if (!rd.x.empty()) f5rdms.push_back(rd);
      if (!old.x.empty()) f5old.push_back(old);
    }
  }
  h << "<div class=\"plots\">";
  if (!f5pct.empty())
    h << SvgChart(f5pct, {"Accuracy vs completeness (labels: clipping range)", "completeness: GT points within 5 cm (%)",
                          "accuracy: mesh points within 5 cm of GT (%)", false, std::nullopt, std::nullopt});
  if (!f5rdms.empty())
    h << SvgChart(f5rdms, {"3DRMS accuracy vs completeness", "completeness: GT points within 5 cm (%)",
                           "3DRMS accuracy (m, 90% quantile)", false, 0.0, std::nullopt});
  if (!f5old.empty())
    h << SvgChart(f5old, {"Completeness vs accuracy (labels: clipping range)", "accuracy (m)", "completeness", false,
                          std::nullopt, std::nullopt});
  h << "</div></section>";
  // Timings
  h << "<section id=\"frame-timings\"><h2>Per-frame timings</h2>";
  std::vector<Series> ts;
  for (const LoadedRun& r : runs) {
    bool any = false;
    for (const auto* t : {&r.timings, &r.pred_timings}) {
      if (!*t || !(*t)->is_object()) continue;
      for (const auto& [k, v] : (*t)->items()) {
        if (!v.is_array() || v.size() < 2 || !v[0].is_number() || k.size() < 3 || k.compare(k.size() - 3, 3, "_ms")) continue;
        Series s;
        s.name = prefix(r) + k;
        s.y = Numbers(v);
        for (size_t i = 0; i < s.y.size(); ++i) s.x.push_back(static_cast<double>(i));
        ts.push_back(s);
        any = true;
      }
    }
    if (!any) h << "<p class=\"missing\">" << HtmlEscape(prefix(r)) << "missing &mdash; no per-frame lists in timings.json.</p>";
  }
  h << "<div class=\"plots\">";
  for (const LoadedRun& r : runs)
    if (r.timings) h << StackedTimings(*r.timings, prefix(r));
  if (!ts.empty()) h << SvgChart(ts, {"Per-frame timings", "frame (stereo pair)", "ms", false, 0.0, std::nullopt});
  h << "</div></section>";
  // Confusion matrices
  h << "<section id=\"confusion\"><h2>Confusion matrices</h2>";
  for (const LoadedRun& r : runs) {
    bool any = false;
    if (r.metrics && r.metrics->contains("semantics") && (*r.metrics)["semantics"].contains("confusion")) {
      h << ConfusionTable((*r.metrics)["semantics"]["confusion"], prefix(r) + "2D semantics (pixels)");
      any = true;
    }
    if (r.eval && r.eval->contains("table5") && (*r.eval)["table5"].contains("full") &&
        (*r.eval)["table5"]["full"].contains("confusion")) {
      h << ConfusionTable((*r.eval)["table5"]["full"]["confusion"], prefix(r) + "3D semantics, GT points (Table 5, full)");
      any = true;
    }
    if (!any) h << "<p class=\"missing\">" << HtmlEscape(prefix(r)) << "missing &mdash; no confusion matrix in metrics.json or submission.eval.json.</p>";
  }
  h << "</section>";
  return h.str();
}

}  // namespace

namespace {
// The whole-garden view of one run (docs/report.md): empty when the run has no map.
void WriteGardenView(const LoadedRun& r, const std::string& tag, const ReportOptions& o, RunAssets* a,
                     ReportSummary* sum) {
  const std::string map_path = io::run_layout::RunFile(r.dir, io::run_layout::kMap);
  if (!FileExists(map_path)) return;
  std::string meta_text;
  const TsdfMap map = LoadMap(map_path, &meta_text);
  const json meta = json::parse(meta_text, nullptr, false);
  double w = 4.0;
  if (meta.is_object() && meta.contains("mesh_min_weight") && meta["mesh_min_weight"].is_number())
    w = meta["mesh_min_weight"].get<double>();
  if (meta.is_object() && meta.contains("provenance") && meta["provenance"].is_array())
    a->provenance_runs = meta["provenance"].size();
  a->map_info = maptools::SummarizeMap(map);
  const TriangleMesh mesh = maptools::MeshMap(map, w);
  if (mesh.vertices.empty()) return;
  // About 600 cells across the longer side, 5 cm at the finest.
  const Eigen::Vector3d ext = a->map_info->max - a->map_info->min;
  const double res = std::max(0.05, std::max(ext.x(), ext.y()) / 600.0);
  const maptools::ClassRaster raster = maptools::RasterizeTopDown(mesh, res);
  a->raster_resolution = res;
  a->raster_png = "img/" + tag + "_garden_classes.png";
  WritePng(o.out, a->raster_png, maptools::RasterImage(raster), sum);
  const json* gt = r.run && r.run->contains("gt") ? &(*r.run)["gt"] : nullptr;
  if (gt && gt->is_string() && FileExists(gt->get<std::string>())) {
    const PointCloud cloud = io::ReadPlyPointCloud(gt->get<std::string>());
    a->gt_raster_png = "img/" + tag + "_garden_gt.png";
    WritePng(o.out, a->gt_raster_png, maptools::RasterImage(maptools::RasterizeOnGrid(cloud.points, cloud.labels, raster)),
             sum);
  }
}
}  // namespace

ReportSummary WriteReport(const std::vector<LoadedRun>& runs, const ReportOptions& o) {
  o.Check();
  GEOSEM_CHECK(!runs.empty(), "report: at least one --run is required");
  EnsureDirectory(o.out);
  EnsureDirectory(o.out + "/data");
  EnsureDirectory(o.out + "/img");
  ReportSummary sum;
  std::vector<RunAssets> assets(runs.size());
  sum.faces_full.assign(runs.size(), 0);
  sum.faces_shown.assign(runs.size(), 0);

  for (size_t k = 0; k < runs.size(); ++k) {
    const LoadedRun& r = runs[k];
    if (r.mesh_path.empty()) continue;
    Stopwatch sw;
    TriangleMesh mesh = io::ReadPlyMesh(r.mesh_path);
    const std::string tag0 = "run" + std::to_string(k);
    if (mesh.vertex_confidence.size() == mesh.vertices.size() && !mesh.vertices.empty()) {
      // The fused confidence (accumulated, uncertainty-weighted TSDF weight) on the heat ramp, 0 ..
      // its 95th percentile, top-down and as a PLY beside the error heat map.
      std::vector<float> sorted = mesh.vertex_confidence;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 95 / 100, sorted.end());
      const float hi = std::max(1e-6f, sorted[sorted.size() * 95 / 100]);
      TriangleMesh cm;
      cm.vertices = mesh.vertices;
      cm.faces = mesh.faces;
      cm.vertex_confidence = mesh.vertex_confidence;
      cm.vertex_colors.resize(mesh.vertices.size());
      for (size_t i = 0; i < cm.vertex_colors.size(); ++i) cm.vertex_colors[i] = eval::ErrorColor(mesh.vertex_confidence[i], hi);
      assets[k].confidence_png = "img/" + tag0 + "_top_confidence.png";
      assets[k].confidence_max = hi;
      WritePng(o.out, assets[k].confidence_png, RenderTopDown(cm, cm.vertex_colors, o.top_down_width), &sum);
      const std::string ply = "data/" + tag0 + "_mesh_confidence.ply";
      io::WritePlyMesh(o.out + "/" + ply, cm);
      assets[k].ply_files.push_back(ply);
    }
    std::optional<PointCloud> m2g, g2m;
    if (!r.heat_mesh_to_gt.empty()) m2g = io::ReadPlyPointCloud(r.heat_mesh_to_gt);
    if (!r.heat_gt_to_mesh.empty()) g2m = io::ReadPlyPointCloud(r.heat_gt_to_mesh);
    ViewerDataOptions vo = o.viewer;
    if (o.viewer_js.empty()) vo.lod_faces = 0;  // the level of detail is only for the interactive viewer
    if (r.eval && r.eval->contains("heatmaps") && (*r.eval)["heatmaps"].is_object() &&
        (*r.eval)["heatmaps"].contains("scale_max_m"))
      vo.scale_max_m = (*r.eval)["heatmaps"]["scale_max_m"].get<float>();
    ViewerMesh v = MakeViewerMesh(std::move(mesh), m2g ? &*m2g : nullptr, g2m ? &*g2m : nullptr, vo);
    sum.faces_full[k] = v.full_faces;
    sum.faces_shown[k] = v.mesh.faces.size();
    const std::string tag = "run" + std::to_string(k);
    json meta = {{"name", r.name}, {"mesh", r.mesh_path}, {"has_vertex_error", !v.vertex_error.empty()}};
    if (!o.viewer_js.empty()) {
      assets[k].data_js = "data/" + tag + ".js";
      const std::string js = ViewerDataScript(static_cast<int>(k), v, meta);
      WriteFileAtomic(o.out + "/" + assets[k].data_js, js.data(), js.size());
      sum.written.push_back(assets[k].data_js);
    }
    if (WriteHeatMeshPly(o.out + "/data/" + tag + "_mesh_rec_to_gt.ply", v)) assets[k].ply_files.push_back("data/" + tag + "_mesh_rec_to_gt.ply");
    if (WriteGtHeatCloudPly(o.out + "/data/" + tag + "_gt_to_mesh.ply", v)) assets[k].ply_files.push_back("data/" + tag + "_gt_to_mesh.ply");
    for (const auto& p : assets[k].ply_files) sum.written.push_back(p);
    assets[k].top_down_png = "img/" + tag + "_top_classes.png";
    WritePng(o.out, assets[k].top_down_png, RenderTopDown(v.mesh, {}, o.top_down_width), &sum);
    if (!v.vertex_error.empty()) {
      std::vector<Rgb8> c(v.vertex_error.size());
      for (size_t i = 0; i < c.size(); ++i) c[i] = eval::ErrorColor(v.vertex_error[i], v.scale_max_m);
      WritePng(o.out, "img/" + tag + "_top_rec_to_gt.png", RenderTopDown(v.mesh, c, o.top_down_width), &sum);
    }
    assets[k].viewer = std::move(v);
    WriteGardenView(r, tag, o, &assets[k], &sum);
    if (!o.quiet)
      std::fprintf(stderr, "geosem report: %s: mesh %zu triangles (%zu shown) in %.0f ms\n", r.name.c_str(),
                   sum.faces_full[k], sum.faces_shown[k], sw.ElapsedMs());
  }
  if (!o.viewer_js.empty()) {
    const std::vector<uint8_t> js = ReadFileBytes(o.viewer_js);
    WriteFileAtomic(o.out + "/viewer.js", js.data(), js.size());
    sum.written.push_back("viewer.js");
  }

  std::vector<std::vector<MetricSection>> per_run;
  for (const LoadedRun& r : runs) per_run.push_back(CollectMetrics(r));

  std::ostringstream h;
  const std::time_t now = std::time(nullptr);
  char date[64];
  std::strftime(date, sizeof date, "%Y-%m-%d %H:%M", std::localtime(&now));
  std::string title = "geosem report: ";
  for (size_t k = 0; k < runs.size(); ++k) title += (k ? " vs " : "") + runs[k].name;
  std::string run_list;
  for (const LoadedRun& r : runs) run_list += " &middot; " + HtmlEscape(r.name) + ": <code>" + HtmlEscape(r.dir) + "</code>";
  // What is missing.
  h << "<section id=\"missing\"><h2>What this report has</h2>";
  for (const LoadedRun& r : runs) {
    h << "<div><b>" << HtmlEscape(r.name) << "</b>: ";
    if (r.run && r.run->is_object()) {  // run.json of geosem run / fuse: the command and its counts
      const json& j = *r.run;
      h << "<div class=\"run-json\" style=\"font-size:12px\">run.json";
      if (j.contains("command") && j["command"].is_string())
        h << ": <code>" << HtmlEscape(j["command"].get<std::string>()) << "</code>";
      for (const char* k : {"frames", "mesh_vertices", "mesh_faces", "blocks", "map_memory_bytes", "filter", "model",
                            "complete"}) {
        if (!j.contains(k)) continue;
        const json& v = j[k];
        const std::string text = v.is_string() ? v.get<std::string>() : v.is_boolean() ? (v.get<bool>() ? "yes" : "no")
                                 : v.is_number() ? Fmt("%.0f", v.get<double>()) : std::string();
        if (!text.empty()) h << " &middot; " << k << " " << HtmlEscape(text);
      }
      h << "</div>";
    }
    if (r.missing.empty()) h << "every part is present.";
    else {
      h << "missing parts:<ul class=\"missing-list\">";
      for (const auto& m : r.missing) h << "<li class=\"missing\">" << HtmlEscape(m) << "</li>";
      h << "</ul>";
    }
    h << "</div>";
  }
  h << "</section>\n";

  // 3D map.
  h << "<section id=\"map\"><h2>3D map</h2>";
  h << "<div class=\"legend\" id=\"legend\"><b>Classes</b>" << (o.viewer_js.empty() ? ": " : " (click to show / hide): ");
  for (const ClassInfo& c : ClassTable::All()) {
    if (c.id == ClassTable::kUnknown) continue;
    h << "<label>";
    if (!o.viewer_js.empty())  // without the viewer the legend is only the key of the PNG colours
      h << "<input type=\"checkbox\" class=\"" << page::ids::classToggle << "\" data-class=\"" << int(c.id) << "\" checked>";
    h << "<span class=\"sw\" style=\"background:" << Hex(c.color) << "\"></span>" << HtmlEscape(c.name) << "</label>";
  }
  h << "</div>";
  const float scale = assets[0].viewer ? assets[0].viewer->scale_max_m : o.viewer.scale_max_m;
  h << "<div class=\"viewer-controls\">";
  if (!o.viewer_js.empty()) {
    h << "<span><b>Colour</b>: <label><input type=\"radio\" name=\"" << page::ids::colourMode << "\" value=\"classes\" checked> classes</label> "
         "<label><input type=\"radio\" name=\"" << page::ids::colourMode << "\" value=\"rec_to_gt\"> error reconstruction&rarr;GT</label> "
         "<label><input type=\"radio\" name=\"" << page::ids::colourMode << "\" value=\"gt_to_rec\"> error GT&rarr;reconstruction (GT points)</label></span>"
         "<button id=\"" << page::ids::resetView << "\">reset view</button>";
  }
  h << "<span>heat map: 0 <span class=\"heatbar\"></span> &ge; " << Fmt("%.3g", scale) << " m (magenta: no distance)</span></div>";
  if (o.viewer_js.empty())
    h << "<p class=\"missing\" id=\"no-viewer-note\">Interactive viewer unavailable: " << HtmlEscape(o.viewer_missing_reason)
      << ". This page has the tables, SVG plots and PNG images only: the top-down renders below show the mesh, and "
         "the standard PLY files open in MeshLab or CloudCompare.</p>";
  h << "<div id=\"" << page::ids::viewerStatus << "\" class=\"missing\"></div><div class=\"views\" id=\"views\">";
  for (size_t k = 0; k < runs.size(); ++k) {
    h << "<div class=\"view\" data-run=\"" << k << "\">";
    if (runs.size() > 1) h << "<b>" << HtmlEscape(runs[k].name) << "</b>";
    if (!assets[k].viewer) {
      h << "<p class=\"missing\">No mesh in this run folder.</p></div>";
      continue;
    }
    const ViewerMesh& v = *assets[k].viewer;
    if (!o.viewer_js.empty()) h << "<canvas id=\"" << page::ids::canvas << k << "\"></canvas>";
    h << "<div class=\"stats\">mesh <code>" << HtmlEscape(runs[k].mesh_path) << "</code>: <span id=\"" << page::ids::vertCount << k
      << "\">" << v.full_vertices << "</span> vertices, <span id=\"" << page::ids::triCount << k << "\">" << v.full_faces
      << "</span> triangles";
    if (v.mesh.faces.size() != v.full_faces)
      h << " (viewer shows a decimated copy: " << v.mesh.vertices.size() << " vertices, " << v.mesh.faces.size()
        << " triangles)";
    if (!o.viewer_js.empty() && !v.lod.faces.empty())
      h << "; while the view moves it draws a <span id=\"" << page::ids::lodCount << k << "\">" << v.lod.faces.size()
        << "</span>-triangle level of detail";
    if (!v.gt_points.empty())
      h << "; GT heat map " << v.full_gt_points << " points (" << v.gt_points.size()
        << (o.viewer_js.empty() ? " in the PLY copy)" : " shown)");
    h << " <span class=\"frame-info\" id=\"" << page::ids::frameInfo << k << "\"></span>";
    if (!assets[k].ply_files.empty()) {
      h << "<br>standard PLY (MeshLab / CloudCompare):";
      for (const auto& p : assets[k].ply_files) h << " <a href=\"" << p << "\">" << p << "</a>";
    }
    h << "</div></div>";
  }
  h << "</div>";
  h << "<h3>Top-down view (no script needed)</h3><div class=\"frames\">";
  for (size_t k = 0; k < runs.size(); ++k) {
    if (assets[k].top_down_png.empty()) continue;
    h << "<div class=\"panel\"><img style=\"width:440px\" src=\"" << assets[k].top_down_png << "\" alt=\"top-down classes\">"
      << HtmlEscape(runs[k].name) << ": classes</div>";
    const std::string heat = "img/run" + std::to_string(k) + "_top_rec_to_gt.png";
    if (assets[k].viewer && !assets[k].viewer->vertex_error.empty())
      h << "<div class=\"panel\"><img style=\"width:440px\" src=\"" << heat << "\" alt=\"top-down error\">"
        << HtmlEscape(runs[k].name) << ": error reconstruction&rarr;GT</div>";
    if (!assets[k].confidence_png.empty())
      h << "<div class=\"panel\"><img style=\"width:440px\" src=\"" << assets[k].confidence_png
        << "\" alt=\"top-down confidence\">" << HtmlEscape(runs[k].name)
        << ": fused confidence (blue 0 &rarr; red &ge; " << Fmt("%.3g", assets[k].confidence_max)
        << " observations; mesh.ply's <code>confidence</code>)</div>";
  }
  h << "</div>";
  bool any_garden = false;
  for (const auto& a : assets) any_garden = any_garden || a.map_info.has_value();
  if (any_garden) {
    h << "<h3>Whole garden: the saved map from above (geosem map raster) beside the GT</h3><div class=\"frames\">";
    for (size_t k = 0; k < runs.size(); ++k) {
      const RunAssets& a = assets[k];
      if (!a.map_info) continue;
      if (!a.raster_png.empty())
        h << "<div class=\"panel\"><img style=\"width:440px;image-rendering:pixelated\" src=\"" << a.raster_png
          << "\" alt=\"map raster\">" << HtmlEscape(runs[k].name) << ": classes of the highest surface, "
          << Fmt("%.2f", a.raster_resolution) << " m cells</div>";
      if (!a.gt_raster_png.empty())
        h << "<div class=\"panel\"><img style=\"width:440px;image-rendering:pixelated\" src=\"" << a.gt_raster_png
          << "\" alt=\"GT raster\">GT cloud on the same grid</div>";
    }
    h << "</div><table><tr><th>map (geosem map info)</th>";
    for (size_t k = 0; k < runs.size(); ++k)
      if (assets[k].map_info) h << "<th>" << HtmlEscape(runs[k].name) << "</th>";
    h << "</tr>";
    auto row = [&](const char* name, const std::function<std::string(const maptools::MapSummary&, const RunAssets&)>& f) {
      h << "<tr><td>" << name << "</td>";
      for (size_t k = 0; k < runs.size(); ++k)
        if (assets[k].map_info) h << "<td>" << f(*assets[k].map_info, assets[k]) << "</td>";
      h << "</tr>";
    };
    row("blocks", [](const maptools::MapSummary& m, const RunAssets&) { return std::to_string(m.blocks); });
    row("voxels observed / allocated", [](const maptools::MapSummary& m, const RunAssets&) {
      return std::to_string(m.voxels_observed) + " / " + std::to_string(m.voxels_allocated);
    });
    row("memory", [](const maptools::MapSummary& m, const RunAssets&) {
      return Fmt("%.1f MB", m.memory_bytes / 1e6) + " (" + std::to_string(m.bytes_per_voxel) + " B/voxel)";
    });
    row("extent (m)", [](const maptools::MapSummary& m, const RunAssets&) {
      const Eigen::Vector3d e = m.max - m.min;
      return Fmt("%.1f", e.x()) + " x " + Fmt("%.1f", e.y()) + " x " + Fmt("%.1f", e.z());
    });
    row("runs fused into it", [](const maptools::MapSummary&, const RunAssets& a) { return std::to_string(a.provenance_runs); });
    for (size_t c = 0; c < ClassTable::FusedIds().size(); ++c) {
      const uint8_t id = ClassTable::FusedIds()[c];
      const std::string name = std::string("observed voxels: ") + ClassTable::Name(id);
      row(name.c_str(), [id](const maptools::MapSummary& m, const RunAssets&) {
        for (size_t i = 0; i < m.class_ids.size(); ++i)
          if (m.class_ids[i] == id) return std::to_string(m.class_voxels[i]);
        return std::string("&ndash;");
      });
    }
    h << "</table>";
  }
  h << "</section>\n";

  h << MetricTables(per_run, runs) << "\n";
  h << PlotsSection(runs) << "\n";
  h << "<section id=\"frames\"><h2>Sample frames</h2>";
  for (size_t k = 0; k < runs.size(); ++k) h << FramePanels(runs[k], static_cast<int>(k), o, &sum);
  h << "</section>\n";
  std::ostringstream scripts;
  // Classes for the viewer, from the class table.
  json classes = json::array();
  for (const ClassInfo& c : ClassTable::All()) classes.push_back({{"id", c.id}, {"name", c.name}, {"color", {c.color.r, c.color.g, c.color.b}}});
  scripts << "<script>window.GEOSEM_CLASSES = " << classes.dump() << ";</script>\n";
  if (!o.viewer_js.empty()) {
    for (const RunAssets& a : assets)
      if (!a.data_js.empty()) scripts << "<script src=\"" << a.data_js << "\"></script>\n";
    scripts << "<script src=\"viewer.js\"></script>\n";
  }
  const std::string page = FillTemplate(page::kHtml, {{"title", HtmlEscape(title)},
                                                      {"css", page::kCss},
                                                      {"date", date},
                                                      {"runs", run_list},
                                                      {"sections", h.str()},
                                                      {"scripts", scripts.str()}});
  sum.index_html = o.out + "/index.html";
  WriteFileAtomic(sum.index_html, page.data(), page.size());
  sum.written.push_back("index.html");
  for (const auto& w : sum.written) sum.bytes += fs::file_size(o.out + "/" + w);
  return sum;
}

}  // namespace geosem::report
