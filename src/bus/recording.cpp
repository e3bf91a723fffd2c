#include "magloc/bus/recording.h"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <stdexcept>
#include <cstring>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "magloc/core/units.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::bus {

void FrameToLcm(const sensors::SensorFrame& frame, std::int64_t utime, const std::string& source,
                std::int32_t faults_total, lcmt_sensor_frame* msg) {
  const int n = frame.num_axes();
  msg->utime = utime;
  msg->utime_sample = frame.utime_sample;
  msg->sequence = static_cast<std::int32_t>(frame.sequence);
  msg->num_axes = static_cast<std::int16_t>(n);
  msg->field_T.resize(static_cast<std::size_t>(n));
  msg->valid.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const bool ok = frame.valid[static_cast<std::size_t>(i)];
    msg->valid[static_cast<std::size_t>(i)] = ok;
    msg->field_T[static_cast<std::size_t>(i)] = ok ? frame.field_T(i) : 0.0;
  }
  msg->faults_total = faults_total;
  msg->source = source;
}

bool FrameFromLcm(const lcmt_sensor_frame& msg, sensors::SensorFrame* frame) {
  const int n = msg.num_axes;
  if (n < 0 || n % 3 != 0 || n > sensors::kMaxAxes ||
      msg.field_T.size() != static_cast<std::size_t>(n) ||
      msg.valid.size() != static_cast<std::size_t>(n)) {
    return false;
  }
  frame->Reset(n / 3, msg.utime_sample);
  frame->sequence = static_cast<std::uint32_t>(msg.sequence);
  for (int i = 0; i < n; ++i) {
    const double v = msg.field_T[static_cast<std::size_t>(i)];
    const bool ok = msg.valid[static_cast<std::size_t>(i)] && std::isfinite(v);
    frame->valid[static_cast<std::size_t>(i)] = ok;
    frame->field_T(i) = ok ? v : 0.0;
  }
  return true;
}

void PoseToLcm(const MagnetPose& pose, std::int64_t utime, std::int64_t utime_sample,
               const std::string& source, lcmt_magnet_pose* msg) {
  msg->utime = utime;
  msg->utime_sample = utime_sample;
  msg->source = source;
  for (int k = 0; k < 3; ++k) {
    msg->position_m[k] = pose.position_m(k);
    msg->direction[k] = pose.direction(k);
  }
  msg->status = 0;
  msg->reason.clear();
  msg->iterations = 0;
  msg->cost = 0.0;
  msg->solve_time_s = 0.0;
  std::fill(std::begin(msg->covariance), std::end(msg->covariance), 0.0);
  msg->rate_hz = 0.0;
}

void EstimateToLcm(const localize::PoseEstimate& estimate, std::int64_t utime,
                   const std::string& source, double rate_hz, lcmt_magnet_pose* msg) {
  PoseToLcm(estimate.pose, utime, estimate.utime_sample, source, msg);
  msg->status = static_cast<std::int8_t>(estimate.status);
  msg->reason = estimate.reason;
  msg->iterations = estimate.iterations;
  msg->cost = estimate.cost;
  msg->solve_time_s = estimate.solve_time_s;
  for (int r = 0; r < 5; ++r) {
    for (int c = 0; c < 5; ++c) msg->covariance[5 * r + c] = estimate.covariance(r, c);
  }
  msg->rate_hz = rate_hz;
}

localize::PoseEstimate EstimateFromLcm(const lcmt_magnet_pose& msg) {
  localize::PoseEstimate e;
  e.utime_sample = msg.utime_sample;
  for (int k = 0; k < 3; ++k) {
    e.pose.position_m(k) = msg.position_m[k];
    e.pose.direction(k) = msg.direction[k];
  }
  const double norm = e.pose.direction.norm();
  if (norm > 0 && std::isfinite(norm)) e.pose.direction /= norm;
  e.status = (msg.status >= 0 && msg.status <= 4) ? static_cast<localize::EstimateStatus>(msg.status)
                                                  : localize::EstimateStatus::kImplausible;
  e.reason = msg.reason;
  e.iterations = msg.iterations;
  e.cost = msg.cost;
  e.solve_time_s = msg.solve_time_s;
  for (int r = 0; r < 5; ++r) {
    for (int c = 0; c < 5; ++c) e.covariance(r, c) = msg.covariance[5 * r + c];
  }
  return e;
}

void CurrentsToLcm(const Eigen::VectorXd& currents_A, std::int64_t utime, bool feasible,
                   lcmt_coil_currents* msg) {
  msg->utime = utime;
  msg->num_coils = static_cast<std::int16_t>(currents_A.size());
  msg->current_A.assign(currents_A.data(), currents_A.data() + currents_A.size());
  msg->feasible = feasible;
}

Eigen::VectorXd CurrentsFromLcm(const lcmt_coil_currents& msg) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(msg.current_A.size()));
  for (std::size_t i = 0; i < msg.current_A.size(); ++i) {
    out(static_cast<Eigen::Index>(i)) = msg.current_A[i];
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
namespace {
// Closes the log and throws "path: write failed: strerror(error_number)". No errno (an error
// flag set by an earlier call) is an I/O error, never "Success".
[[noreturn]] void FailWrite(const std::string& path, int error_number,
                            std::unique_ptr<lcm::LogFile>* log) {
  const int e = error_number != 0 ? error_number : EIO;
  log->reset();  // closing may fail again; the first reason is the one reported
  throw std::runtime_error(path + ": write failed: " + std::strerror(e));
}
}  // namespace

LogWriter::LogWriter(const std::string& path, double flush_interval_s)
    : path_(path),
      log_(std::make_unique<lcm::LogFile>(path, "w")),
      last_flush_(std::chrono::steady_clock::now()),
      flush_interval_s_(flush_interval_s) {
  if (!log_->good()) throw std::runtime_error(path + ": cannot open for writing");
  buffer_.reserve(4096);
}

LogWriter::~LogWriter() {
  try {
    Close();
  } catch (const std::exception&) {
    // Close() explicitly to see write errors; a destructor must not throw.
  }
}

void LogWriter::WriteRaw(const std::string& channel, std::int64_t utime, const void* data,
                         int size) {
  if (!log_) throw std::runtime_error(path_ + ": log already closed");
  lcm::LogEvent ev;
  ev.eventnum = 0;
  ev.timestamp = utime;
  ev.channel = channel;
  ev.datalen = size;
  ev.data = const_cast<void*>(data);
  // The reason is the errno of the write(2) that failed, taken here, at the failure (stdio
  // writes the buffer out from within fwrite): later it is stale ("write failed: Success").
  std::FILE* f = log_->getFilePtr();
  errno = 0;
  const int rc = log_->writeEvent(&ev);
  if (rc != 0 || std::ferror(f) != 0) FailWrite(path_, errno, &log_);
  ++events_;
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_flush_).count() >= flush_interval_s_) Flush();
}

namespace {
template <typename Msg>
void Encode(const Msg& msg, std::vector<std::uint8_t>* buffer) {
  const int size = msg.getEncodedSize();
  buffer->resize(static_cast<std::size_t>(size));
  if (msg.encode(buffer->data(), 0, size) != size) {
    throw std::runtime_error("lcm encode failed");
  }
}
}  // namespace

void LogWriter::Write(const std::string& channel, std::int64_t utime,
                      const lcmt_sensor_frame& msg) {
  Encode(msg, &buffer_);
  WriteRaw(channel, utime, buffer_.data(), static_cast<int>(buffer_.size()));
}
void LogWriter::Write(const std::string& channel, std::int64_t utime,
                      const lcmt_magnet_pose& msg) {
  Encode(msg, &buffer_);
  WriteRaw(channel, utime, buffer_.data(), static_cast<int>(buffer_.size()));
}
void LogWriter::Write(const std::string& channel, std::int64_t utime,
                      const lcmt_coil_currents& msg) {
  Encode(msg, &buffer_);
  WriteRaw(channel, utime, buffer_.data(), static_cast<int>(buffer_.size()));
}

void LogWriter::Flush() {
  if (!log_) return;
  std::FILE* f = log_->getFilePtr();
  errno = 0;
  if (std::fflush(f) != 0 || std::ferror(f) != 0) FailWrite(path_, errno, &log_);
  last_flush_ = std::chrono::steady_clock::now();
}

void LogWriter::Close() {
  if (!log_) return;
  Flush();
  log_.reset();
}

void WriteSamples(const std::vector<sensors::RecordedSample>& samples, const std::string& source,
                  const std::string& tracker, LogWriter* writer,
                  const std::function<void(sensors::SensorFrame*)>& calibrate) {
  lcmt_sensor_frame fmsg;
  lcmt_magnet_pose pmsg;
  lcmt_coil_currents cmsg;
  const std::string pose_channel = PoseChannel(tracker);
  sensors::SensorFrame calibrated;
  const Eigen::VectorXd* last_currents = nullptr;
  const MagnetPose* last_truth = nullptr;
  for (const sensors::RecordedSample& s : samples) {
    const std::int64_t t = s.frame.utime_sample;
    if (s.currents_A.size() > 0 &&
        (last_currents == nullptr || last_currents->size() != s.currents_A.size() ||
         *last_currents != s.currents_A)) {
      CurrentsToLcm(s.currents_A, t, true, &cmsg);
      writer->Write(kChannelCurrents, t, cmsg);
      last_currents = &s.currents_A;
    }
    if (s.has_truth && (last_truth == nullptr || last_truth->position_m != s.truth.position_m ||
                        last_truth->direction != s.truth.direction)) {
      PoseToLcm(s.truth, t, t, tracker, &pmsg);
      writer->Write(pose_channel, t, pmsg);
      last_truth = &s.truth;
    }
    FrameToLcm(s.frame, t, source, 0, &fmsg);
    writer->Write(kChannelFrameRaw, t, fmsg);
    if (calibrate) {
      calibrated = s.frame;
      calibrate(&calibrated);
      FrameToLcm(calibrated, t, source, 0, &fmsg);
      writer->Write(kChannelFrame, t, fmsg);
    }
  }
}

// ---------------------------------------------------------------------------------------------
std::string LogReadReport::Describe() const {
  std::string s;
  if (!complete) {
    s = fmt::format("{}: stopped at byte {} of {} (truncated or corrupt event after event {})",
                    path, bytes_read, file_size, events_read);
  }
  if (events_skipped > 0 || resyncs > 0) {
    if (!s.empty()) s += "; ";
    s += fmt::format("{}: {} corrupt event(s) skipped ({} bytes, {} resync(s))", path,
                     events_skipped, bytes_skipped, resyncs);
  }
  if (decode_failures > 0) {
    if (!s.empty()) s += "; ";
    s += fmt::format("{}: {} event(s) failed to decode", path, decode_failures);
  }
  return s;
}

namespace {
constexpr std::uint32_t kSyncWord = 0xEDA1DA01u;

std::uint32_t BigEndian32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}
std::int64_t BigEndian64(const std::uint8_t* p) {
  const std::uint64_t u = (std::uint64_t{BigEndian32(p)} << 32) | BigEndian32(p + 4);
  return static_cast<std::int64_t>(u);  // two's complement (C++20 semantics, GCC/Clang in C++17)
}
std::int32_t BigEndianInt32(const std::uint8_t* p) {
  return static_cast<std::int32_t>(BigEndian32(p));
}

// Events a corrupt region of `bytes` bytes between event numbers `before` and `after` hid: the
// gap in numbers when it is plausible, else one (event numbers in a corrupt log are data too).
std::int64_t LostEvents(std::int64_t before, std::int64_t after, std::int64_t bytes) {
  const std::int64_t fit = std::max<std::int64_t>(1, bytes / (LogReader::kHeaderBytes + 1));
  if (after <= before) return 1;
  const std::uint64_t gap =
      static_cast<std::uint64_t>(after) - static_cast<std::uint64_t>(before) - 1u;
  if (gap == 0) return 1;
  return gap > static_cast<std::uint64_t>(fit) ? fit : static_cast<std::int64_t>(gap);
}
}  // namespace

LogReader::LogReader(const std::string& path) {
  report_.path = path;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw std::runtime_error(path + ": no such file");
  if (S_ISDIR(st.st_mode)) throw std::runtime_error(path + ": is a directory, not a log");
  if (!S_ISREG(st.st_mode)) {
    throw std::runtime_error(path + ": not a regular file (a log is a file with a size)");
  }
  report_.file_size = static_cast<std::int64_t>(st.st_size);
  file_ = std::fopen(path.c_str(), "rb");
  if (file_ == nullptr) throw std::runtime_error(path + ": cannot open for reading");
}

LogReader::LogReader(const void* bytes, std::size_t size, const std::string& name)
    : memory_(static_cast<const std::uint8_t*>(bytes)) {
  report_.path = name;
  report_.file_size = static_cast<std::int64_t>(size);
}

LogReader::~LogReader() {
  if (file_ != nullptr) std::fclose(file_);
}

const std::uint8_t* LogReader::Bytes(std::int64_t pos, std::int64_t n) {
  if (pos < 0 || n < 0 || n > report_.file_size - pos) return nullptr;
  if (memory_ != nullptr) return memory_ + pos;
  if (file_pos_ != pos) {
    if (std::fseek(file_, static_cast<long>(pos), SEEK_SET) != 0) return nullptr;
    file_pos_ = pos;
  }
  buffer_.resize(static_cast<std::size_t>(n));
  const std::size_t got = std::fread(buffer_.data(), 1, buffer_.size(), file_);
  file_pos_ += static_cast<std::int64_t>(got);
  if (got != buffer_.size()) {  // the file shrank under us: treat the rest as missing
    report_.file_size = file_pos_;
    return nullptr;
  }
  return buffer_.data();
}

std::int64_t LogReader::ValidEventAt(std::int64_t pos) {
  const std::uint8_t* h = Bytes(pos, kHeaderBytes);
  if (h == nullptr || BigEndian32(h) != kSyncWord) return 0;
  const std::int32_t channel_len = BigEndianInt32(h + 20);
  const std::int32_t data_len = BigEndianInt32(h + 24);
  if (channel_len <= 0 || channel_len > kMaxChannelLength || data_len < 0) return 0;
  const std::int64_t len = std::int64_t{kHeaderBytes} + channel_len + data_len;
  const std::int64_t remaining = report_.file_size - pos;
  if (len > remaining) return 0;
  // Another event must follow, unless fewer than 4 bytes do (a torn last header: the event
  // itself is whole, and the tail is reported when reading gets there).
  if (remaining - len >= 4) {
    const std::uint8_t* next = Bytes(pos + len, 4);
    if (next == nullptr || BigEndian32(next) != kSyncWord) return 0;
  }
  return len;
}

std::int64_t LogReader::FindSync(std::int64_t from) {
  constexpr std::int64_t kChunk = 1 << 16;
  for (std::int64_t pos = from; pos + 4 <= report_.file_size;) {
    const std::int64_t n = std::min(kChunk, report_.file_size - pos);
    const std::uint8_t* p = Bytes(pos, n);
    if (p == nullptr) return -1;
    for (std::int64_t i = 0; i + 4 <= n; ++i) {
      if (p[i] == 0xED && BigEndian32(p + i) == kSyncWord) return pos + i;
    }
    pos += n - 3;  // a sync word may straddle the chunk boundary
  }
  return -1;
}

bool LogReader::Next(LogEventView* event) {
  std::int64_t pos = pos_;
  std::int64_t region_start = -1;
  std::int64_t len = 0;
  for (;;) {
    if (pos >= report_.file_size) return false;  // the end, on an event boundary
    len = ValidEventAt(pos);
    if (len > 0) break;
    if (region_start < 0) region_start = pos;
    pos = FindSync(pos + 1);
    if (pos < 0) {  // nothing readable up to the end: a torn last write or garbage
      report_.complete = false;
      pos_ = report_.file_size;
      return false;
    }
  }
  const std::uint8_t* h = Bytes(pos, kHeaderBytes);
  const std::int64_t eventnum = BigEndian64(h + 4);
  const std::int64_t utime = BigEndian64(h + 12);
  const std::int32_t channel_len = BigEndianInt32(h + 20);
  const std::int32_t data_len = BigEndianInt32(h + 24);
  const std::uint8_t* body = Bytes(pos + kHeaderBytes, len - kHeaderBytes);
  if (body == nullptr) {  // the file shrank between the check and the read
    report_.complete = false;
    pos_ = report_.file_size;
    return false;
  }
  if (region_start >= 0) {
    ++report_.resyncs;
    report_.bytes_skipped += pos - region_start;
    report_.events_skipped += LostEvents(last_eventnum_, eventnum, pos - region_start);
  }
  last_eventnum_ = eventnum;
  pos_ = pos + len;
  report_.bytes_read = pos_;
  ++report_.events_read;
  event->utime = utime;
  event->eventnum = eventnum;
  event->channel.assign(reinterpret_cast<const char*>(body), static_cast<std::size_t>(channel_len));
  event->data = body + channel_len;
  event->size = data_len;
  return true;
}

// ---------------------------------------------------------------------------------------------
bool Recording::has_currents() const {
  return std::any_of(samples.begin(), samples.end(),
                     [](const sensors::RecordedSample& s) { return s.currents_A.size() > 0; });
}
bool Recording::has_truth() const {
  return std::any_of(samples.begin(), samples.end(),
                     [](const sensors::RecordedSample& s) { return s.has_truth; });
}

namespace {

struct TimedPose {
  std::int64_t utime_sample;
  MagnetPose pose;
};
struct TimedCurrents {
  std::int64_t utime;
  Eigen::VectorXd currents_A;
};

template <typename Msg>
bool Decode(const LogEventView& ev, Msg* msg) {
  try {
    return msg->decode(ev.data, 0, ev.size) == ev.size;
  } catch (const std::exception&) {  // std::length_error / bad_alloc from a negative length
    return false;
  }
}

}  // namespace

bool DecodeEvent(const LogEventView& event, lcmt_sensor_frame* msg) { return Decode(event, msg); }
bool DecodeEvent(const LogEventView& event, lcmt_magnet_pose* msg) { return Decode(event, msg); }
bool DecodeEvent(const LogEventView& event, lcmt_coil_currents* msg) { return Decode(event, msg); }

double SecondsBetween(std::int64_t from_us, std::int64_t to_us) {
  std::int64_t d = 0;
  if (!__builtin_sub_overflow(to_us, from_us, &d)) return 1e-6 * static_cast<double>(d);
  return 1e-6 * (static_cast<double>(to_us) - static_cast<double>(from_us));
}

Recording LoadRecording(const std::string& path) {
  LogReader reader(path);
  return LoadRecording(&reader);
}

Recording LoadRecording(LogReader* reader_ptr) { return LoadRecording(reader_ptr, nullptr); }

Recording LoadRecording(LogReader* reader_ptr, const EventTap& tap) {
  LogReader& reader = *reader_ptr;
  Recording rec;
  std::vector<sensors::RecordedSample> raw, calibrated;
  std::map<std::string, std::vector<TimedPose>> refs;
  std::vector<TimedCurrents> currents;
  std::string raw_source, cal_source;

  LogEventView ev;
  lcmt_sensor_frame fmsg;
  lcmt_magnet_pose pmsg;
  lcmt_coil_currents cmsg;
  while (reader.Next(&ev)) {
    if (tap) tap(ev, &reader);
    if (ev.channel == kChannelFrameRaw || ev.channel == kChannelFrame) {
      sensors::RecordedSample s;
      if (!Decode(ev, &fmsg) || !FrameFromLcm(fmsg, &s.frame)) {
        reader.CountDecodeFailure();
        continue;
      }
      s.utime = ev.utime;
      if (ev.channel == kChannelFrameRaw) {
        if (raw.empty()) raw_source = fmsg.source;
        raw.push_back(std::move(s));
      } else {
        if (calibrated.empty()) cal_source = fmsg.source;
        calibrated.push_back(std::move(s));
      }
    } else if (ev.channel == kChannelCurrents) {
      if (!Decode(ev, &cmsg)) {
        reader.CountDecodeFailure();
        continue;
      }
      currents.push_back({cmsg.utime, CurrentsFromLcm(cmsg)});
    } else if (ev.channel == kChannelTruth ||
               ev.channel.rfind(kChannelPosePrefix, 0) == 0) {
      if (!Decode(ev, &pmsg)) {
        reader.CountDecodeFailure();
        continue;
      }
      const localize::PoseEstimate e = EstimateFromLcm(pmsg);
      const bool reference = ev.channel == kChannelTruth ||
                             ev.channel == PoseChannel("optotrak") ||
                             ev.channel == PoseChannel("velmex");
      if (reference) {
        refs[ev.channel].push_back({e.utime_sample, e.pose});
      } else {
        rec.estimates[ev.channel].push_back(e);
      }
    }
  }
  rec.report = reader.report();

  if (!raw.empty()) {
    rec.samples = std::move(raw);
    rec.frame_channel = kChannelFrameRaw;
    rec.source = raw_source;
  } else {
    rec.samples = std::move(calibrated);
    rec.frame_channel = kChannelFrame;
    rec.source = cal_source;
  }
  rec.frames_total = static_cast<std::int64_t>(rec.samples.size());

  const std::vector<TimedPose>* ref = nullptr;
  for (const char* name : {"MAGLOC_POSE_OPTOTRAK", "MAGLOC_POSE_VELMEX", "MAGLOC_TRUTH"}) {
    auto it = refs.find(name);
    if (it != refs.end() && !it->second.empty()) {
      ref = &it->second;
      rec.truth_channel = name;
      break;
    }
  }
  // Attach the latest reference pose / currents at or before each frame's sample time.
  // Currents are matched by their publish time (a current is in force once published).
  std::vector<TimedPose> ref_sorted;
  if (ref != nullptr) {
    ref_sorted = *ref;
    std::stable_sort(ref_sorted.begin(), ref_sorted.end(),
                     [](const TimedPose& a, const TimedPose& b) {
                       return a.utime_sample < b.utime_sample;
                     });
  }
  std::stable_sort(currents.begin(), currents.end(),
                   [](const TimedCurrents& a, const TimedCurrents& b) { return a.utime < b.utime; });
  for (sensors::RecordedSample& s : rec.samples) {
    const std::int64_t t = s.frame.utime_sample;
    if (!ref_sorted.empty()) {
      auto it = std::upper_bound(ref_sorted.begin(), ref_sorted.end(), t,
                                 [](std::int64_t v, const TimedPose& p) { return v < p.utime_sample; });
      if (it != ref_sorted.begin()) {
        s.has_truth = true;
        s.truth = std::prev(it)->pose;
      }
    }
    if (!currents.empty()) {
      auto it = std::upper_bound(currents.begin(), currents.end(), t,
                                 [](std::int64_t v, const TimedCurrents& c) { return v < c.utime; });
      if (it != currents.begin()) s.currents_A = std::prev(it)->currents_A;
    }
  }
  return rec;
}

// ---------------------------------------------------------------------------------------------
std::int64_t ExportCsv(const Recording& rec, const std::string& csv_path) {
  std::ofstream out(csv_path);
  if (!out) throw std::runtime_error(csv_path + ": cannot open for writing");
  int num_axes = 0;
  int num_coils = 0;
  for (const sensors::RecordedSample& s : rec.samples) {
    num_axes = std::max(num_axes, s.frame.num_axes());
    num_coils = std::max(num_coils, static_cast<int>(s.currents_A.size()));
  }
  const std::int64_t t0 = rec.samples.empty() ? 0 : rec.samples.front().frame.utime_sample;

  // Estimates are matched to frames by utime_sample.
  std::vector<std::string> est_names;
  std::vector<std::map<std::int64_t, const localize::PoseEstimate*>> est_by_time;
  for (const auto& [channel, list] : rec.estimates) {
    std::string name = channel.substr(std::string(kChannelPosePrefix).size());
    std::transform(name.begin(), name.end(), name.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    est_names.push_back(name);
    std::map<std::int64_t, const localize::PoseEstimate*> m;
    for (const auto& e : list) m[e.utime_sample] = &e;
    est_by_time.push_back(std::move(m));
  }

  out << "t_s,sequence,num_valid";
  out << ",truth_x_mm,truth_y_mm,truth_z_mm,truth_ux,truth_uy,truth_uz";
  for (const std::string& n : est_names) {
    out << fmt::format(",{0}_x_mm,{0}_y_mm,{0}_z_mm,{0}_ux,{0}_uy,{0}_uz,{0}_status", n);
  }
  const char axis_names[3] = {'x', 'y', 'z'};
  for (int i = 0; i < num_axes; ++i) out << fmt::format(",b{}{}_gauss", i / 3, axis_names[i % 3]);
  for (int c = 0; c < num_coils; ++c) out << fmt::format(",i{}_A", c);
  out << "\n";

  std::int64_t rows = 0;
  for (const sensors::RecordedSample& s : rec.samples) {
    out << fmt::format("{:.6f},{},{}", SecondsBetween(t0, s.frame.utime_sample),
                       s.frame.sequence, s.frame.num_valid());
    if (s.has_truth) {
      const auto& p = s.truth;
      out << fmt::format(",{:.4f},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f}", kMmPerM * p.position_m(0),
                         kMmPerM * p.position_m(1), kMmPerM * p.position_m(2), p.direction(0),
                         p.direction(1), p.direction(2));
    } else {
      out << ",,,,,,";
    }
    for (const auto& m : est_by_time) {
      auto it = m.find(s.frame.utime_sample);
      if (it == m.end()) {
        out << ",,,,,,,";
        continue;
      }
      const auto& p = it->second->pose;
      out << fmt::format(",{:.4f},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f},{}", kMmPerM * p.position_m(0),
                         kMmPerM * p.position_m(1), kMmPerM * p.position_m(2), p.direction(0),
                         p.direction(1), p.direction(2), static_cast<int>(it->second->status));
    }
    for (int i = 0; i < num_axes; ++i) {
      if (i < s.frame.num_axes() && s.frame.valid[static_cast<std::size_t>(i)]) {
        out << fmt::format(",{:.6g}", kGaussPerTesla * s.frame.field_T(i));
      } else {
        out << ",";
      }
    }
    for (int c = 0; c < num_coils; ++c) {
      if (c < s.currents_A.size()) {
        out << fmt::format(",{:.6g}", s.currents_A(c));
      } else {
        out << ",";
      }
    }
    out << "\n";
    ++rows;
  }
  out.close();
  if (!out) throw std::runtime_error(csv_path + ": write failed (disk full?)");
  return rows;
}

}  // namespace magloc::bus
