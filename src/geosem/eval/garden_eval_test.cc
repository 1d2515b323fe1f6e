// eval/ against the synthetic garden (synth/): the mesh renderer must agree with synth's own
// renderer on the garden mesh (labels and depth: same camera conventions), and a GT cloud sampled
// on the garden surface must lie on that surface under the Table 4 / protocol metrics.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "geosem/eval/mesh_eval.h"
#include "geosem/eval/mesh_scene.h"
#include "geosem/eval/semantic_metrics.h"
#include "geosem/synth/garden.h"
#include "geosem/synth/synth.h"

namespace geosem::eval {
namespace {

const synth::Garden& Garden1() {
  static const synth::Garden g = synth::BuildGarden(1);
  return g;
}

TriangleMesh GardenMesh(bool surface_only) {
  const synth::GardenMesh& gm = Garden1().mesh;
  TriangleMesh m;
  m.vertices = gm.vertices;
  for (size_t f = 0; f < gm.faces.size(); ++f) {
    if (surface_only && gm.face_class[f] == ClassTable::kBackground) continue;
    m.faces.push_back(gm.faces[f]);
    m.face_labels.push_back(gm.face_class[f]);
  }
  return m;
}

TEST(GardenEval, RendererAgreesWithSynthRenderer) {
  const TriangleMesh mesh = GardenMesh(false);
  const MeshScene scene(mesh, "garden 1");
  synth::SynthOptions o;
  o.scene = 1;
  o.frames = 1;
  o.width = 160;
  o.height = 120;
  o.ao_samples = 0;
  o.sensor_noise = false;
  o.show_progress = false;
  o.write_gt_model = false;
  const std::vector<View> views = synth::RenderSyntheticViews(o, {0, 3, 7});
  ASSERT_EQ(views.size(), 3u);
  for (const View& v : views) {
    ASSERT_FALSE(v.labels.empty());
    ASSERT_FALSE(v.depth.empty());
    const RenderedView r = scene.Render(v.camera, v.cam_from_world);
    ConfusionMatrix m;
    m.AddImages(v.labels, r.labels);
    const double oa = m.Scores().overall_accuracy;
    EXPECT_GT(oa, 0.999) << "camera " << v.cam;
    size_t both = 0, close = 0;
    for (size_t i = 0; i < v.depth.size(); ++i) {
      const float a = v.depth.data()[i], b = r.depth.data()[i];
      if (a > 0 && b > 0) {
        ++both;
        close += std::abs(a - b) <= 1e-3f * a;
      }
    }
    EXPECT_GT(both, v.depth.size() / 2) << "camera " << v.cam;
    EXPECT_GT(static_cast<double>(close) / both, 0.999) << "camera " << v.cam;
    std::printf("camera %d: label agreement %.5f, depth within 0.1%%: %.5f of %zu pixels\n", v.cam, oa,
                static_cast<double>(close) / both, both);
  }
}

TEST(GardenEval, GtCloudLiesOnTheGardenSurface) {
  const TriangleMesh mesh = GardenMesh(true);
  const PointCloud gt = synth::SampleGardenCloud(Garden1(), 0.05);
  ASSERT_GT(gt.size(), 10000u);
  ASSERT_EQ(gt.labels.size(), gt.size());
  EvalMeshOptions o;
  o.rdms.density_per_m2 = 400;  // 5 cm, like the GT spacing here
  const MeshEvalReport r = EvaluateMesh(gt, mesh, o);
  EXPECT_LT(r.table4.full.gt_to_rec.max, 1e-4);
  EXPECT_LT(r.table4.full.gt_to_rec.quantile, 1e-5);
  EXPECT_GT(r.table4.full.rec_to_gt.count, 0u);
  ASSERT_TRUE(r.rdms.has_value());
  EXPECT_EQ(r.rdms->completeness, 1.0);
  ASSERT_TRUE(r.table5.has_value());
  // Nearest-vertex labels on a mesh whose vertices are far sparser than the GT: mostly right,
  // wrong near class borders.
  EXPECT_GT(r.table5->full.overall_accuracy, 0.8);
  std::printf("%zu GT points: GT->mesh max %.2e m, Table 5 OA %.4f, mean IoU %.4f\n", gt.size(),
              r.table4.full.gt_to_rec.max, r.table5->full.overall_accuracy, r.table5->full.mean_iou);
}

}  // namespace
}  // namespace geosem::eval
