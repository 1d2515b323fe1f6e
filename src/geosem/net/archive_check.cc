#include "geosem/net/archive_check.h"

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <zlib.h>

#include "geosem/core/error.h"

namespace geosem::net {

namespace {

// Random access to the archive's bytes: Read(offset, n) returns exactly n bytes or throws.
class Bytes {
 public:
  using Reader = std::function<bool(uint64_t offset, uint64_t n, std::string* out)>;
  Bytes(uint64_t size, Reader reader) : size_(size), reader_(std::move(reader)) {}
  uint64_t size() const { return size_; }
  std::string Read(uint64_t offset, uint64_t n, const char* what) const {
    if (offset > size_ || n > size_ - offset) Fail(what, " lies outside the file");
    std::string out;
    if (!reader_(offset, n, &out)) Fail("cannot read ", what);
    return out;
  }

 private:
  uint64_t size_;
  Reader reader_;
};

uint64_t Le(const std::string& s, size_t at, int bytes) {
  uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + i]);
  return v;
}

struct Entry {
  std::string name;
  uint32_t method = 0, crc = 0;
  uint64_t compressed = 0, uncompressed = 0, local_offset = 0;
  uint64_t directory_offset = 0;  // where its directory entry starts in the file
};

// Zip64 extended information (extra field 0x0001): the 8-byte values of the fields that are
// 0xFFFFFFFF in the fixed header, in this order.
void ApplyZip64Extra(const std::string& extra, Entry* e, bool u_big, bool c_big, bool o_big) {
  size_t p = 0;
  while (p + 4 <= extra.size()) {
    const uint64_t id = Le(extra, p, 2), len = Le(extra, p + 2, 2);
    if (p + 4 + len > extra.size()) Fail("a zip extra field runs past its record");
    if (id == 1) {
      size_t q = p + 4;
      auto take = [&](uint64_t* dst) {
        if (q + 8 > p + 4 + len) Fail("a zip64 extra field is too short");
        *dst = Le(extra, q, 8);
        q += 8;
      };
      if (u_big) take(&e->uncompressed);
      if (c_big) take(&e->compressed);
      if (o_big) take(&e->local_offset);
      return;
    }
    p += 4 + len;
  }
  if (u_big || c_big || o_big) Fail("a zip entry lacks its zip64 sizes");
}

std::vector<Entry> ReadDirectory(const Bytes& f) {
  // End of central directory: 22 bytes plus a comment of up to 65535 bytes, at the end.
  if (f.size() < 22) Fail("too short for a zip archive (", f.size(), " bytes)");
  const uint64_t tail_n = std::min<uint64_t>(f.size(), 22 + 65535);
  const std::string tail = f.Read(f.size() - tail_n, tail_n, "the zip directory");
  size_t eocd = std::string::npos;
  for (size_t i = tail.size() - 22 + 1; i-- > 0;)
    if (Le(tail, i, 4) == 0x06054b50 && i + 22 + Le(tail, i + 20, 2) == tail.size()) {
      eocd = i;
      break;
    }
  if (eocd == std::string::npos) Fail("not a zip archive (no end-of-directory record)");
  const uint64_t eocd_at = f.size() - tail_n + eocd;
  uint64_t count = Le(tail, eocd + 10, 2), cd_size = Le(tail, eocd + 12, 4), cd_offset = Le(tail, eocd + 16, 4);
  if (count == 0xFFFF || cd_size == 0xFFFFFFFF || cd_offset == 0xFFFFFFFF) {
    // Zip64: a locator (20 bytes) right before the record points at the zip64 record (56 bytes).
    if (eocd_at < 20) Fail("a zip64 archive without its locator");
    const std::string loc = f.Read(eocd_at - 20, 20, "the zip64 locator");
    if (Le(loc, 0, 4) != 0x07064b50) Fail("a zip64 archive without its locator");
    const std::string rec = f.Read(Le(loc, 8, 8), 56, "the zip64 directory record");
    if (Le(rec, 0, 4) != 0x06064b50) Fail("the zip64 directory record is damaged");
    count = Le(rec, 32, 8);
    cd_size = Le(rec, 40, 8);
    cd_offset = Le(rec, 48, 8);
  }
  if (cd_offset > eocd_at || cd_size > eocd_at - cd_offset) Fail("the zip directory lies outside the file");
  // Each directory entry is at least 46 bytes: the count cannot exceed what the directory holds.
  if (count > cd_size / 46) Fail("the zip directory declares ", count, " entries in ", cd_size, " bytes");
  const std::string cd = f.Read(cd_offset, cd_size, "the zip directory");
  std::vector<Entry> entries;
  entries.reserve(count);
  size_t p = 0;
  for (uint64_t k = 0; k < count; ++k) {
    if (p + 46 > cd.size() || Le(cd, p, 4) != 0x02014b50) Fail("zip directory entry ", k, " is damaged");
    Entry e;
    e.directory_offset = cd_offset + p;
    e.method = static_cast<uint32_t>(Le(cd, p + 10, 2));
    e.crc = static_cast<uint32_t>(Le(cd, p + 16, 4));
    e.compressed = Le(cd, p + 20, 4);
    e.uncompressed = Le(cd, p + 24, 4);
    const uint64_t name_n = Le(cd, p + 28, 2), extra_n = Le(cd, p + 30, 2), comment_n = Le(cd, p + 32, 2);
    e.local_offset = Le(cd, p + 42, 4);
    if (p + 46 + name_n + extra_n + comment_n > cd.size()) Fail("zip directory entry ", k, " runs past the directory");
    e.name = cd.substr(p + 46, name_n);
    ApplyZip64Extra(cd.substr(p + 46 + name_n, extra_n), &e, e.uncompressed == 0xFFFFFFFF,
                    e.compressed == 0xFFFFFFFF, e.local_offset == 0xFFFFFFFF);
    p += 46 + name_n + extra_n + comment_n;
    entries.push_back(std::move(e));
  }
  return entries;
}

// Where an entry's data starts (after its local header), checked to lie inside the file.
uint64_t DataOffset(const Bytes& f, const Entry& e) {
  const std::string what = "record '" + e.name + "'";
  const std::string h = f.Read(e.local_offset, 30, what.c_str());
  if (Le(h, 0, 4) != 0x04034b50) Fail(what, ": its local header is damaged");
  const uint64_t start = e.local_offset + 30 + Le(h, 26, 2) + Le(h, 28, 2);
  if (start > f.size() || e.compressed > f.size() - start) Fail(what, " lies outside the file");
  if (e.method == 0 && e.compressed != e.uncompressed)
    Fail(what, ": stored with ", e.compressed, " bytes but declares ", e.uncompressed);
  // Deflate cannot expand more than about 1032:1.
  if (e.method != 0 && e.uncompressed / 1032 > e.compressed + 1)
    Fail(what, ": declares ", e.uncompressed, " bytes from ", e.compressed, " compressed");
  return start;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Walks a pickle (protocols 0-4 as far as LibTorch 1.13's unpickler reads them) without building
// anything: every length must fit in what is left, every memo index must refer to an object
// memoised so far (or the next one), and it must end with STOP.
void WalkPickle(const std::string& p, const std::string& what) {
  size_t i = 0;
  uint64_t memo_next = 0;  // one past the highest memo index written so far
  auto need = [&](uint64_t n) {
    if (n > p.size() - i) Fail(what, ": a pickle field of ", n, " bytes runs past its end");
  };
  auto arg = [&](int bytes) {
    need(bytes);
    const uint64_t v = Le(p, i, bytes);
    i += bytes;
    return v;
  };
  auto skip_counted = [&](int len_bytes) {  // a length of len_bytes, then that many bytes
    const uint64_t n = arg(len_bytes);
    need(n);
    i += n;
  };
  auto line = [&] {
    const size_t nl = p.find('\n', i);
    if (nl == std::string::npos) Fail(what, ": a pickle text field has no end");
    i = nl + 1;
  };
  auto put = [&](uint64_t id) {
    if (id > memo_next) Fail(what, ": pickle memo index ", id, " skips ahead of the ", memo_next, " objects stored");
    if (id == memo_next) ++memo_next;
  };
  auto get = [&](uint64_t id) {
    if (id >= memo_next) Fail(what, ": pickle memo index ", id, " refers to nothing stored");
  };
  while (i < p.size()) {
    const unsigned char op = static_cast<unsigned char>(p[i++]);
    switch (op) {
      case 0x80: arg(1); break;                       // PROTO
      case 0x95: arg(8); break;                       // FRAME
      case 'c': line(); line(); break;                // GLOBAL module\nname\n
      case 'q': put(arg(1)); break;                   // BINPUT
      case 'r': put(arg(4)); break;                   // LONG_BINPUT
      case 0x94: put(memo_next); break;               // MEMOIZE
      case 'h': get(arg(1)); break;                   // BINGET
      case 'j': get(arg(4)); break;                   // LONG_BINGET
      case 'J': arg(4); break;                        // BININT
      case 'K': arg(1); break;                        // BININT1
      case 'M': arg(2); break;                        // BININT2
      case 'G': arg(8); break;                        // BINFLOAT
      case 0x8a: skip_counted(1); break;              // LONG1
      case 'X': case 'B': case 'T':                   // BINUNICODE, BINBYTES, BINSTRING
        skip_counted(4);
        break;
      case 0x8c: case 'C': case 'U':                  // SHORT_BINUNICODE, SHORT_BINBYTES, SHORT_BINSTRING
        skip_counted(1);
        break;
      case '.': return;                               // STOP
      case '(': case ')': case ']': case '}': case 't': case 0x85: case 0x86: case 0x87:
      case 'a': case 'e': case 's': case 'u': case 'l': case 'd': case 'N': case 0x88: case 0x89:
      case 'Q': case 'R': case 'b': case 0x81: case 0x93: case '0': case '1': case '2':
        break;                                        // no argument
      default:
        Fail(what, ": unknown pickle opcode 0x", "0123456789abcdef"[op >> 4], "0123456789abcdef"[op & 15],
             " at byte ", i - 1);
    }
  }
  Fail(what, ": the pickle has no STOP (truncated)");
}

// The CRC-32 of a stored record, read in chunks; `keep` (optional) receives its bytes.
uint32_t StoredCrc(const Bytes& f, uint64_t start, uint64_t size, std::string* keep) {
  uLong crc = crc32(0L, Z_NULL, 0);
  for (uint64_t at = 0; at < size;) {
    const uint64_t n = std::min<uint64_t>(size - at, 1 << 20);
    const std::string chunk = f.Read(start + at, n, "a record");
    crc = crc32(crc, reinterpret_cast<const Bytef*>(chunk.data()), static_cast<uInt>(n));
    if (keep) keep->append(chunk);
    at += n;
  }
  return static_cast<uint32_t>(crc);
}

// Inflates a deflated record (LibTorch deflates its code/ files) in chunks, checking that it gives
// exactly the declared size, and returns the CRC-32 of what it gives; `keep` (optional) receives it.
uint32_t InflatedCrc(const Bytes& f, uint64_t start, const Entry& e, std::string* keep) {
  const std::string what = "record '" + e.name + "'";
  z_stream z{};
  if (inflateInit2(&z, -MAX_WBITS) != Z_OK) Fail("cannot inflate ", what);
  uLong crc = crc32(0L, Z_NULL, 0);
  uint64_t in_at = 0, out_n = 0;
  std::string in, out(1 << 16, '\0');
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    if (z.avail_in == 0 && in_at < e.compressed) {
      const uint64_t n = std::min<uint64_t>(e.compressed - in_at, 1 << 20);
      in = f.Read(start + in_at, n, what.c_str());
      in_at += n;
      z.next_in = reinterpret_cast<Bytef*>(in.data());
      z.avail_in = static_cast<uInt>(n);
    }
    z.next_out = reinterpret_cast<Bytef*>(out.data());
    z.avail_out = static_cast<uInt>(out.size());
    rc = inflate(&z, Z_NO_FLUSH);
    const uint64_t got = out.size() - z.avail_out;
    out_n += got;
    if (rc != Z_OK && rc != Z_STREAM_END) break;
    if (out_n > e.uncompressed) break;
    crc = crc32(crc, reinterpret_cast<const Bytef*>(out.data()), static_cast<uInt>(got));
    if (keep) keep->append(out.data(), got);
    if (rc == Z_OK && got == 0 && z.avail_in == 0 && in_at >= e.compressed) break;  // input ended early
  }
  inflateEnd(&z);
  if (rc != Z_STREAM_END || out_n != e.uncompressed)
    Fail(what, ": its compressed data is damaged (the file is damaged)");
  return static_cast<uint32_t>(crc);
}

// The CRC-32 of a record's content (stored or deflated: method 0 or 8), in one pass.
uint32_t ContentCrc(const Bytes& f, uint64_t start, const Entry& e, std::string* keep = nullptr) {
  return e.method == 0 ? StoredCrc(f, start, e.compressed, keep) : InflatedCrc(f, start, e, keep);
}

void Check(const Bytes& f) {
  const std::vector<Entry> entries = ReadDirectory(f);
  if (entries.empty()) Fail("an empty zip archive");
  for (const Entry& e : entries) {
    const uint64_t start = DataOffset(f, e);
    const std::string what = "record '" + e.name + "'";
    if (e.method != 0 && e.method != 8) Fail(what, ": unknown zip compression method ", e.method);
    // LibTorch 1.13 does not compare checksums, and a damaged code/ record can crash its
    // TorchScript parser (a SEGV found by fuzz_model): every record's CRC-32 must match. A pickle
    // is kept from that one pass and walked.
    const bool pickle = EndsWith(e.name, ".pkl") || EndsWith(e.name, ".debug_pkl");
    if (pickle && e.uncompressed > (uint64_t{1} << 28)) Fail(what, ": a pickle of ", e.uncompressed, " bytes");
    std::string content;
    if (ContentCrc(f, start, e, pickle ? &content : nullptr) != e.crc)
      Fail(what, " fails its CRC-32 check (the file is damaged)");
    if (pickle) WalkPickle(content, what);
  }
}

Bytes InMemory(const std::string& bytes) {
  return Bytes(bytes.size(), [&bytes](uint64_t offset, uint64_t n, std::string* out) {
    *out = bytes.substr(offset, n);
    return true;
  });
}

}  // namespace

bool RecomputeTorchArchiveCrcs(std::string* bytes) {
  try {
    const Bytes f = InMemory(*bytes);
    for (const Entry& e : ReadDirectory(f)) {
      if (e.method != 0 && e.method != 8) continue;
      const uint32_t crc = ContentCrc(f, DataOffset(f, e), e);
      for (int k = 0; k < 4; ++k) {
        (*bytes)[e.directory_offset + 16 + k] = static_cast<char>((crc >> (8 * k)) & 0xFF);
        (*bytes)[e.local_offset + 14 + k] = static_cast<char>((crc >> (8 * k)) & 0xFF);
      }
    }
    return true;
  } catch (const Error&) {
    return false;
  }
}

void CheckTorchArchiveBytes(const std::string& bytes, const std::string& where) {
  try {
    Check(InMemory(bytes));
  } catch (const Error& e) {
    throw Error(where + ": not a readable model file (" + e.what() + ")");
  }
}

void CheckTorchArchive(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  GEOSEM_CHECK(in, path, ": cannot open the model file");
  const auto end = in.tellg();
  GEOSEM_CHECK(end >= 0, path, ": cannot read the model file");
  try {
    Check(Bytes(static_cast<uint64_t>(end), [&](uint64_t offset, uint64_t n, std::string* out) {
      out->resize(n);
      in.seekg(static_cast<std::streamoff>(offset));
      in.read(out->data(), static_cast<std::streamsize>(n));
      return static_cast<uint64_t>(in.gcount()) == n;
    }));
  } catch (const Error& e) {
    throw Error(path + ": not a readable model file (" + e.what() + ")");
  }
}

}  // namespace geosem::net
