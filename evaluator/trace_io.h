// The attention trace file (proto/eval.proto, docs/evaluator.md "Attention traces"): a stream of
// length-delimited protobuf messages, one TraceHeader then one EpisodeTrace per episode, and its
// CSV export (one row per step).
#ifndef AVDRL_EVALUATOR_TRACE_IO_H_
#define AVDRL_EVALUATOR_TRACE_IO_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/files.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

inline constexpr char kTraceMagic[] = "avdrl-trace";
inline constexpr char kTraceFileName[] = "trace.pb";

// Writes a trace file episode by episode; the file appears at its path on Close().
// Not thread-safe.
class TraceWriter {
 public:
  // Writes the header (magic and format version are filled in).
  static absl::StatusOr<std::unique_ptr<TraceWriter>> Open(const std::string& path,
                                                           proto::TraceHeader header);
  absl::Status Write(const proto::EpisodeTrace& episode);
  absl::Status Close();

 private:
  explicit TraceWriter(std::unique_ptr<AtomicFile> file) : file_(std::move(file)) {}
  std::unique_ptr<AtomicFile> file_;
};

// Reads a trace file: the header on Open, then the episodes one at a time (constant memory).
// Not thread-safe.
class TraceReader {
 public:
  // NotFound for a missing file; InvalidArgument naming the file when it is not a trace (wrong
  // magic) or its header does not parse; FailedPrecondition for another format version.
  static absl::StatusOr<std::unique_ptr<TraceReader>> Open(const std::string& path);
  ~TraceReader();

  const proto::TraceHeader& header() const { return header_; }
  // The next episode into *episode: true, or false at the end of the file. InvalidArgument naming
  // the file and the episode's position for a truncated or corrupt record.
  absl::StatusOr<bool> Next(proto::EpisodeTrace* episode);

 private:
  struct Impl;
  TraceReader(std::string path, std::unique_ptr<Impl> impl);
  std::string path_;
  std::unique_ptr<Impl> impl_;
  proto::TraceHeader header_;
  int read_ = 0;
};

// The whole trace in memory (tests, small runs).
struct Trace {
  proto::TraceHeader header;
  std::vector<proto::EpisodeTrace> episodes;
};
absl::StatusOr<Trace> ReadTrace(const std::string& path);
absl::Status WriteTrace(const std::string& path, const Trace& trace);

// `path` itself when it is a file, else path/trace.pb.
std::string ResolveTracePath(const std::string& path);

// The CSV export: its header for H heads, and one row per step of `episode` appended to *out
// (numbers only, "inf" for an infinite TTC, booleans as 0/1; docs/evaluator.md lists the columns).
std::vector<std::string> TraceCsvColumns(int heads);
void AppendTraceCsvRows(const proto::EpisodeTrace& episode, int heads, std::string* out);
// Reads the trace at `trace_path` and writes its CSV export to `csv_path`.
absl::Status ExportTraceCsv(const std::string& trace_path, const std::string& csv_path);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_TRACE_IO_H_
