#include "magloc/bus/live_log.h"

#include <cstdio>
#include <exception>
#include <utility>

#include <fmt/format.h>

namespace magloc::bus {

LiveLog::LiveLog(const std::string& path, const std::vector<std::string>& inputs, std::string what)
    : out_(path, inputs, what), writer_(out_.temp_path()), what_(std::move(what)) {}

void LiveLog::Finish() {
  if (finished_) return;
  writer_.Close();
  out_.Commit();
  finished_ = true;
}

LiveLog::~LiveLog() {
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

}  // namespace magloc::bus
