#include "geosem/eval/class_colors.h"

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"

namespace geosem::eval {

const char* LabelSourceName(LabelSource source) {
  switch (source) {
    case LabelSource::kVertexLabels:
      return "vertex label";
    case LabelSource::kFaceLabels:
      return "face label";
    case LabelSource::kFaceColors:
      return "face colour";
    case LabelSource::kVertexColors:
      return "vertex colour";
    case LabelSource::kNone:
      break;
  }
  return "none";
}

LabelSource MeshLabelSource(const TriangleMesh& mesh) {
  if (!mesh.vertex_labels.empty()) return LabelSource::kVertexLabels;
  if (!mesh.face_labels.empty()) return LabelSource::kFaceLabels;
  if (!mesh.face_colors.empty()) return LabelSource::kFaceColors;
  if (!mesh.vertex_colors.empty()) return LabelSource::kVertexColors;
  return LabelSource::kNone;
}

namespace {

std::vector<uint8_t> Decode(const std::vector<Rgb8>& colors, size_t expected, const std::string& where,
                            const char* element) {
  GEOSEM_CHECK(colors.size() == expected, where, ": ", colors.size(), " ", element, " colours for ", expected,
               " ", element, "s");
  std::vector<uint8_t> labels(colors.size());
  for (size_t i = 0; i < colors.size(); ++i) {
    const Rgb8& c = colors[i];
    const int id = ClassTable::IdFromColor(c);
    GEOSEM_CHECK(id >= 0, where, ": ", element, " ", i, " has colour (", int(c.r), ",", int(c.g), ",",
                 int(c.b),
                 "), which is no class colour of core/class_table.h (the mesh has no label property, so its ",
                 element, " colours are read as classes; --ignore-colors evaluates geometry only)");
    labels[i] = static_cast<uint8_t>(id);
  }
  return labels;
}

}  // namespace

LabelSource LabelsFromClassColors(TriangleMesh* mesh, const std::string& where) {
  const LabelSource source = MeshLabelSource(*mesh);
  if (source == LabelSource::kFaceColors)
    mesh->face_labels = Decode(mesh->face_colors, mesh->faces.size(), where, "face");
  else if (source == LabelSource::kVertexColors)
    mesh->vertex_labels = Decode(mesh->vertex_colors, mesh->vertices.size(), where, "vertex");
  return source;
}

}  // namespace geosem::eval
