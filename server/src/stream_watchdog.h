#pragma once
// Ends streams that wait too long for their client's next message (ServerConfig::
// stream_idle_timeout_seconds). One thread for the whole server, woken a few times per timeout;
// private to gsh_service.
//
// A stream registers a Watch, marks it idle while a read waits for the client and busy once the
// message arrives, and clears on_idle before it is deleted. The watchdog calls on_idle at most
// once per watch, holding the watch's (recursive) mutex, so a stream cannot be deleted while
// on_idle runs, and gRPC may run the stream's reactions inline on the watchdog's thread.
// Drain() (the server shutting down) does the same at once for every idle stream, whatever the
// timeout: a stream between two messages has nothing in flight to finish.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <thread>

namespace gsh::server {

class StreamWatchdog {
 public:
  using Clock = std::chrono::steady_clock;

  struct Watch {
    std::recursive_mutex mutex;
    std::function<void(bool draining)> on_idle;  // cleared by the stream when it is done
    bool idle = false;              // a read is waiting for the client
    Clock::time_point idle_since;
    bool fired = false;
  };

  // timeout <= 0: no timeout (no thread); Drain still ends idle streams.
  explicit StreamWatchdog(std::chrono::milliseconds timeout);
  ~StreamWatchdog();
  StreamWatchdog(const StreamWatchdog&) = delete;
  StreamWatchdog& operator=(const StreamWatchdog&) = delete;

  std::chrono::milliseconds timeout() const { return timeout_; }
  std::shared_ptr<Watch> Add();
  void Remove(const std::shared_ptr<Watch>& watch);
  // Ends every idle stream now (on_idle(true)); from then on draining() is true, and a stream
  // about to wait for its next message ends instead.
  void Drain();
  bool draining() const { return draining_.load(); }

  // Helpers for the stream: under the watch's mutex.
  static void MarkIdle(Watch* watch);
  static void MarkBusy(Watch* watch);

 private:
  void Run();
  // on_idle(draining) for each watch idle since before `cutoff` (now, when draining).
  void Fire(Clock::time_point cutoff, bool draining);

  const std::chrono::milliseconds timeout_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::atomic<bool> draining_{false};
  std::set<std::shared_ptr<Watch>> watches_;
  std::thread thread_;
};

}  // namespace gsh::server
