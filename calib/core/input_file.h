// Checking an input path before it is opened, so that a missing file, a
// directory, a symlink loop or an over-long name is reported as bad input
// naming the path (docs/cli.md, "Exit codes") rather than escaping as a
// std::filesystem or iostream exception.
#pragma once

#include <string>

namespace mmcal {

// Why `path` cannot be read as a file, in words ("no such file", "is a
// directory, expected a file", "not a regular file", "not readable", or the
// system's reason such as "Too many levels of symbolic links" or "File name
// too long"); "" when it is a readable regular file. Never throws.
std::string InputFileProblem(const std::string& path);

// Throws InputError "<path>: cannot open <what>: <problem>" unless `path` is
// a readable regular file.
void RequireInputFile(const std::string& path, const std::string& what);

// Why `path` cannot be used as an existing directory ("" when it is one);
// never throws.
std::string InputDirectoryProblem(const std::string& path);

// True when `path` is a directory (a symlink to one counts); false for
// anything else, including a path that cannot be examined. Never throws.
bool IsDirectoryNoThrow(const std::string& path);

}  // namespace mmcal
