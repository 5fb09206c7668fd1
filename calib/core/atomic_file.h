// Writing output files so that a reader never sees half of one.
//
// WriteFileAtomically writes the contents to a temporary file beside the
// target (same directory, so the same file system), fsyncs it and renames it
// over the target: another process sees the old file or the new one, never a
// truncated mix, and a crash mid-write leaves the old file intact. On failure
// the temporary is removed and mmcal::InputError names the path and the
// reason. EnsureDirectory creates an output directory (and its parents).
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace mmcal {

// Replaces (or creates) `path` with `contents`. The temporary is
// `path + ".tmp.<pid>"`. New files get mode 0666 minus the umask. Throws
// InputError ("<path>: cannot write file: <reason>") when the directory is
// missing, is not a directory, is not writable, the target is a device, FIFO
// or socket (it would be replaced by a regular file), or any write, fsync or
// rename fails; nothing is left behind in that case and an existing target is
// untouched.
void WriteFileAtomically(const std::string& path, const std::string& contents);

// Several files as one step: every temporary is written and fsynced before
// the first rename, so a failure while writing (a full disk, a missing
// directory) leaves every target untouched, and so does a target that is a
// directory (checked after the data is written, before the first rename).
// Only a rename that fails otherwise, after all the data is safely on
// disk, can leave the earlier targets replaced.
void WriteFilesAtomically(
    const std::vector<std::pair<std::string, std::string>>& path_and_contents);

// Creates `dir` and any missing parents; does nothing if it already is a
// directory (a symlink to one counts). Throws InputError if `dir` is empty,
// exists but is not a directory, or cannot be created.
void EnsureDirectory(const std::string& dir);

// Checks, before any work is done, that `path` can be written as an output
// file: not empty, not an existing directory, every path component at most
// NAME_MAX bytes (the file's name short enough for the temporary's
// ".tmp.<pid>" suffix), and its folder an existing directory or one that
// EnsureParentDirectory can create (no part of it an existing file, no
// symlink loop). Throws InputError "<path>: cannot write file: <reason>".
void RequireOutputFilePath(const std::string& path);

// The same for an output directory: `dir` is an existing directory or can be
// created with its parents.
void RequireOutputDirectoryPath(const std::string& dir);

// EnsureDirectory on the folder that holds `file` (nothing for a bare file
// name): the commands that write one file create its folder as the
// commands that write a folder do.
void EnsureParentDirectory(const std::string& file);

}  // namespace mmcal
