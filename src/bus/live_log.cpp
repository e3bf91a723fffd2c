#include "magloc/bus/live_log.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>
#include <utility>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::bus {

namespace {

constexpr std::uint8_t kLcmSync[4] = {0xED, 0xA1, 0xDA, 0x01};
constexpr const char* kTempInfix = ".tmp-";
constexpr std::size_t kTempSuffixChars = 6;  // mkstemp's XXXXXX

std::string FolderOf(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

// NAME.tmp-XXXXXX: the position of ".tmp-", or npos.
std::size_t TempInfixAt(const std::string& name) {
  const std::size_t at = name.rfind(kTempInfix);
  if (at == std::string::npos || at == 0) return std::string::npos;
  return name.size() == at + std::strlen(kTempInfix) + kTempSuffixChars ? at : std::string::npos;
}

bool BeginsWithAnLcmEvent(int fd) {
  std::uint8_t head[4] = {0, 0, 0, 0};
  return ::pread(fd, head, sizeof head, 0) == static_cast<ssize_t>(sizeof head) &&
         std::memcmp(head, kLcmSync, sizeof head) == 0;
}

}  // namespace

std::vector<AbandonedRecording> FindAbandonedRecordings(const std::string& folder) {
  std::vector<AbandonedRecording> out;
  DIR* dir = ::opendir(folder.c_str());
  if (dir == nullptr) return out;
  while (const dirent* e = ::readdir(dir)) {
    const std::string name = e->d_name;
    if (TempInfixAt(name) == std::string::npos) continue;
    const std::string path = (folder == "/" ? "" : folder) + "/" + name;
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) continue;
    struct stat st {};
    // A live recording holds its temporary locked; one nobody holds was abandoned.
    if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && BeginsWithAnLcmEvent(fd) &&
        ::flock(fd, LOCK_EX | LOCK_NB) == 0) {
      out.push_back({path, static_cast<std::int64_t>(st.st_size)});
    }
    ::close(fd);
  }
  ::closedir(dir);
  std::sort(out.begin(), out.end(), [](const AbandonedRecording& a, const AbandonedRecording& b) {
    return a.path < b.path;
  });
  return out;
}

RecoveredRecording RecoverRecording(const std::string& tmp, const std::string& out_given) {
  io::CheckRegularFile(tmp);
  std::string out = out_given;
  if (out.empty()) {
    const std::string name =
        tmp.substr(tmp.rfind('/') == std::string::npos ? 0 : tmp.rfind('/') + 1);
    const std::size_t at = TempInfixAt(name);
    if (at == std::string::npos) {
      throw io::FileError(tmp + ": not named NAME.tmp-XXXXXX; say where it goes with --out LOG");
    }
    out = tmp.substr(0, tmp.size() - (name.size() - at));
    if (::access(out.c_str(), F_OK) == 0) {
      throw io::FileError(
          tmp + ": " + out +
          " exists (a recording that ended); say where this one goes with --out LOG");
    }
  }
  io::CheckOutputPath(out, {tmp}, "--out");
  {
    const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw io::FileError(tmp + ": cannot open: " + std::strerror(errno));
    const bool lcm = BeginsWithAnLcmEvent(fd);
    const bool free = ::flock(fd, LOCK_EX | LOCK_NB) == 0;
    ::close(fd);
    if (!lcm) throw io::FileError(tmp + ": not an LCM log (it does not begin with an event)");
    if (!free) throw io::FileError(tmp + ": a recording is still writing it");
  }
  RecoveredRecording r;
  r.path = out;
  {
    LogReader reader(tmp);
    LogEventView ev;
    while (reader.Next(&ev)) {
    }
    const LogReadReport& rep = reader.report();
    if (rep.events_read == 0) throw io::FileError(tmp + ": not an LCM log (no event reads)");
    r.events = rep.events_read;
    r.bytes = rep.bytes_read;
    r.torn_bytes = rep.file_size - rep.bytes_read;
    r.corrupt_regions = rep.resyncs;
  }
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0)
    throw io::WriteError(tmp + ": cannot open to cut its torn end: " + std::strerror(errno));
  if ((r.torn_bytes > 0 && ::ftruncate(fd, static_cast<off_t>(r.bytes)) != 0) || ::fsync(fd) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    throw io::WriteError(tmp + ": " + why);
  }
  ::close(fd);
  if (std::rename(tmp.c_str(), out.c_str()) != 0) {
    throw io::WriteError(tmp + ": cannot rename to " + out + ": " + std::strerror(errno));
  }
  return r;
}

LiveLog::LiveLog(const std::string& path, const std::vector<std::string>& inputs, std::string what)
    : out_(path, inputs, what), writer_(out_.temp_path()), what_(std::move(what)) {
  if (out_.temp_path() == out_.path()) return;  // written in place (/dev/null, a FIFO)
  lock_fd_ = ::open(out_.temp_path().c_str(), O_RDONLY | O_CLOEXEC);
  if (lock_fd_ >= 0) (void)::flock(lock_fd_, LOCK_EX | LOCK_NB);
  for (const AbandonedRecording& a : FindAbandonedRecordings(FolderOf(out_.path()))) {
    fmt::print(stderr,
               "warning: {} ({} bytes) is the temporary file of a recording that never ended "
               "(killed?); recover it with: magloc record --recover {}\n",
               a.path, a.bytes, a.path);
  }
}

void LiveLog::Finish() {
  if (finished_) return;
  writer_.Close();
  out_.Commit();
  finished_ = true;
}

LiveLog::~LiveLog() {
  if (lock_fd_ >= 0) ::close(lock_fd_);
  if (finished_) return;
  // The run ended early. Keep what was recorded beside the target, never over it.
  try {
    writer_.Close();
  } catch (const std::exception& e) {
    fmt::print(stderr, "{} {}: {}\n", what_, out_.path(), e.what());
  }
  if (out_.temp_path() == out_.path()) return;  // written in place (/dev/null, a FIFO)
  const std::string partial = PartialPath(out_.path());
  if (writer_.events_written() > 0 && std::rename(out_.temp_path().c_str(), partial.c_str()) == 0) {
    fmt::print(stderr, "{} {}: the run ended early; the {} event(s) recorded so far are in {}\n",
               what_, out_.path(), writer_.events_written(), partial);
  }
  // Otherwise ~AtomicOutput removes the (empty) temporary; the target is untouched.
}

/// The LCM instance of a BusRecorder and its one subscription (MAGLOC_.*), writing raw events.
class LcmReceiver {
 public:
  LcmReceiver(const std::string& url, std::atomic<std::int64_t>* events)
      : lcm_(url), events_(events) {}
  bool good() { return lcm_.good(); }
  void Start(LogWriter* writer) {
    writer_ = writer;
    lcm_.subscribe("MAGLOC_.*", &LcmReceiver::On, this);
  }
  int Handle(int timeout_ms) { return lcm_.handleTimeout(timeout_ms); }
  /// The first write error ("" none); the events after it are dropped.
  const std::string& error() const { return error_; }

 private:
  // Called from within liblcm's dispatch: an exception must not unwind through it (the
  // receive buffer would never go back to liblcm's ring, which then aborts the process at
  // teardown, `lcm_ringbuf_dealloc`). The error is kept for Run() instead.
  void On(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    if (!error_.empty()) return;
    try {
      writer_->WriteRaw(channel, rbuf->recv_utime, rbuf->data, static_cast<int>(rbuf->data_size));
      ++*events_;
    } catch (const std::exception& e) {
      error_ = e.what();
    }
  }
  lcm::LCM lcm_;
  std::atomic<std::int64_t>* events_;
  LogWriter* writer_ = nullptr;
  std::string error_;
};

BusRecorder::BusRecorder(const std::string& url, const std::string& path,
                         const std::vector<std::string>& inputs, std::string what)
    : receiver_(std::make_unique<LcmReceiver>(url, &events_)), what_(std::move(what)) {
  if (!receiver_->good()) throw std::runtime_error(what_ + ": cannot open the LCM provider " + url);
  log_ = std::make_unique<LiveLog>(path, inputs, what_);
  receiver_->Start(&log_->writer());
  thread_ = std::thread([this] { Run(); });
}

BusRecorder::~BusRecorder() { Join(); }

void BusRecorder::Run() {
  try {
    // The writer flushes itself every second while events come; an idle bus flushes here.
    // (A flush per event costs a write(2) each: at the 8 kHz of the measured currents the
    // socket overflowed and a quarter of the events were lost.)
    while (!stop_) {
      const int n = receiver_->Handle(100);
      if (!receiver_->error().empty()) {
        error_ = receiver_->error();
        failed_ = true;
        return;
      }
      if (n == 0) log_->writer().Flush();
      // A signal interrupts the wait (EINTR): the stop, not a receive failure.
      if (n < 0 && errno != EINTR) {
        error_ = "LCM receive failed";
        failed_ = true;
        return;
      }
    }
    while (receiver_->Handle(0) > 0) {
    }
    if (!receiver_->error().empty()) throw std::runtime_error(receiver_->error());
    log_->writer().Close();
  } catch (const std::exception& e) {
    error_ = e.what();
    failed_ = true;
  }
}

void BusRecorder::Join() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void BusRecorder::Stop() {
  Join();
  if (!error_.empty()) throw std::runtime_error(what_ + ": " + error_);
  try {
    log_->Finish();
  } catch (const std::exception& e) {
    throw std::runtime_error(what_ + ": " + e.what());
  }
}

ArrayRecording RecordArray(sensors::SensorArray* array, const std::string& source,
                           double duration_s, const std::atomic<bool>& stop, LogWriter* writer,
                           const std::function<void(double elapsed_s)>& progress) {
  ArrayRecording out;
  lcmt_sensor_frame msg;
  sensors::SensorFrame frame;
  const auto t0 = std::chrono::steady_clock::now();
  for (;;) {
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (elapsed >= duration_s || stop.load()) break;
    if (progress) progress(elapsed);
    const sensors::ReadStatus st = array->Read(&frame, 0.1);
    if (st == sensors::ReadStatus::kOk) {
      const auto utime = std::chrono::duration_cast<std::chrono::microseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
      FrameToLcm(frame, utime, source, static_cast<std::int32_t>(out.faults), &msg);
      writer->Write(kChannelFrameRaw, utime, msg);
      ++out.frames;
    } else if (st == sensors::ReadStatus::kFault) {
      ++out.faults;
    }
  }
  return out;
}

}  // namespace magloc::bus
