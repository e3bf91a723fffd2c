// LcmBus: a small typed publish/subscribe interface over lcm::LCM (any provider URL).
//
//   LcmBus bus("udpm://239.255.76.67:7667?ttl=0");
//   bus.Subscribe<lcmt_magnet_pose>("MAGLOC_POSE_OPTOTRAK", [](const lcmt_magnet_pose& m) {...});
//   bus.Publish("MAGLOC_CURRENTS", msg);
//   bus.Handle(0.01);  // dispatches received messages to the handlers, on the calling thread
//
// One instance per thread (lcm::LCM is not meant to be shared across threads); handlers run in
// Handle() on the thread that calls it.
#pragma once

#include <climits>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

namespace magloc::bus {

class BusError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class LcmBus {
 public:
  /// @throws BusError if the provider cannot be opened (bad URL, no multicast route, ...).
  explicit LcmBus(const std::string& url) : url_(url), lcm_(std::make_unique<lcm::LCM>(url)) {
    if (!lcm_->good()) {
      throw BusError("cannot open LCM provider '" + url +
                     "' (for udpm on loopback: a multicast route on lo, e.g. "
                     "`ip route add 224.0.0.0/4 dev lo`)");
    }
  }

  template <typename T>
  void Publish(const std::string& channel, const T& msg) {
    lcm_->publish(channel, &msg);
  }

  template <typename T>
  void Subscribe(const std::string& channel, std::function<void(const T&)> handler) {
    auto h = std::make_unique<Handler<T>>();
    h->fn = std::move(handler);
    h->bad = &bad_messages_;
    h->failed = &handler_failures_;
    // Raw subscription, decoded here: lcm-gen's decode throws (std::length_error, bad_alloc) on
    // a hostile array count, and nothing may unwind through LCM's C dispatch.
    lcm_->subscribe(channel, &Handler<T>::OnRaw, h.get());
    handlers_.push_back(std::move(h));
  }

  /// Messages on a subscribed channel that did not decode as its type (counted, dropped).
  long bad_messages() const { return bad_messages_; }
  /// Handler calls that threw (counted; the exception does not reach LCM's C code).
  long handler_failures() const { return handler_failures_; }

  /// Waits up to `timeout_s` for messages and dispatches them; returns the number handled
  /// (0 on timeout, < 0 on error).
  int Handle(double timeout_s) {
    int n = 0;
    int r = lcm_->handleTimeout(static_cast<int>(timeout_s * 1000.0));
    while (r > 0) {
      ++n;
      r = lcm_->handleTimeout(0);
    }
    return r < 0 ? r : n;
  }

  const std::string& url() const { return url_; }
  lcm::LCM& raw() { return *lcm_; }

 private:
  struct HandlerBase {
    virtual ~HandlerBase() = default;
  };
  template <typename T>
  struct Handler final : HandlerBase {
    std::function<void(const T&)> fn;
    long* bad = nullptr;
    long* failed = nullptr;
    void OnRaw(const lcm::ReceiveBuffer* rbuf, const std::string&) {
      T msg;
      try {
        if (rbuf->data_size > static_cast<std::uint32_t>(INT32_MAX) ||
            msg.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) < 0) {
          ++*bad;
          return;
        }
      } catch (...) {
        ++*bad;
        return;
      }
      try {
        fn(msg);
      } catch (...) {
        ++*failed;
      }
    }
  };

  std::string url_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::vector<std::unique_ptr<HandlerBase>> handlers_;
  long bad_messages_ = 0;
  long handler_failures_ = 0;
};

}  // namespace magloc::bus
