#include "geosem/io/npy.h"

#include <cstring>
#include <fstream>
#include <sstream>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"

namespace geosem::io {
namespace {
size_t ElementSize(const std::string& dtype) {
  if (dtype == "|u1") return 1;
  if (dtype == "<f4") return 4;
  Fail("npy: unsupported dtype '", dtype, "' (|u1 or <f4)");
}
}  // namespace

void WriteNpy(const std::string& path, const void* data, size_t bytes, const std::string& dtype,
              const std::vector<size_t>& shape) {
  size_t count = 1;
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) {
    count *= shape[i];
    dims += (i ? ", " : "") + std::to_string(shape[i]);
  }
  if (shape.size() == 1) dims += ",";  // Python's one-tuple
  GEOSEM_CHECK(count * ElementSize(dtype) == bytes, path, ": npy shape holds ", count * ElementSize(dtype),
               " bytes, data has ", bytes);
  std::string header = "{'descr': '" + dtype + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  // magic (6) + version (2) + header length (2) + header + '\n', a multiple of 64.
  const size_t total = (10 + header.size() + 1 + 63) / 64 * 64;
  header.append(total - 10 - header.size() - 1, ' ');
  header.push_back('\n');
  WriteFileAtomic(path, [&](std::ostream& os) {
    const char magic[8] = {'\x93', 'N', 'U', 'M', 'P', 'Y', 1, 0};
    os.write(magic, 8);
    const uint16_t len = static_cast<uint16_t>(header.size());
    const char lb[2] = {static_cast<char>(len & 0xff), static_cast<char>(len >> 8)};
    os.write(lb, 2);
    os.write(header.data(), static_cast<std::streamsize>(header.size()));
    os.write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
  });
}

void ReadNpyHeader(const std::string& path, std::string* dtype, std::vector<size_t>* shape,
                   size_t* data_offset) {
  std::ifstream in(path, std::ios::binary);
  GEOSEM_CHECK(in.good(), path, ": cannot open");
  char head[10];
  in.read(head, 10);
  GEOSEM_CHECK(in.gcount() == 10 && std::memcmp(head, "\x93NUMPY", 6) == 0 && head[6] == 1, path,
               ": not an .npy file of version 1");
  const size_t len =
      static_cast<uint8_t>(head[8]) | (static_cast<size_t>(static_cast<uint8_t>(head[9])) << 8);
  std::string h(len, '\0');
  in.read(h.data(), static_cast<std::streamsize>(len));
  GEOSEM_CHECK(static_cast<size_t>(in.gcount()) == len, path, ": truncated .npy header");
  const auto d0 = h.find("'descr': '");
  GEOSEM_CHECK(d0 != std::string::npos, path, ": .npy header without descr");
  *dtype = h.substr(d0 + 10, h.find('\'', d0 + 10) - d0 - 10);
  const auto s0 = h.find("'shape': (");
  GEOSEM_CHECK(s0 != std::string::npos, path, ": .npy header without shape");
  std::stringstream ss(h.substr(s0 + 10, h.find(')', s0) - s0 - 10));
  shape->clear();
  std::string tok;
  while (std::getline(ss, tok, ','))
    if (tok.find_first_not_of(' ') != std::string::npos) shape->push_back(std::stoull(tok));
  *data_offset = 10 + len;
}

}  // namespace geosem::io
