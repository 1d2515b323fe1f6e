// NumPy .npy files (format version 1.0: magic, a Python-dict header padded to 64 bytes, then the
// raw little-endian array in C order), for handing arrays to NumPy / SciPy (the ESDF benchmark).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace geosem::io {

// Writes `data` (C order, shape[0] slowest) atomically. dtype: "|u1" (uint8) or "<f4" (float32);
// data.size() bytes must equal the product of `shape` times the element size.
void WriteNpy(const std::string& path, const void* data, size_t bytes, const std::string& dtype,
              const std::vector<size_t>& shape);
// Reads the header of an .npy file: dtype and shape (geosem::Error naming the file if it is not one).
void ReadNpyHeader(const std::string& path, std::string* dtype, std::vector<size_t>* shape,
                   size_t* data_offset);

}  // namespace geosem::io
