// Tests for WriteFileAtomically and EnsureDirectory: contents land, an
// overwrite replaces, no temporary survives success or failure, and failures
// name the path.
#include "calib/core/atomic_file.h"

#include <unistd.h>

#include <climits>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <set>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"

#include <sys/resource.h>
#include <sys/stat.h>

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::set<std::string> Entries(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) {
    names.insert(e.path().filename().string());
  }
  return names;
}

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("mmcal_atomic_" + std::string(info->name()) + "_" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path dir_;
};

TEST_F(AtomicFileTest, WritesContents) {
  const fs::path path = dir_ / "out.yaml";
  const std::string contents = std::string("a: 1\nb: [2, 3]\n") + '\0' + "z";
  WriteFileAtomically(path.string(), contents);
  EXPECT_EQ(ReadAll(path), contents);
  EXPECT_EQ(Entries(dir_), std::set<std::string>{"out.yaml"});
}

TEST_F(AtomicFileTest, OverwritesAndLeavesNoTemporary) {
  const fs::path path = dir_ / "out.yaml";
  WriteFileAtomically(path.string(), std::string(10000, 'x'));
  WriteFileAtomically(path.string(), "short\n");
  EXPECT_EQ(ReadAll(path), "short\n");
  EXPECT_EQ(Entries(dir_), std::set<std::string>{"out.yaml"});
}

TEST_F(AtomicFileTest, WritesEmptyFile) {
  const fs::path path = dir_ / "empty";
  WriteFileAtomically(path.string(), "");
  EXPECT_TRUE(fs::is_regular_file(path));
  EXPECT_EQ(fs::file_size(path), 0u);
}

TEST_F(AtomicFileTest, MissingDirectoryThrowsWithPathAndLeavesNothing) {
  const fs::path path = dir_ / "no_such_dir" / "out.yaml";
  try {
    WriteFileAtomically(path.string(), "x");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path.string()));
    EXPECT_THAT(e.what(), HasSubstr("does not exist"));
  }
  EXPECT_TRUE(Entries(dir_).empty());
}

TEST_F(AtomicFileTest, ParentIsAFileThrows) {
  const fs::path file = dir_ / "plain";
  WriteFileAtomically(file.string(), "x");
  const fs::path path = file / "out.yaml";
  try {
    WriteFileAtomically(path.string(), "y");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path.string()));
    EXPECT_THAT(e.what(), HasSubstr("not a directory"));
  }
  EXPECT_EQ(Entries(dir_), std::set<std::string>{"plain"});
}

TEST_F(AtomicFileTest, RenameFailureRemovesTemporary) {
  // The target is a non-empty directory: the temporary is written, the
  // rename fails, and the temporary must be cleaned up.
  const fs::path path = dir_ / "target";
  fs::create_directories(path / "child");
  try {
    WriteFileAtomically(path.string(), "x");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path.string()));
    EXPECT_THAT(e.what(), HasSubstr("rename"));
  }
  EXPECT_EQ(Entries(dir_), std::set<std::string>{"target"});
  EXPECT_TRUE(fs::is_directory(path / "child"));
}

TEST_F(AtomicFileTest, UnwritableDirectoryThrows) {
  if (::geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions";
  const fs::path ro = dir_ / "ro";
  fs::create_directories(ro);
  fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
  const fs::path path = ro / "out.yaml";
  try {
    WriteFileAtomically(path.string(), "x");
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path.string()));
    EXPECT_THAT(e.what(), HasSubstr("Permission denied"));
  }
  fs::permissions(ro, fs::perms::owner_all);
  EXPECT_TRUE(Entries(ro).empty());
}

// A failure on the second file of a set leaves the first target as it was
// and no temporary behind.
TEST_F(AtomicFileTest, SetOfFilesIsAllOrNothingWhileWriting) {
  const fs::path first = dir_ / "first.yaml";
  WriteFileAtomically(first.string(), "old\n");
  const fs::path second = dir_ / "missing_dir" / "second.yaml";
  try {
    WriteFilesAtomically({{first.string(), "new\n"}, {second.string(), "x"}});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(second.string()));
  }
  EXPECT_EQ(ReadAll(first), "old\n");
  EXPECT_EQ(Entries(dir_), std::set<std::string>{"first.yaml"});
  WriteFilesAtomically(
      {{first.string(), "new\n"}, {(dir_ / "b").string(), "b"}});
  EXPECT_EQ(ReadAll(first), "new\n");
  EXPECT_EQ(ReadAll(dir_ / "b"), "b");
  EXPECT_EQ(Entries(dir_), (std::set<std::string>{"b", "first.yaml"}));
}

// A write that fails half-way (here the file-size limit, as a full disk
// would) removes its temporary and leaves the old target as it was.
TEST_F(AtomicFileTest, FailedWriteRemovesTemporary) {
  const std::string path = (dir_ / "big.bin").string();
  WriteFileAtomically(path, "old");
  struct rlimit saved;
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  void (*old_handler)(int) = std::signal(SIGXFSZ, SIG_IGN);
  struct rlimit small = saved;
  small.rlim_cur = 4096;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  bool threw = false;
  try {
    WriteFileAtomically(path, std::string(1 << 20, 'x'));
  } catch (const InputError& e) {
    threw = true;
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_TRUE(threw);
  EXPECT_EQ(ReadAll(path), "old");
  EXPECT_EQ(Entries(dir_), std::set<std::string>{"big.bin"});
}

// A set whose second target is a directory is refused before the first
// target is replaced.
TEST_F(AtomicFileTest, DirectoryInATargetsPlaceLeavesTheSetUntouched) {
  const std::string first = (dir_ / "first.txt").string();
  const std::string second = (dir_ / "second.txt").string();
  WriteFileAtomically(first, "old");
  std::filesystem::create_directories(second);
  EXPECT_THROW(WriteFilesAtomically({{first, "new"}, {second, "new"}}),
               InputError);
  EXPECT_EQ(ReadAll(first), "old");
  EXPECT_EQ(Entries(dir_), (std::set<std::string>{"first.txt", "second.txt"}));
}

// A FIFO (or a device) in the target's place is refused, not replaced by a
// regular file.
TEST_F(AtomicFileTest, SpecialFileTargetIsRefusedAndKept) {
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  try {
    WriteFileAtomically(fifo.string(), "x");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(fifo.string()));
    EXPECT_THAT(e.what(), HasSubstr("not a regular file"));
  }
  EXPECT_TRUE(fs::is_fifo(fs::symlink_status(fifo)));
  EXPECT_EQ(Entries(dir_), std::set<std::string>{"fifo"});
  EXPECT_THROW(RequireOutputFilePath(fifo.string()), InputError);
}

// The output-path checks a command makes before any work.
TEST_F(AtomicFileTest, OutputPathChecksNameThePathAndTheReason) {
  const std::string file = (dir_ / "a.txt").string();
  WriteFileAtomically(file, "x");
  const auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NO_THROW(RequireOutputFilePath((dir_ / "new/deeper/b.txt").string()));
  EXPECT_NO_THROW(RequireOutputFilePath(file));  // replaced
  EXPECT_NO_THROW(RequireOutputDirectoryPath((dir_ / "new/out").string()));
  EXPECT_THAT(message([&] { RequireOutputFilePath(dir_.string()); }),
              HasSubstr("is a directory"));
  EXPECT_THAT(message([&] { RequireOutputFilePath(file + "/b/c.txt"); }),
              HasSubstr("is not a directory"));
  EXPECT_THAT(message([&] { RequireOutputDirectoryPath(file + "/out"); }),
              HasSubstr("is not a directory"));
  EXPECT_THAT(message([&] { RequireOutputDirectoryPath(file); }),
              HasSubstr("is not a directory"));
  const std::string long_name(NAME_MAX, 'n');
  EXPECT_THAT(
      message([&] { RequireOutputFilePath((dir_ / long_name).string()); }),
      HasSubstr("NAME_MAX"));
  fs::create_symlink("loop", dir_ / "loop");
  EXPECT_THAT(message([&] {
                RequireOutputFilePath((dir_ / "loop" / "x.txt").string());
              }),
              HasSubstr("Too many levels of symbolic links"));
  EXPECT_THAT(message([&] { RequireOutputFilePath(""); }),
              HasSubstr("empty path"));
  EXPECT_EQ(Entries(dir_), (std::set<std::string>{"a.txt", "loop"}));
}

TEST_F(AtomicFileTest, EnsureDirectoryCreatesNestedAndIsIdempotent) {
  const fs::path nested = dir_ / "a" / "b" / "c";
  EnsureDirectory(nested.string());
  EXPECT_TRUE(fs::is_directory(nested));
  EnsureDirectory(nested.string());
  EXPECT_TRUE(fs::is_directory(nested));
  WriteFileAtomically((nested / "f").string(), "ok");
  EXPECT_EQ(ReadAll(nested / "f"), "ok");
}

TEST_F(AtomicFileTest, EnsureDirectoryOnFileThrows) {
  const fs::path file = dir_ / "plain";
  WriteFileAtomically(file.string(), "x");
  try {
    EnsureDirectory(file.string());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr(file.string()));
    EXPECT_THAT(e.what(), HasSubstr("not a directory"));
  }
  // Below a file cannot be created either.
  EXPECT_THROW(EnsureDirectory((file / "sub").string()), InputError);
  EXPECT_THROW(EnsureDirectory(""), InputError);
}

}  // namespace
}  // namespace mmcal
