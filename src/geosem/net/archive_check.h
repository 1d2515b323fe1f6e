// A structural check of a LibTorch archive (a zip file of pickles and tensor records) before
// LibTorch reads it (LibTorch-free header and source).
//
// LibTorch 1.13 trusts the sizes and indices a file declares: a corrupt or hostile archive can make
// its unpickler resize the memo table to billions of entries (28-68 GB in one allocation; found by
// fuzz_model) or read a record of many GB. On a large machine such a request succeeds and is then
// filled, so the process swaps or is killed instead of failing. This check reads the zip
// directory, checksums every record and walks every pickle without building anything (one pass
// over the file, constant memory but for the pickles), and rejects:
//   - a file that is not a zip archive, or whose directory or records lie outside the file;
//   - a record whose CRC-32 (of its bytes, or of what its deflated bytes inflate to) does not
//     match the directory's, or that does not inflate to its declared size (LibTorch 1.13 does
//     not check: a damaged code/ record crashed its TorchScript parser, found by fuzz_model);
//   - a compressed record whose declared size is beyond what deflate can give (1032:1);
//   - a pickle whose length fields run past its end, whose memo index is beyond the objects it has
//     memoised so far (pickle writers number them 0, 1, 2, ...), with an opcode LibTorch does not
//     read, or without its STOP.
// A file crafted to pass (right checksums) can still reach LibTorch's parsers; damage cannot.
// A file that passes may still be wrong in other ways: LibTorch's own errors and geosem's meta and
// weight checks come next (model_file.cc).
#pragma once

#include <string>

namespace geosem::net {

// Throws geosem::Error "<path>: not a readable model file (<what is wrong>)".
void CheckTorchArchive(const std::string& path);

// The same over bytes in memory (tests, fuzzing); `where` names them in the message.
void CheckTorchArchiveBytes(const std::string& bytes, const std::string& where);

// Tests and fuzzing: rewrites the CRC-32 of every stored record (directory and local header) to
// match its bytes, so that an edited archive reaches the checks after the checksum. False (bytes
// unchanged or partly rewritten) when the zip directory cannot be read.
bool RecomputeTorchArchiveCrcs(std::string* bytes);

}  // namespace geosem::net
