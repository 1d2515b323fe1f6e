// geosem as a library: the online pipeline on a 3DRMS-layout sequence in ~30 lines.
//
//   build/examples/map_sequence SEQUENCE_DIR OUT_MESH.ply [depth] [labels]
//
// depth: net | sgbm | elas | gt (default net), labels: net | gt | none (default net). Frames are
// fed one stereo pair at a time, as a robot would; the mesh is current after every pair.
#include <cstdio>
#include <string>

#include "geosem/core/error.h"
#include "geosem/io/rdms.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/mapper.h"
#include "geosem/pipeline/sequence_source.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s SEQUENCE_DIR OUT_MESH.ply [net|sgbm|elas|gt] [net|gt|none]\n", argv[0]);
    return 2;
  }
  try {
    geosem::pipeline::MapperOptions options;  // the paper's best setting: network, gradient filter, 3 cm
    if (argc > 3) options.depth = geosem::pipeline::ParseDepthSource(argv[3]);
    if (argc > 4) options.labels = geosem::pipeline::ParseLabelSource(argv[4]);
    geosem::pipeline::Mapper mapper(options);

    const geosem::io::Sequence seq = geosem::io::Sequence::Open(argv[1]);
    geosem::pipeline::SequenceSourceOptions source_options;  // all five pairs of the rig
    geosem::pipeline::SequenceSource source(seq, source_options);
    geosem::pipeline::FrameInput input;
    while (source.Next(&input)) {
      const geosem::pipeline::FrameReport r = mapper.Process(std::move(input));
      std::printf("%s: %.0f ms (stereo %.0f, network %.0f, fuse %.0f), %zu pixels fused\n", r.where.c_str(),
                  r.times.frame_ms, r.times.stereo_ms, r.times.net_ms, r.times.integrate_ms + r.times.mesh_ms,
                  r.integrate.pixels_used);
    }
    const geosem::TriangleMesh mesh = mapper.Finish();
    geosem::WriteLabelledMeshPly(argv[2], mesh);
    std::printf("%zu vertices, %zu faces -> %s\n", mesh.num_vertices(), mesh.num_faces(), argv[2]);
    return 0;
  } catch (const geosem::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}
