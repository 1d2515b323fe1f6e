// Map save/load: a versioned, checksummed binary file ("GSTSDF" format, extension .gstsdf).
//
// Layout (all integers little-endian):
//   offset 0   char[8]  magic "GSTSDF\r\n" (the CR LF catches text-mode mangling)
//          8   uint32   format version (kMapFormatVersion)
//         12   uint32   header bytes that follow (so later versions can append fields)
//         16   double   voxel_size
//         24   uint32   semantic fusion (0 average, 1 bayesian)
//         28   uint32   num_classes C
//         32   uint64   num_blocks N
//         40   uint8[C] class ids
//   version 2 adds, after the class ids:
//       40+C   uint32   metadata bytes M
//       44+C   char[M]  metadata: UTF-8 JSON written by the pipeline (how the map was made and
//                       from what: truncation, range, weighting, weight cap, class names, the
//                       sequences and frames fused; opaque to map/). Version 1 files read with "".
//   version 3 adds, after the metadata:
//     44+C+M   uint32   evidence_views (the evidence filter's view rule, 0 = off)
//     48+C+M   double   evidence_views_bonus (TsdfMapOptions)
//   body: N blocks in ascending block-key order, each
//         int32 x, y, z; int16 distance[512]; uint16 weight[512]; uint16 sem_weight[512];
//         version 3: uint8 views[512]; uint16 scores[512 * C]
//   Versions 1 and 2 read with views 0 and the view rule off: their evidence is their weight.
//   footer: uint32 CRC-32 (IEEE 802.3 polynomial) of every byte before it.
// The file is written atomically (core/fs.h). Blocks are written in key order, so the same map
// gives the same bytes whatever order its blocks were allocated in.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "geosem/map/tsdf_map.h"

namespace geosem {

inline constexpr uint32_t kMapFormatVersion = 3;  // written; versions 1 to 3 are read
inline constexpr const char* kMapFileExtension = ".gstsdf";

// Serialises / parses the format above. `name` is used in error messages; `metadata` (may be
// null when parsing) is the JSON text of versions 2-3 ("" for version 1 files).
std::vector<uint8_t> SerializeMap(const TsdfMap& map, const std::string& metadata = "");
TsdfMap DeserializeMap(const std::vector<uint8_t>& bytes, const std::string& name, std::string* metadata = nullptr);

// The one serialiser behind SerializeMap and SaveMap: hands the file's bytes to `sink` in pieces
// (null: nothing handed out) and returns the CRC-32 of all bytes before the footer (the footer's
// value). With metadata "" that CRC identifies the map's content (geosem map info).
uint32_t WriteMapBytes(const TsdfMap& map, const std::string& metadata,
                       const std::function<void(const uint8_t*, size_t)>& sink);

// Throws geosem::Error "<path>: <what is wrong>" for a missing, truncated or corrupt file.
void SaveMap(const std::string& path, const TsdfMap& map, const std::string& metadata = "");
TsdfMap LoadMap(const std::string& path, std::string* metadata = nullptr);

// CRC-32 (reflected, polynomial 0xEDB88320), as used by zlib and PNG.
uint32_t Crc32(const uint8_t* data, size_t size, uint32_t crc = 0);

}  // namespace geosem
