#pragma once
// Atomic file output and stage manifests (self-describing JSON files with a format name and
// version).
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

namespace gh {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// Writes through `write_to(temp_path)` then renames the temporary file onto `path`, so a killed run
// never leaves a half file under the final name. Creates the parent folder. On failure the
// temporary file is removed and the error rethrown.
void WriteAtomic(const fs::path& path,
                 const std::function<void(const fs::path& temp_path)>& write_to);
void WriteTextAtomic(const fs::path& path, const std::string& text);
// The same for bytes made in memory: every write, the fsync and the close are checked, so a full
// disk ends in an Error that names `path` and says "no space left on device", with no temporary
// file left and the previous file (if any) untouched.
void WriteBytesAtomic(const fs::path& path, const std::string& bytes);

// Our temporaries are named `<final>.tmp<pid>_<n><ext>`: never inputs of a stage.
bool IsTempName(const fs::path& path);
// Removes the temporaries in `dir` (not recursive) whose writing process no longer runs, so a
// killed run's leftovers go at the next start; returns how many were removed.
int RemoveStaleTemps(const fs::path& dir);
// Proves `dir` can be made and written (creating it and a probe file, then removing both, and
// the parent folders it made), so a stage finds an impossible --out before its work, not after,
// and leaves nothing behind when it then refuses its inputs. Throws OptionError on `option`.
void RequireWritableDir(const fs::path& dir, const std::string& option);

// A digest of a file's bytes (its size and FNV-1a 64, "<size>:<hex>"), which a stage's manifest
// records for each of its files so that readers detect files of another or an interrupted run.
std::string FileDigest(const fs::path& path);
std::string ReadText(const fs::path& path);  // throws InputError when missing or unreadable

// JSON with doubles at full round-trip precision.
void WriteJsonAtomic(const fs::path& path, const Json& json);
Json ReadJson(const fs::path& path);  // throws InputError with the path and the parse error

// Typed field access with errors that name the file and the key.
template <typename T>
T JsonGet(const Json& json, const std::string& key, const fs::path& source);

void RequireFile(const fs::path& path, const std::string& what);  // InputError if not a file
void RequireDir(const fs::path& path, const std::string& what);   // InputError if not a folder

}  // namespace gh

#include "base/fileio_inl.h"
