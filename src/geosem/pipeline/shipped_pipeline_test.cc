// The whole pipeline with the shipped network (models/multitask_3way_unc.pt, the default, 240x180) on a short rendered
// sequence of held-out garden 0288: SGBM -> network depth + class probabilities -> filters ->
// fusion, against the GT cloud and against GT depth fused on the same frames. Thresholds have a
// margin below what was measured (in the messages). Also: the overlapped run equals the
// sequential one with the network in the chain.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "geosem/core/class_table.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/eval/class_colors.h"
#include "geosem/eval/mesh_eval.h"
#include "geosem/eval/point_index.h"
#include "geosem/io/ply.h"
#include "geosem/io/rdms.h"
#include "geosem/map/map_io.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/mapper.h"
#include "geosem/pipeline/sequence_source.h"
#include "geosem/stereo/raw_depth.h"
#include "geosem/synth/synth.h"

namespace geosem::pipeline {
namespace {

#ifdef GEOSEM_HAVE_TORCH

struct Result {
  TriangleMesh sub;
  double accuracy = 0;       // fraction of submission vertices within 5 cm of the GT cloud
  double completeness = 0;   // fraction of GT points within 5 cm of the submission mesh
  double agreement = 0;      // fraction of labelled submission vertices with the nearest GT label
  std::string map_bytes;
};

Result RunOn(const io::Sequence& seq, const PointCloud& gt, const MapperOptions& o, const std::string& tmp,
             const std::string& name) {
  Mapper m(o);
  SequenceSource src(seq, SequenceSourceOptions{});
  m.ProcessStream([&](FrameInput* in) { return src.Next(in); }, [](FrameReport&) {});
  Result r;
  TriangleMesh mesh = m.Finish();
  SaveMap(tmp + "/" + name + kMapFileExtension, m.map());
  r.map_bytes = ReadFileText(tmp + "/" + name + kMapFileExtension);
  r.sub = MakeSubmissionMesh(mesh);
  eval::LabelsFromClassColors(&r.sub, name);
  eval::EvalMeshOptions eo;
  eo.run_protocol = false;
  const eval::MeshEvalReport rep = eval::EvaluateMesh(gt, r.sub, eo);
  r.accuracy = rep.table4.full.rec_to_gt.frac_below;
  r.completeness = rep.table4.full.gt_to_rec.frac_below;
  eval::PointIndex index(gt.points);
  const std::vector<int64_t> nn = index.NearestIndices(r.sub.vertices);
  std::vector<uint8_t> vl(r.sub.num_vertices(), 0);
  for (size_t f = 0; f < r.sub.faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      if (!vl[r.sub.faces[f][k]]) vl[r.sub.faces[f][k]] = r.sub.face_labels[f];
  size_t ok = 0, n = 0;
  for (size_t i = 0; i < nn.size(); ++i)
    if (vl[i]) ++n, ok += ClassTable::ToChallengeId(gt.labels[nn[i]]) == vl[i];
  r.agreement = n ? double(ok) / n : 0;
  return r;
}

TEST(ShippedPipeline, HeldOutGardenAccuracyCompletenessLabels) {
  const testing::TempDir tmp("shipped_pipeline");
  synth::SynthOptions so;
  so.scene = 288;  // held out from training
  so.frames = 3;
  so.gt_spacing_m = 0.02;
  so.show_progress = false;
  synth::WriteSyntheticDataset(tmp.path(), so);
  const io::Sequence seq = io::Sequence::Open(tmp.path() + "/" + so.SequenceName());
  const PointCloud gt = io::ReadPlyPointCloud(io::GtModelPath(tmp.path(), so.SceneName()));

  MapperOptions net;  // the defaults (the paper's best setting), but for the evidence filter:
  net.min_weight = 2;  // 3 rig positions see few surfaces 4 times
  const Result r = RunOn(seq, gt, net, tmp.path(), "net");
  MapperOptions ref;
  ref.depth = DepthSource::kGt;
  ref.labels = LabelSource::kGt;
  ref.filter = filter::DepthFilterOptions::Preset("none");
  ref.min_weight = 2;
  const Result g = RunOn(seq, gt, ref, tmp.path(), "gt");
  std::printf("shipped pipeline, 0288, 3 rig positions: %.3f of mesh vertices within 5 cm (GT depth %.3f), "
              "completeness %.3f = %.0f%% of GT depth's %.3f, label agreement %.3f\n",
              r.accuracy, g.accuracy, r.completeness, 100 * r.completeness / g.completeness, g.completeness,
              r.agreement);
  RecordProperty("accuracy_5cm", std::to_string(r.accuracy));
  RecordProperty("completeness_vs_gt", std::to_string(r.completeness / g.completeness));
  RecordProperty("label_agreement", std::to_string(r.agreement));
  EXPECT_GT(r.sub.num_faces(), 10000u);
  EXPECT_GE(r.accuracy, 0.83);   // measured 0.880 (the 160x120 model: 0.856)
  EXPECT_GE(r.completeness / g.completeness, 0.82);  // measured 0.89 (160x120 model: 0.88)
  EXPECT_GE(r.agreement, 0.93);  // measured 0.971 (160x120 model: 0.966)

  // Overlapped and sequential runs give the same map with the network in the chain.
  MapperOptions seq_opts = net;
  seq_opts.overlap = false;
  const Result s = RunOn(seq, gt, seq_opts, tmp.path(), "net_sequential");
  EXPECT_TRUE(s.map_bytes == r.map_bytes);
}

TEST(ShippedPipeline, StereoAgreementFusesOnlyNetworkDepthWithinTheThresholdOfAnIndependentElasRun) {
  const testing::TempDir tmp("shipped_agreement");
  synth::SynthOptions so;
  so.scene = 288;
  so.frames = 1;
  so.write_gt_model = false;
  so.show_progress = false;
  synth::WriteSyntheticDataset(tmp.path(), so);
  const io::Sequence seq = io::Sequence::Open(tmp.path() + "/" + so.SequenceName());
  MapperOptions o;
  o.filter = filter::DepthFilterOptions::Preset("none");
  o.filter.max_stereo_disagreement = 0.1;
  o.check_stereo = "elas";  // the shipped model is SGBM-fed: ELAS runs beside it
  o.incremental = false;
  Mapper m(o);
  SequenceSource src(seq, SequenceSourceOptions{});
  stereo::RawDepthOptions elas;
  elas.method = "elas";
  FrameInput in;
  size_t disagreeing = 0, checked = 0;
  while (src.Next(&in)) {
    const DepthImage ref = stereo::ComputeRawDepth(in.pair, elas, in.where);  // the reference ELAS run
    const FrameReport r = m.Process(std::move(in));
    ASSERT_TRUE(r.fused_depth.SameSize(ref.width(), ref.height()));
    disagreeing += r.filter.removed_disagreeing;
    for (size_t i = 0; i < ref.size(); ++i) {
      const float d = r.fused_depth.data()[i], e = ref.data()[i], n = r.depth.data()[i];
      if (e > 0) {
        ++checked;
        // Fused exactly where the network's depth is within 10 % of ELAS's (and not sky).
        if (d > 0) {
          EXPECT_LE(std::fabs(d - e), 0.1f * e * (1 + 1e-5f)) << r.where << " pixel " << i;
        }
        if (std::fabs(n - e) > 0.1f * e * (1 + 1e-5f)) {
          EXPECT_EQ(d, 0.f) << r.where << " pixel " << i;
        }
      }
    }
  }
  EXPECT_GT(checked, 100000u);
  EXPECT_GT(disagreeing, 1000u);  // the step removes something real
  EXPECT_LT(disagreeing, checked / 4);
}

#else
TEST(ShippedPipeline, NeedsLibTorch) { GTEST_SKIP() << "built without LibTorch (GEOSEM_WITH_TORCH=OFF)"; }
#endif

}  // namespace
}  // namespace geosem::pipeline
