#include "geosem/io/ply.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"

namespace geosem::io {
namespace {

enum class PType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };
enum class Format { kAscii, kBinaryLittle, kBinaryBig };

// What a property means to geosem.
enum class Role { kIgnore, kX, kY, kZ, kNx, kNy, kNz, kRed, kGreen, kBlue, kLabel, kScalar, kIndices };

struct Prop {
  std::string name;
  PType type = PType::kFloat32;
  bool list = false;
  PType count_type = PType::kUInt8;
  Role role = Role::kIgnore;
};

struct Element {
  std::string name;
  size_t count = 0;
  std::vector<Prop> props;
};

bool ParseType(const std::string& s, PType* t) {
  static const std::pair<const char*, PType> kNames[] = {
      {"char", PType::kInt8},     {"int8", PType::kInt8},       {"uchar", PType::kUInt8},
      {"uint8", PType::kUInt8},   {"short", PType::kInt16},     {"int16", PType::kInt16},
      {"ushort", PType::kUInt16}, {"uint16", PType::kUInt16},   {"int", PType::kInt32},
      {"int32", PType::kInt32},   {"uint", PType::kUInt32},     {"uint32", PType::kUInt32},
      {"float", PType::kFloat32}, {"float32", PType::kFloat32}, {"double", PType::kFloat64},
      {"float64", PType::kFloat64}};
  for (const auto& [name, type] : kNames) {
    if (s == name) {
      *t = type;
      return true;
    }
  }
  return false;
}

size_t TypeSize(PType t) {
  switch (t) {
    case PType::kInt8:
    case PType::kUInt8: return 1;
    case PType::kInt16:
    case PType::kUInt16: return 2;
    case PType::kInt32:
    case PType::kUInt32:
    case PType::kFloat32: return 4;
    case PType::kFloat64: return 8;
  }
  return 4;
}

bool IsFloat(PType t) { return t == PType::kFloat32 || t == PType::kFloat64; }

bool HostLittleEndian() {
  const uint32_t probe = 1;
  uint8_t first = 0;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

// Reads values of the body, binary or ASCII, with bounds checks that name the file.
class BodyReader {
 public:
  BodyReader(const std::string& path, const uint8_t* data, size_t size, Format format)
      : path_(path), data_(data), size_(size), format_(format),
        swap_((format == Format::kBinaryLittle) != HostLittleEndian()) {}

  // `where` is only evaluated on failure.
  size_t remaining() const { return size_ - pos_; }
  bool ascii() const { return format_ == Format::kAscii; }

  template <typename Where>
  double Read(PType t, const Where& where) {
    if (format_ == Format::kAscii) return ReadAscii(where);
    const size_t n = TypeSize(t);
    if (pos_ + n > size_) Fail(path_, ": truncated PLY: file ends in ", where());
    uint8_t b[8];
    std::memcpy(b, data_ + pos_, n);
    pos_ += n;
    if (swap_) std::reverse(b, b + n);
    switch (t) {
      case PType::kInt8: { int8_t v; std::memcpy(&v, b, 1); return v; }
      case PType::kUInt8: return b[0];
      case PType::kInt16: { int16_t v; std::memcpy(&v, b, 2); return v; }
      case PType::kUInt16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
      case PType::kInt32: { int32_t v; std::memcpy(&v, b, 4); return v; }
      case PType::kUInt32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
      case PType::kFloat32: { float v; std::memcpy(&v, b, 4); return v; }
      case PType::kFloat64: { double v; std::memcpy(&v, b, 8); return v; }
    }
    return 0;
  }

 private:
  template <typename Where>
  double ReadAscii(const Where& where) {
    while (pos_ < size_ && (data_[pos_] == ' ' || data_[pos_] == '\t' || data_[pos_] == '\n' ||
                            data_[pos_] == '\r'))
      ++pos_;
    if (pos_ >= size_) Fail(path_, ": truncated PLY: file ends in ", where());
    const char* first = reinterpret_cast<const char*>(data_ + pos_);
    const char* last = reinterpret_cast<const char*>(data_ + size_);
    if (*first == '+') ++first;
    double v = 0;
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (ec != std::errc() ||
        (ptr < last && !(*ptr == ' ' || *ptr == '\t' || *ptr == '\n' || *ptr == '\r'))) {
      const char* end = first;
      while (end < last && end - first < 20 && !std::isspace(static_cast<unsigned char>(*end))) ++end;
      Fail(path_, ": PLY: '", std::string(first, end), "' is not a number (in ", where(), ")");
    }
    pos_ = static_cast<size_t>(reinterpret_cast<const uint8_t*>(ptr) - data_);
    return v;
  }

  const std::string& path_;
  const uint8_t* data_;
  size_t size_;
  Format format_;
  bool swap_;
  size_t pos_ = 0;
};

uint8_t ToColor(double v, PType t) {
  if (IsFloat(t)) v = v <= 1.0 ? v * 255.0 : v;  // float colours are 0..1 by convention
  if (!(v > 0)) return 0;
  if (v >= 255) return 255;
  return static_cast<uint8_t>(std::lround(v));
}

struct PlyData {
  PointCloud cloud;
  std::vector<Eigen::Vector3i> faces;
  std::vector<Rgb8> face_colors;
  std::vector<uint8_t> face_labels;
};

int LabelPriority(const std::string& name) {
  if (name == "label") return 3;
  if (name == "class") return 2;
  if (name == "scalar_s") return 1;
  return 0;
}

// Assigns roles; the label is the best of label > class > scalar_s; the scalar is the first
// other non-list property.
void AssignRoles(Element* el, bool is_vertex) {
  int best_label = -1, best_priority = 0;
  for (size_t i = 0; i < el->props.size(); ++i) {
    const int p = el->props[i].list ? 0 : LabelPriority(el->props[i].name);
    if (p > best_priority) {
      best_priority = p;
      best_label = static_cast<int>(i);
    }
  }
  bool have_scalar = false;
  for (size_t i = 0; i < el->props.size(); ++i) {
    Prop& p = el->props[i];
    const std::string& n = p.name;
    if (p.list) {
      if (!is_vertex && (n == "vertex_indices" || n == "vertex_index")) p.role = Role::kIndices;
      continue;
    }
    if (static_cast<int>(i) == best_label) p.role = Role::kLabel;
    else if (n == "red" || n == "diffuse_red") p.role = Role::kRed;
    else if (n == "green" || n == "diffuse_green") p.role = Role::kGreen;
    else if (n == "blue" || n == "diffuse_blue") p.role = Role::kBlue;
    else if (is_vertex && n == "x") p.role = Role::kX;
    else if (is_vertex && n == "y") p.role = Role::kY;
    else if (is_vertex && n == "z") p.role = Role::kZ;
    else if (is_vertex && n == "nx") p.role = Role::kNx;
    else if (is_vertex && n == "ny") p.role = Role::kNy;
    else if (is_vertex && n == "nz") p.role = Role::kNz;
    else if (n == "alpha" || n == "diffuse_alpha") p.role = Role::kIgnore;
    else if (is_vertex && !have_scalar) {
      p.role = Role::kScalar;
      have_scalar = true;
    }
  }
}

bool HasRoles(const Element& el, std::initializer_list<Role> roles) {
  for (Role r : roles) {
    bool found = false;
    for (const auto& p : el.props) found = found || p.role == r;
    if (!found) return false;
  }
  return true;
}

PlyData ParsePly(const std::string& path, bool want_faces) {
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  // --- header
  size_t pos = 0;
  auto next_line = [&](std::string* line) {
    if (pos >= bytes.size()) return false;
    size_t e = pos;
    while (e < bytes.size() && bytes[e] != '\n') ++e;
    if (e >= bytes.size()) return false;  // header lines must end with a newline
    line->assign(bytes.begin() + pos, bytes.begin() + e);
    if (!line->empty() && line->back() == '\r') line->pop_back();
    pos = e + 1;
    return true;
  };
  std::string line;
  if (!next_line(&line) || line != "ply") Fail(path, ": not a PLY file (first line is not 'ply')");
  Format format = Format::kAscii;
  bool have_format = false, ended = false;
  std::vector<Element> elements;
  int line_no = 1;
  while (next_line(&line)) {
    ++line_no;
    std::istringstream ss(line);
    std::string word;
    ss >> word;
    if (word.empty() || word == "comment" || word == "obj_info") continue;
    if (word == "end_header") {
      ended = true;
      break;
    }
    if (word == "format") {
      std::string f, version;
      ss >> f >> version;
      if (f == "ascii") format = Format::kAscii;
      else if (f == "binary_little_endian") format = Format::kBinaryLittle;
      else if (f == "binary_big_endian") format = Format::kBinaryBig;
      else Fail(path, ": PLY header line ", line_no, ": unknown format '", f, "'");
      have_format = true;
    } else if (word == "element") {
      Element el;
      long long count = -1;
      ss >> el.name >> count;
      if (el.name.empty() || ss.fail() || count < 0)
        Fail(path, ": PLY header line ", line_no, ": expected 'element <name> <count>', got '", line, "'");
      el.count = static_cast<size_t>(count);
      elements.push_back(std::move(el));
    } else if (word == "property") {
      if (elements.empty()) Fail(path, ": PLY header line ", line_no, ": property before any element");
      Prop p;
      std::string t;
      ss >> t;
      if (t == "list") {
        std::string ct, it;
        ss >> ct >> it >> p.name;
        if (!ParseType(ct, &p.count_type) || !ParseType(it, &p.type) || p.name.empty() ||
            IsFloat(p.count_type))
          Fail(path, ": PLY header line ", line_no, ": bad list property '", line, "'");
        p.list = true;
      } else {
        ss >> p.name;
        if (!ParseType(t, &p.type) || p.name.empty())
          Fail(path, ": PLY header line ", line_no, ": bad property '", line, "' (unknown type '", t, "'?)");
      }
      elements.back().props.push_back(p);
    } else {
      Fail(path, ": PLY header line ", line_no, ": unknown keyword '", word, "'");
    }
  }
  if (!ended) Fail(path, ": PLY header has no end_header line (truncated or not a PLY file)");
  if (!have_format) Fail(path, ": PLY header has no format line");

  // --- body
  PlyData out;
  BodyReader reader(path, bytes.data() + pos, bytes.size() - pos, format);
  bool seen_vertex = false;
  for (Element& el : elements) {
    const bool is_vertex = el.name == "vertex";
    const bool is_face = el.name == "face";
    AssignRoles(&el, is_vertex);
    if (is_vertex) {
      GEOSEM_CHECK(!seen_vertex, path, ": PLY has two vertex elements");
      seen_vertex = true;
      GEOSEM_CHECK(HasRoles(el, {Role::kX, Role::kY, Role::kZ}), path, ": PLY vertex element has no x, y, z");
    }
    const bool color = HasRoles(el, {Role::kRed, Role::kGreen, Role::kBlue});
    const bool normals = is_vertex && HasRoles(el, {Role::kNx, Role::kNy, Role::kNz});
    const bool label = HasRoles(el, {Role::kLabel});
    const bool scalar = is_vertex && HasRoles(el, {Role::kScalar});
    const bool keep_face = is_face && want_faces;
    if (is_face && want_faces)
      GEOSEM_CHECK(HasRoles(el, {Role::kIndices}), path, ": PLY face element has no vertex_indices list");
    // An element without properties stores nothing: there is nothing to read, whatever its count
    // (found by fuzz_ply: "element x 6148914691236517206" with no property looped for hours).
    if (el.props.empty()) continue;
    // The smallest possible size of an instance; rejects absurd counts before allocating.
    size_t min_bytes = 0;
    for (const Prop& p : el.props) min_bytes += reader.ascii() ? 2 : TypeSize(p.list ? p.count_type : p.type);
    if (min_bytes > 0 && el.count > reader.remaining() / min_bytes)
      Fail(path, ": truncated PLY: element '", el.name, "' has ", el.count, " entries of at least ", min_bytes,
           " bytes but only ", reader.remaining(), " bytes remain");
    if (is_vertex) {
      PointCloud& c = out.cloud;
      c.points.resize(el.count);
      if (color) c.colors.resize(el.count);
      if (normals) c.normals.resize(el.count);
      if (label) c.labels.resize(el.count);
      if (scalar) c.scalars.resize(el.count);
    } else if (keep_face) {
      out.faces.reserve(el.count);
      if (color) out.face_colors.reserve(el.count);
      if (label) out.face_labels.reserve(el.count);
    }
    std::vector<long long> poly;
    for (size_t i = 0; i < el.count; ++i) {
      auto where = [&] {
        std::ostringstream w;
        w << "element '" << el.name << "' " << i << " of " << el.count;
        return w.str();
      };
      Rgb8 rgb;
      uint8_t lab = 0;
      poly.clear();
      for (const Prop& p : el.props) {
        if (p.list) {
          const double nd = reader.Read(p.count_type, where);
          if (!(nd >= 0 && nd <= 1e6 && nd == std::floor(nd)))
            Fail(path, ": PLY: bad list length ", nd, " of '", p.name, "' in ", where());
          const size_t n = static_cast<size_t>(nd);
          for (size_t k = 0; k < n; ++k) {
            const double v = reader.Read(p.type, where);
            if (p.role == Role::kIndices && keep_face) {
              if (!(v == std::floor(v) && std::abs(v) < 4e9)) Fail(path, ": PLY: bad vertex index ", v, " in ", where());
              poly.push_back(static_cast<long long>(v));
            }
          }
          continue;
        }
        const double v = reader.Read(p.type, where);
        switch (p.role) {
          case Role::kX: out.cloud.points[i].x() = static_cast<float>(v); break;
          case Role::kY: out.cloud.points[i].y() = static_cast<float>(v); break;
          case Role::kZ: out.cloud.points[i].z() = static_cast<float>(v); break;
          case Role::kNx: if (normals) out.cloud.normals[i].x() = static_cast<float>(v); break;
          case Role::kNy: if (normals) out.cloud.normals[i].y() = static_cast<float>(v); break;
          case Role::kNz: if (normals) out.cloud.normals[i].z() = static_cast<float>(v); break;
          case Role::kRed: rgb.r = ToColor(v, p.type); break;
          case Role::kGreen: rgb.g = ToColor(v, p.type); break;
          case Role::kBlue: rgb.b = ToColor(v, p.type); break;
          case Role::kLabel: {
            const double r = std::round(v);
            if (!(r >= 0 && r <= 255))
              Fail(path, ": PLY: label '", p.name, "' = ", v, " is not a class id 0..255 (in ", where(), ")");
            lab = static_cast<uint8_t>(r);
            break;
          }
          case Role::kScalar: out.cloud.scalars[i] = static_cast<float>(v); break;
          case Role::kIgnore:
          case Role::kIndices: break;
        }
      }
      if (is_vertex) {
        if (color) out.cloud.colors[i] = rgb;
        if (label) out.cloud.labels[i] = lab;
      } else if (keep_face) {
        if (poly.size() < 3) Fail(path, ": PLY: face ", i, " has ", poly.size(), " vertices (at least 3 needed)");
        const long long nv = seen_vertex ? static_cast<long long>(out.cloud.points.size()) : INT32_MAX;
        for (long long idx : poly)
          if (idx < 0 || idx >= nv || idx > INT32_MAX)
            Fail(path, ": PLY: face ", i, " has vertex index ", idx, " out of range (", out.cloud.points.size(),
                 " vertices)");
        for (size_t k = 1; k + 1 < poly.size(); ++k) {  // fan triangulation
          out.faces.emplace_back(static_cast<int>(poly[0]), static_cast<int>(poly[k]), static_cast<int>(poly[k + 1]));
          if (color) out.face_colors.push_back(rgb);
          if (label) out.face_labels.push_back(lab);
        }
      }
    }
  }
  GEOSEM_CHECK(seen_vertex, path, ": PLY has no vertex element");
  const long long nv = static_cast<long long>(out.cloud.points.size());
  for (size_t f = 0; f < out.faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      if (out.faces[f][k] < 0 || out.faces[f][k] >= nv)
        Fail(path, ": PLY: triangle ", f, " has vertex index ", out.faces[f][k], " out of range (", nv, " vertices)");
  return out;
}

// --- writing

class Writer {
 public:
  explicit Writer(bool ascii) : ascii_(ascii) {}
  std::string& buf() { return buf_; }

  void F(float v) {
    if (ascii_) {
      char tmp[32];
      const auto r = std::to_chars(tmp, tmp + sizeof(tmp), v);
      buf_.append(tmp, r.ptr);
      buf_.push_back(' ');
    } else {
      uint32_t u;
      std::memcpy(&u, &v, 4);
      U32(u);
    }
  }
  void U8(uint8_t v) {
    if (ascii_) {
      Int(v);
    } else {
      buf_.push_back(static_cast<char>(v));
    }
  }
  void I32(int32_t v) {
    if (ascii_) Int(v);
    else U32(static_cast<uint32_t>(v));
  }
  void EndRow() {
    if (ascii_) {
      if (!buf_.empty() && buf_.back() == ' ') buf_.back() = '\n';
      else buf_.push_back('\n');
    }
  }

 private:
  void Int(long long v) {
    char tmp[24];
    const auto r = std::to_chars(tmp, tmp + sizeof(tmp), v);
    buf_.append(tmp, r.ptr);
    buf_.push_back(' ');
  }
  void U32(uint32_t u) {  // little-endian on any host
    const char b[4] = {static_cast<char>(u & 0xff), static_cast<char>((u >> 8) & 0xff),
                       static_cast<char>((u >> 16) & 0xff), static_cast<char>((u >> 24) & 0xff)};
    buf_.append(b, 4);
  }
  bool ascii_;
  std::string buf_;
};

template <typename V>
void CheckSize(const std::string& path, const V& v, size_t n, const char* what, const char* of) {
  GEOSEM_CHECK(v.empty() || v.size() == n, path, ": cannot write PLY: ", v.size(), " ", what, " for ", n, " ", of);
}

struct WriteData {
  const std::vector<Eigen::Vector3f>* points;
  const std::vector<Rgb8>* colors;
  const std::vector<uint8_t>* labels;
  const std::vector<Eigen::Vector3f>* normals;
  const std::vector<float>* scalars;
  const std::vector<Eigen::Vector3i>* faces;
  const std::vector<Rgb8>* face_colors;
  const std::vector<uint8_t>* face_labels;
};

void WritePly(const std::string& path, const WriteData& d, const PlyWriteOptions& options) {
  const size_t nv = d.points->size();
  const size_t nf = d.faces ? d.faces->size() : 0;
  CheckSize(path, *d.colors, nv, "colours", "vertices");
  CheckSize(path, *d.labels, nv, "labels", "vertices");
  if (d.normals) CheckSize(path, *d.normals, nv, "normals", "vertices");
  if (d.scalars) CheckSize(path, *d.scalars, nv, "scalars", "vertices");
  if (d.faces) {
    CheckSize(path, *d.face_colors, nf, "face colours", "faces");
    CheckSize(path, *d.face_labels, nf, "face labels", "faces");
    for (size_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k)
        GEOSEM_CHECK((*d.faces)[f][k] >= 0 && static_cast<size_t>((*d.faces)[f][k]) < nv, path,
                     ": cannot write PLY: face ", f, " has vertex index ", (*d.faces)[f][k], " out of range (", nv,
                     " vertices)");
  }
  GEOSEM_CHECK(!options.label_property.empty() && options.label_property.find_first_of(" \t\n") == std::string::npos,
               path, ": PLY label property name '", options.label_property, "' must be one word");
  GEOSEM_CHECK(!options.scalar_property.empty() &&
                   options.scalar_property.find_first_of(" \t\n") == std::string::npos,
               path, ": PLY scalar property name '", options.scalar_property, "' must be one word");
  const bool ascii = options.format == PlyFormat::kAscii;
  // 3DRMS GT clouds store the label in a float `scalar_s`; geosem's own files use uchar.
  const bool float_label = options.label_property == "scalar_s";

  std::ostringstream h;
  h << "ply\nformat " << (ascii ? "ascii" : "binary_little_endian") << " 1.0\ncomment written by geosem\n";
  h << "element vertex " << nv << "\nproperty float x\nproperty float y\nproperty float z\n";
  const bool normals = d.normals && !d.normals->empty();
  const bool scalars = d.scalars && !d.scalars->empty();
  if (normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  if (!d.colors->empty()) h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (!d.labels->empty()) h << "property " << (float_label ? "float " : "uchar ") << options.label_property << "\n";
  if (scalars) h << "property float " << options.scalar_property << "\n";
  const bool fcol = d.faces && !d.face_colors->empty();
  const bool flab = d.faces && !d.face_labels->empty();
  if (d.faces) {
    h << "element face " << nf << "\nproperty list uchar int vertex_indices\n";
    if (fcol) h << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    if (flab) h << "property " << (float_label ? "float " : "uchar ") << options.label_property << "\n";
  }
  h << "end_header\n";

  Writer w(ascii);
  w.buf() = h.str();
  w.buf().reserve(w.buf().size() + nv * (ascii ? 48 : 32) + nf * (ascii ? 32 : 17));
  for (size_t i = 0; i < nv; ++i) {
    const auto& p = (*d.points)[i];
    w.F(p.x()), w.F(p.y()), w.F(p.z());
    if (normals) {
      const auto& n = (*d.normals)[i];
      w.F(n.x()), w.F(n.y()), w.F(n.z());
    }
    if (!d.colors->empty()) {
      const Rgb8 c = (*d.colors)[i];
      w.U8(c.r), w.U8(c.g), w.U8(c.b);
    }
    if (!d.labels->empty()) {
      if (float_label) w.F((*d.labels)[i]);
      else w.U8((*d.labels)[i]);
    }
    if (scalars) w.F((*d.scalars)[i]);
    w.EndRow();
  }
  for (size_t f = 0; f < nf; ++f) {
    const auto& t = (*d.faces)[f];
    w.U8(3), w.I32(t[0]), w.I32(t[1]), w.I32(t[2]);
    if (fcol) {
      const Rgb8 c = (*d.face_colors)[f];
      w.U8(c.r), w.U8(c.g), w.U8(c.b);
    }
    if (flab) {
      if (float_label) w.F((*d.face_labels)[f]);
      else w.U8((*d.face_labels)[f]);
    }
    w.EndRow();
  }
  WriteFileAtomic(path, w.buf().data(), w.buf().size());
}

}  // namespace

TriangleMesh ReadPlyMesh(const std::string& path) {
  PlyData d = ParsePly(path, true);
  TriangleMesh m;
  m.vertices = std::move(d.cloud.points);
  m.vertex_colors = std::move(d.cloud.colors);
  m.vertex_labels = std::move(d.cloud.labels);
  m.faces = std::move(d.faces);
  m.face_colors = std::move(d.face_colors);
  m.face_labels = std::move(d.face_labels);
  m.vertex_confidence = std::move(d.cloud.scalars);  // geosem meshes' one scalar: `confidence`
  return m;
}

PointCloud ReadPlyPointCloud(const std::string& path) { return ParsePly(path, false).cloud; }

void WritePlyMesh(const std::string& path, const TriangleMesh& mesh, const PlyWriteOptions& options) {
  WriteData d{&mesh.vertices, &mesh.vertex_colors, &mesh.vertex_labels, nullptr,
              mesh.vertex_confidence.empty() ? nullptr : &mesh.vertex_confidence,
              &mesh.faces,    &mesh.face_colors,   &mesh.face_labels};
  PlyWriteOptions o = options;
  if (!mesh.vertex_confidence.empty()) o.scalar_property = "confidence";
  WritePly(path, d, o);
}

void WritePlyPointCloud(const std::string& path, const PointCloud& cloud, const PlyWriteOptions& options) {
  WriteData d{&cloud.points, &cloud.colors, &cloud.labels, &cloud.normals, &cloud.scalars,
              nullptr,       nullptr,       nullptr};
  WritePly(path, d, options);
}

}  // namespace geosem::io
