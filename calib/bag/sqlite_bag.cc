// rosbag2's sqlite3 storage (docs/bags.md, "rosbag2"): a database with the
// tables topics(id, name, type, serialization_format, offered_qos_profiles)
// and messages(id, topic_id, timestamp, data), plus, from Humble on (schema
// version 3), schema(schema_version, ros_distro) and metadata(id,
// metadata_version, metadata). The reader needs only topics' first four
// columns and messages, so it reads the databases of Foxy and Galactic too;
// the writer writes Humble's layout and its metadata.yaml (version 5).
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <map>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/bag/bag_file.h"
#include "calib/bag/bag_formats.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"

#include <sqlite3.h>

namespace mmcal {
namespace {

namespace fs = std::filesystem;

constexpr char kSqliteMagic[] = "SQLite format 3";  // and its NUL: 16 bytes

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql, const std::string& where)
      : db_(db), where_(where) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
      Fail("SQL '" + sql + "'");
    }
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  // True while there is a row.
  bool Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    Fail("the next row");
  }
  void Run() {
    Step();
    sqlite3_reset(stmt_);
  }
  sqlite3_stmt* get() { return stmt_; }
  int64_t Int(int column) { return sqlite3_column_int64(stmt_, column); }
  std::string Text(int column) {
    const unsigned char* s = sqlite3_column_text(stmt_, column);
    return s == nullptr ? std::string() : reinterpret_cast<const char*>(s);
  }
  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(where_, what, "a readable rosbag2 sqlite3 database",
                     std::string("sqlite: ") + sqlite3_errmsg(db_));
  }

 private:
  sqlite3* db_;
  std::string where_;
  sqlite3_stmt* stmt_ = nullptr;
};

class DbReader : public BagReader {
 public:
  explicit DbReader(const std::string& path) : path_(path) {
    CheckFileHeader();
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) !=
        SQLITE_OK) {
      const std::string reason = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      db_ = nullptr;
      throw InputError(path + ": cannot open database: " + reason);
    }
    try {
      RequireTables();
      ReadTopics();
    } catch (...) {
      sqlite3_close_v2(db_);
      throw;
    }
  }
  ~DbReader() override { sqlite3_close_v2(db_); }

  BagFormat format() const override { return BagFormat::kRosbag2Sqlite; }
  const std::string& path() const override { return path_; }

  std::vector<TopicInfo> Topics() override {
    Statement s(db_,
                "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) "
                "FROM messages GROUP BY topic_id",
                path_ + ": table messages");
    std::map<int64_t, TopicInfo> topics = topics_;
    while (s.Step()) {
      const auto it = topics.find(s.Int(0));
      if (it == topics.end()) UnknownTopic(s.Int(0));
      it->second.message_count = static_cast<uint64_t>(s.Int(1));
      it->second.first_stamp_ns = s.Int(2);
      it->second.last_stamp_ns = s.Int(3);
    }
    std::vector<TopicInfo> out;
    for (const auto& [id, info] : topics) out.push_back(info);
    std::sort(
        out.begin(), out.end(),
        [](const TopicInfo& a, const TopicInfo& b) { return a.name < b.name; });
    return out;
  }

  void ForEachMessage(const std::vector<std::string>& topics,
                      const MessageCallback& callback) override {
    std::string sql = "SELECT topic_id, timestamp, data FROM messages";
    if (!topics.empty()) {
      std::string ids;
      for (const auto& [id, info] : topics_) {
        if (TopicWanted(topics, info.name)) {
          ids += (ids.empty() ? "" : ",") + std::to_string(id);
        }
      }
      if (ids.empty()) return;
      sql += " WHERE topic_id IN (" + ids + ")";
    }
    sql += " ORDER BY timestamp, id";
    Statement s(db_, sql, path_ + ": table messages");
    while (s.Step()) {
      const auto it = topics_.find(s.Int(0));
      if (it == topics_.end()) UnknownTopic(s.Int(0));
      const void* blob = sqlite3_column_blob(s.get(), 2);
      const int bytes = sqlite3_column_bytes(s.get(), 2);
      callback(it->second.name, s.Int(1),
               ByteSpan(static_cast<const uint8_t*>(blob),
                        blob == nullptr ? 0 : static_cast<size_t>(bytes)));
    }
  }

 private:
  [[noreturn]] void UnknownTopic(int64_t id) const {
    throw InputError(path_, "messages.topic_id",
                     "the id of a row of table topics", std::to_string(id));
  }

  // The magic, and a file as long as its header says (sqlite itself reads
  // a database cut at a page boundary as a shorter one).
  void CheckFileHeader() const {
    InputFile file(path_);
    std::string header;
    if (file.size() >= 100) file.ReadAt(0, 100, &header, "database header");
    if (header.compare(0, 16, std::string(kSqliteMagic, 16)) != 0) {
      throw InputError(path_, "magic",
                       "\"SQLite format 3\" (a rosbag2 .db3 database)",
                       "other bytes");
    }
    const auto be32 = [&](size_t at) {
      const auto* p = reinterpret_cast<const uint8_t*>(header.data()) + at;
      return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) |
             (uint32_t{p[2]} << 8) | p[3];
    };
    const uint32_t page_field =
        (uint32_t{static_cast<uint8_t>(header[16])} << 8) |
        static_cast<uint8_t>(header[17]);
    const uint64_t page_bytes = page_field == 1 ? 65536 : page_field;
    const uint64_t pages = be32(28);
    // The page count is valid when the change counter matches the
    // version-valid-for number; a write-ahead log may hold more pages.
    const bool counted = pages != 0 && be32(24) == be32(92);
    std::error_code ec;
    if (counted && !std::filesystem::exists(path_ + "-wal", ec) &&
        file.size() < pages * page_bytes) {
      throw InputError(
          path_, "database size",
          std::to_string(pages) + " pages of " + std::to_string(page_bytes) +
              " bytes (" + std::to_string(pages * page_bytes) + ")",
          "a file of " + std::to_string(file.size()) + " bytes (truncated?)");
    }
  }

  // Both tables must be tables (a view could run any query).
  void RequireTables() {
    for (const char* table : {"topics", "messages"}) {
      Statement s(db_,
                  std::string("SELECT type FROM sqlite_master WHERE name = '") +
                      table + "'",
                  path_);
      const std::string type = s.Step() ? s.Text(0) : "";
      if (type != "table") {
        throw InputError(path_, std::string("table ") + table,
                         "a table (rosbag2 sqlite3 storage)",
                         type.empty() ? "none" : "a " + type);
      }
    }
  }

  void ReadTopics() {
    Statement s(db_, "SELECT id, name, type, serialization_format FROM topics",
                path_ + ": table topics");
    while (s.Step()) {
      TopicInfo info;
      info.name = s.Text(1);
      info.type = s.Text(2);
      info.encoding = s.Text(3);
      topics_[s.Int(0)] = info;
    }
  }

  std::string path_;
  sqlite3* db_ = nullptr;
  std::map<int64_t, TopicInfo> topics_;
};

// Writing: into "<dir>.tmp.<pid>", renamed to <dir> by Close.
class DbWriter : public BagWriter {
 public:
  explicit DbWriter(const std::string& dir) : dir_(dir) {
    std::error_code ec;
    if (fs::exists(dir, ec)) {
      throw InputError(dir +
                       ": cannot write bag: exists (rosbag2 writes a "
                       "new directory)");
    }
    RequireOutputDirectoryPath(dir);
    temp_ = dir + ".tmp." + std::to_string(::getpid());
    fs::remove_all(temp_, ec);
    EnsureDirectory(temp_);
    name_ = fs::path(dir).filename().string();
    if (name_.empty()) name_ = fs::path(dir).parent_path().filename().string();
    db_file_ = name_ + "_0.db3";
    const std::string db_path = temp_ + "/" + db_file_;
    if (sqlite3_open_v2(db_path.c_str(), &db_,
                        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                        nullptr) != SQLITE_OK) {
      const std::string reason = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close_v2(db_);
      db_ = nullptr;
      fs::remove_all(temp_, ec);
      throw InputError(dir + ": cannot write bag: cannot create " + db_path +
                       ": " + reason);
    }
    try {
      CreateTables();
    } catch (...) {
      sqlite3_close_v2(db_);
      db_ = nullptr;
      std::error_code ignored;
      fs::remove_all(temp_, ignored);
      throw;
    }
  }

  // Humble's tables (schema version 3), and a transaction for the messages.
  void CreateTables() {
    Exec("PRAGMA journal_mode=MEMORY; PRAGMA synchronous=OFF;");
    Exec(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,"
        "ros_distro TEXT NOT NULL);"
        "CREATE TABLE metadata(id INTEGER PRIMARY KEY,"
        "metadata_version INTEGER NOT NULL,metadata TEXT NOT NULL);"
        "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,"
        "type TEXT NOT NULL,serialization_format TEXT NOT NULL,"
        "offered_qos_profiles TEXT NOT NULL);"
        "CREATE TABLE messages(id INTEGER PRIMARY KEY,"
        "topic_id INTEGER NOT NULL,timestamp INTEGER NOT NULL, "
        "data BLOB NOT NULL);"
        "CREATE INDEX timestamp_idx ON messages (timestamp ASC);"
        "INSERT INTO schema (schema_version, ros_distro) "
        "VALUES (3, 'humble');"
        "BEGIN TRANSACTION;");
    insert_ = std::make_unique<Statement>(
        db_,
        "INSERT INTO messages (timestamp, topic_id, data) VALUES (?, ?, ?)",
        dir_);
  }

  ~DbWriter() override {
    insert_.reset();
    if (db_ != nullptr) sqlite3_close_v2(db_);
    if (!closed_) {
      std::error_code ec;
      fs::remove_all(temp_, ec);
    }
  }

  void AddTopic(const TopicSpec& spec) override {
    CHECK(!topics_.count(spec.name)) << "topic added twice: " << spec.name;
    Topic& t = topics_[spec.name];
    t.id = static_cast<int64_t>(topics_.size());
    t.type = spec.type;
    Statement s(db_,
                "INSERT INTO topics (id, name, type, serialization_format, "
                "offered_qos_profiles) VALUES (?, ?, ?, 'cdr', ?)",
                dir_);
    sqlite3_bind_int64(s.get(), 1, t.id);
    sqlite3_bind_text(s.get(), 2, spec.name.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(s.get(), 3, spec.type.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(s.get(), 4, kRos2OfferedQos, -1, SQLITE_STATIC);
    s.Run();
  }

  void Write(const std::string& topic, int64_t receive_time_ns,
             ByteSpan data) override {
    const auto it = topics_.find(topic);
    CHECK(it != topics_.end()) << "topic not added: " << topic;
    if (receive_time_ns < 0) {
      throw InputError(dir_, "time of a message on " + topic,
                       "a time since 1970",
                       std::to_string(receive_time_ns) + " ns");
    }
    Topic& t = it->second;
    if (t.count == 0) t.first = t.last = receive_time_ns;
    t.first = std::min(t.first, receive_time_ns);
    t.last = std::max(t.last, receive_time_ns);
    ++t.count;
    sqlite3_bind_int64(insert_->get(), 1, receive_time_ns);
    sqlite3_bind_int64(insert_->get(), 2, t.id);
    sqlite3_bind_blob64(insert_->get(), 3, data.size ? data.data : nullptr,
                        data.size, SQLITE_STATIC);
    if (data.size == 0) sqlite3_bind_zeroblob(insert_->get(), 3, 0);
    insert_->Run();
  }

  void Close() override {
    insert_.reset();
    Exec("COMMIT;");
    const std::string yaml = MetadataYaml();
    {
      Statement s(db_,
                  "INSERT INTO metadata (metadata_version, metadata) VALUES "
                  "(5, ?)",
                  dir_);
      sqlite3_bind_text(s.get(), 1, yaml.c_str(), -1, SQLITE_TRANSIENT);
      s.Run();
    }
    if (sqlite3_close(db_) != SQLITE_OK) Fail("close");
    db_ = nullptr;
    WriteFileAtomically(temp_ + "/metadata.yaml", yaml);
    std::error_code ec;
    fs::rename(temp_, dir_, ec);
    if (ec) {
      throw InputError(dir_ + ": cannot write bag: rename: " + ec.message());
    }
    closed_ = true;
  }

 private:
  struct Topic {
    int64_t id = 0;
    std::string type;
    uint64_t count = 0;
    int64_t first = 0, last = 0;
  };

  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(dir_ + ": cannot write bag: " + what + ": " +
                     (db_ ? sqlite3_errmsg(db_) : "sqlite"));
  }
  void Exec(const std::string& sql) {
    char* error = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &error) != SQLITE_OK) {
      const std::string reason = error ? error : "?";
      sqlite3_free(error);
      throw InputError(dir_ + ": cannot write bag: " + reason);
    }
  }
  std::string MetadataYaml() const;

  std::string dir_, temp_, name_, db_file_;
  sqlite3* db_ = nullptr;
  std::unique_ptr<Statement> insert_;
  std::map<std::string, Topic> topics_;
  bool closed_ = false;
};

// metadata.yaml as Humble's rosbag2 writes it (version 5).
std::string DbWriter::MetadataYaml() const {
  uint64_t count = 0;
  int64_t first = 0, last = 0;
  for (const auto& [name, t] : topics_) {
    if (t.count == 0) continue;
    first = count == 0 ? t.first : std::min(first, t.first);
    last = count == 0 ? t.last : std::max(last, t.last);
    count += t.count;
  }
  YAML::Emitter e;
  e << YAML::BeginMap << YAML::Key << "rosbag2_bagfile_information"
    << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "version" << YAML::Value << 5;
  e << YAML::Key << "storage_identifier" << YAML::Value << "sqlite3";
  auto duration = [&]() {
    e << YAML::Key << "duration" << YAML::Value << YAML::BeginMap << YAML::Key
      << "nanoseconds" << YAML::Value << (last - first) << YAML::EndMap;
  };
  auto starting = [&]() {
    e << YAML::Key << "starting_time" << YAML::Value << YAML::BeginMap
      << YAML::Key << "nanoseconds_since_epoch" << YAML::Value << first
      << YAML::EndMap;
  };
  duration();
  starting();
  e << YAML::Key << "message_count" << YAML::Value << count;
  e << YAML::Key << "topics_with_message_count" << YAML::Value
    << YAML::BeginSeq;
  for (const auto& [name, t] : topics_) {
    e << YAML::BeginMap << YAML::Key << "topic_metadata" << YAML::Value
      << YAML::BeginMap << YAML::Key << "name" << YAML::Value << name
      << YAML::Key << "type" << YAML::Value << t.type << YAML::Key
      << "serialization_format" << YAML::Value << "cdr" << YAML::Key
      << "offered_qos_profiles" << YAML::Value << kRos2OfferedQos
      << YAML::EndMap << YAML::Key << "message_count" << YAML::Value << t.count
      << YAML::EndMap;
  }
  e << YAML::EndSeq;
  e << YAML::Key << "compression_format" << YAML::Value << "";
  e << YAML::Key << "compression_mode" << YAML::Value << "";
  e << YAML::Key << "relative_file_paths" << YAML::Value << YAML::BeginSeq
    << db_file_ << YAML::EndSeq;
  e << YAML::Key << "files" << YAML::Value << YAML::BeginSeq << YAML::BeginMap
    << YAML::Key << "path" << YAML::Value << db_file_;
  starting();
  duration();
  e << YAML::Key << "message_count" << YAML::Value << count << YAML::EndMap
    << YAML::EndSeq;
  e << YAML::EndMap << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace

std::unique_ptr<BagReader> OpenRosbag2Db(const std::string& path) {
  return std::make_unique<DbReader>(path);
}

std::unique_ptr<BagWriter> CreateRosbag2Sqlite(const std::string& dir,
                                               const BagWriteOptions&) {
  return std::make_unique<DbWriter>(dir);
}

}  // namespace mmcal
