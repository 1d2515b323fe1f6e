// Class labels recovered from class colours, for meshes that carry their classes only as colours:
// the 3DRMS submission format (ASCII PLY, per-face colour, labels 1-8, no `label` property; what
// mesh/ WriteSubmissionPly writes) or a PLY with per-vertex class colours and no label property.
// A colour maps to the ClassTable id (core/class_table.h, ids 0..9) whose colour is exactly the
// same RGB triple; there is no nearest-colour guess, so a photo-coloured mesh is rejected rather
// than silently mislabelled.
//
//   TriangleMesh m = io::ReadPlyMesh("OUT/submission.ply");
//   eval::LabelSource s = eval::LabelsFromClassColors(&m, "OUT/submission.ply");  // face_labels set
//
// Thread safety: reentrant.
#pragma once

#include <string>

#include "geosem/core/geometry.h"

namespace geosem::eval {

// Where the labels of a mesh come from.
enum class LabelSource {
  kNone,          // no labels and no colours
  kVertexLabels,  // a vertex label property (geosem mesh.ply)
  kFaceLabels,    // a face label property
  kFaceColors,    // per-face class colours (3DRMS submission)
  kVertexColors,  // per-vertex class colours
};
// "none", "vertex label", "face label", "face colour", "vertex colour".
const char* LabelSourceName(LabelSource source);

// The source LabelsFromClassColors would use, without changing the mesh.
LabelSource MeshLabelSource(const TriangleMesh& mesh);

// If the mesh has vertex or face labels, leaves it unchanged and says which. Otherwise sets
// face_labels from face_colors when the mesh has face colours, else vertex_labels from
// vertex_colors, by exact colour match; returns kNone (mesh unchanged) without colours.
// Throws geosem::Error naming `where`, the element index and the colour for a colour that is no
// class colour, and for a colour count that does not match the element count.
LabelSource LabelsFromClassColors(TriangleMesh* mesh, const std::string& where = "mesh");

}  // namespace geosem::eval
