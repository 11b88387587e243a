#include "evaluator/trace_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/sim/observation.h"
#include "google/protobuf/io/zero_copy_stream_impl.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/util/delimited_message_util.h"

namespace avdrl::evaluator {
namespace {

using google::protobuf::util::ParseDelimitedFromZeroCopyStream;
using google::protobuf::util::SerializeDelimitedToZeroCopyStream;

absl::StatusOr<std::string> Delimited(const google::protobuf::MessageLite& msg) {
  std::string out;
  google::protobuf::io::StringOutputStream stream(&out);
  if (!SerializeDelimitedToZeroCopyStream(msg, &stream)) {
    return absl::InternalError("cannot serialise a trace record");
  }
  return out;
}

void AppendNumber(std::string* out, double v) { absl::StrAppendFormat(out, ",%.10g", v); }
void AppendInt(std::string* out, int64_t v) { absl::StrAppend(out, ",", v); }

}  // namespace

// ---- Writer -------------------------------------------------------------------------------------

absl::StatusOr<std::unique_ptr<TraceWriter>> TraceWriter::Open(const std::string& path,
                                                               proto::TraceHeader header) {
  header.set_magic(kTraceMagic);
  header.set_format_version(proto::TRACE_FORMAT_CURRENT);
  absl::StatusOr<std::unique_ptr<AtomicFile>> file = AtomicFile::Create(path);
  if (!file.ok()) return file.status();
  std::unique_ptr<TraceWriter> w(new TraceWriter(std::move(*file)));
  absl::StatusOr<std::string> bytes = Delimited(header);
  if (!bytes.ok()) return bytes.status();
  if (absl::Status st = w->file_->Append(*bytes); !st.ok()) return st;
  return w;
}

absl::Status TraceWriter::Write(const proto::EpisodeTrace& episode) {
  absl::StatusOr<std::string> bytes = Delimited(episode);
  if (!bytes.ok()) return bytes.status();
  return file_->Append(*bytes);
}

absl::Status TraceWriter::Close() { return file_->Commit(); }

// ---- Reader -------------------------------------------------------------------------------------

struct TraceReader::Impl {
  explicit Impl(int fd) : fd(fd), stream(fd) {}
  ~Impl() { ::close(fd); }
  int fd;
  google::protobuf::io::FileInputStream stream;
};

TraceReader::TraceReader(std::string path, std::unique_ptr<Impl> impl)
    : path_(std::move(path)), impl_(std::move(impl)) {}
TraceReader::~TraceReader() = default;

absl::StatusOr<std::unique_ptr<TraceReader>> TraceReader::Open(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return absl::NotFoundError(absl::StrCat("no trace file '", path, "'"));
  }
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) {
    return absl::InternalError(absl::StrCat("cannot open '", path, "': ", std::strerror(errno)));
  }
  std::unique_ptr<TraceReader> r(new TraceReader(path, std::make_unique<Impl>(fd)));
  bool clean_eof = false;
  if (!ParseDelimitedFromZeroCopyStream(&r->header_, &r->impl_->stream, &clean_eof) ||
      r->header_.magic() != kTraceMagic) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", path, "' is not an avdrl trace (no '", kTraceMagic, "' header)"));
  }
  if (r->header_.format_version() != proto::TRACE_FORMAT_CURRENT) {
    return absl::FailedPreconditionError(
        absl::StrCat("trace '", path, "' has format version ", r->header_.format_version(),
                     "; this evaluator reads version ",
                     static_cast<int>(proto::TRACE_FORMAT_CURRENT)));
  }
  if (r->header_.slot_names_size() != sim::kObsRows || r->header_.attention_heads() < 0 ||
      r->header_.policy_dt_s() <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "trace '", path, "' has a malformed header: ", r->header_.slot_names_size(),
        " slot names (want ", sim::kObsRows, "), attention_heads ", r->header_.attention_heads(),
        ", policy_dt_s ", r->header_.policy_dt_s()));
  }
  return r;
}

absl::StatusOr<bool> TraceReader::Next(proto::EpisodeTrace* episode) {
  episode->Clear();  // ParseDelimited merges into the message
  bool clean_eof = false;
  if (!ParseDelimitedFromZeroCopyStream(episode, &impl_->stream, &clean_eof)) {
    if (clean_eof) return false;
    return absl::InvalidArgumentError(absl::StrCat("trace '", path_, "': record of episode #",
                                                   read_, " is truncated or corrupt"));
  }
  const int heads = header_.attention_heads();
  const int lanes = header_.sim().lanes_count();
  auto bad_lane = [&](const proto::EgoState& e) { return e.lane() < 0 || e.lane() >= lanes; };
  if (episode->steps_size() > 0 && bad_lane(episode->final_ego())) {
    return absl::InvalidArgumentError(absl::StrCat("trace '", path_, "': episode ", episode->episode(),
                                                   " ends in lane ", episode->final_ego().lane(),
                                                   " of a ", lanes, "-lane road"));
  }
  for (const proto::TraceStep& s : episode->steps()) {
    if (bad_lane(s.ego())) {
      return absl::InvalidArgumentError(absl::StrCat("trace '", path_, "': episode ", episode->episode(),
                                                     " step ", s.step(), " is in lane ", s.ego().lane(),
                                                     " of a ", lanes, "-lane road"));
    }
    if (s.slots_size() != sim::kObsRows || s.attention_size() != heads * sim::kObsRows) {
      return absl::InvalidArgumentError(absl::StrCat(
          "trace '", path_, "': episode ", episode->episode(), " step ", s.step(), " has ",
          s.slots_size(), " slots and ", s.attention_size(), " attention weights (want ",
          sim::kObsRows, " and ", heads * sim::kObsRows, ")"));
    }
  }
  ++read_;
  return true;
}

absl::StatusOr<Trace> ReadTrace(const std::string& path) {
  absl::StatusOr<std::unique_ptr<TraceReader>> reader = TraceReader::Open(path);
  if (!reader.ok()) return reader.status();
  Trace trace;
  trace.header = (*reader)->header();
  while (true) {
    proto::EpisodeTrace ep;
    absl::StatusOr<bool> more = (*reader)->Next(&ep);
    if (!more.ok()) return more.status();
    if (!*more) break;
    trace.episodes.push_back(std::move(ep));
  }
  return trace;
}

absl::Status WriteTrace(const std::string& path, const Trace& trace) {
  absl::StatusOr<std::unique_ptr<TraceWriter>> w = TraceWriter::Open(path, trace.header);
  if (!w.ok()) return w.status();
  for (const proto::EpisodeTrace& ep : trace.episodes) {
    if (absl::Status st = (*w)->Write(ep); !st.ok()) return st;
  }
  return (*w)->Close();
}

std::string ResolveTracePath(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    return (std::filesystem::path(path) / kTraceFileName).string();
  }
  return path;
}

// ---- CSV ----------------------------------------------------------------------------------------

std::vector<std::string> TraceCsvColumns(int heads) {
  std::vector<std::string> cols = {"episode",        "seed",        "step",          "time_s",
                                   "ego_x_m",        "ego_y_m",     "ego_heading_rad",
                                   "ego_speed_mps",  "ego_vx_mps",  "ego_vy_mps",    "ego_lane",
                                   "ego_crashed",    "ego_on_road"};
  for (int s = 1; s < sim::kObsRows; ++s) {
    const std::string n = sim::kSlotNames[s];
    for (const char* f : {"present", "vehicle", "lane", "dx_m", "dy_m", "dvx_mps", "dvy_mps",
                          "distance_m", "ttc_s"}) {
      cols.push_back(absl::StrCat(n, "_", f));
    }
  }
  for (const char* f : {"throttle", "steering", "raw_throttle", "raw_steering", "value"}) {
    cols.push_back(f);
  }
  for (int h = 0; h < heads; ++h) {
    for (int s = 0; s < sim::kObsRows; ++s) {
      cols.push_back(absl::StrCat("attn_h", h + 1, "_", sim::kSlotNames[s]));
    }
  }
  for (const char* f : {"reward", "ttc_s", "terminated", "truncated"}) cols.push_back(f);
  return cols;
}

void AppendTraceCsvRows(const proto::EpisodeTrace& ep, int heads, std::string* out) {
  for (const proto::TraceStep& s : ep.steps()) {
    absl::StrAppend(out, ep.episode());
    AppendInt(out, static_cast<int64_t>(ep.seed()));
    AppendInt(out, s.step());
    AppendNumber(out, s.time_s());
    const proto::EgoState& e = s.ego();
    for (double v : {e.x_m(), e.y_m(), e.heading_rad(), e.speed_mps(), e.vx_mps(), e.vy_mps()}) {
      AppendNumber(out, v);
    }
    AppendInt(out, e.lane());
    AppendInt(out, e.crashed());
    AppendInt(out, e.on_road());
    for (int k = 1; k < sim::kObsRows; ++k) {
      const proto::SlotState& o = s.slots(k);
      AppendInt(out, o.present());
      AppendInt(out, o.vehicle());
      AppendInt(out, o.lane());
      for (double v : {o.dx_m(), o.dy_m(), o.dvx_mps(), o.dvy_mps(), o.distance_m(), o.ttc_s()}) {
        AppendNumber(out, v);
      }
    }
    for (double v : {s.throttle(), s.steering(), s.raw_throttle(), s.raw_steering(), s.value()}) {
      AppendNumber(out, v);
    }
    for (int i = 0; i < heads * sim::kObsRows; ++i) AppendNumber(out, s.attention(i));
    AppendNumber(out, s.reward());
    AppendNumber(out, s.ttc_s());
    AppendInt(out, s.terminated());
    AppendInt(out, s.truncated());
    out->push_back('\n');
  }
}

absl::Status ExportTraceCsv(const std::string& trace_path, const std::string& csv_path) {
  absl::StatusOr<std::unique_ptr<TraceReader>> reader = TraceReader::Open(trace_path);
  if (!reader.ok()) return reader.status();
  absl::StatusOr<std::unique_ptr<AtomicFile>> file = AtomicFile::Create(csv_path);
  if (!file.ok()) return file.status();
  const int heads = (*reader)->header().attention_heads();
  std::string buf = absl::StrCat(absl::StrJoin(TraceCsvColumns(heads), ","), "\n");
  proto::EpisodeTrace ep;
  while (true) {
    absl::StatusOr<bool> more = (*reader)->Next(&ep);
    if (!more.ok()) return more.status();
    if (!*more) break;
    AppendTraceCsvRows(ep, heads, &buf);
    if (absl::Status st = (*file)->Append(buf); !st.ok()) return st;
    buf.clear();
  }
  if (absl::Status st = (*file)->Append(buf); !st.ok()) return st;
  return (*file)->Commit();
}

}  // namespace avdrl::evaluator
