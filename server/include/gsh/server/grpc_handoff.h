#pragma once
// Happens-before edges through gRPC that ThreadSanitizer cannot see.
//
// Debian's gRPC is not built with ThreadSanitizer, so the synchronisation inside it is invisible:
// when our code hands a call to gRPC (StartRead, StartWrite, Finish, an async client call) and
// gRPC calls back on another thread (OnReadDone, OnWriteDone, OnDone, a completion callback),
// everything our code did before reads as racing with what it does after. HandToGrpc(call)
// before the hand-over and BackFromGrpc(call) first thing in the callback, on the same address,
// make that edge visible, so that `make test-tsan` still checks every access of our own code
// (tests/tsan/own_races.py). The same pair marks the end of a call for the server's shutdown:
// grpc::Server::Shutdown returns only after every reactor's OnDone has returned, and the
// service (which those reactors read) is destroyed after it. They compile to nothing outside ThreadSanitizer builds.

#if defined(__SANITIZE_THREAD__)
#define GSH_THREAD_SANITIZER 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define GSH_THREAD_SANITIZER 1
#endif
#endif

#ifdef GSH_THREAD_SANITIZER
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace gsh::server {

inline void HandToGrpc([[maybe_unused]] const void* call) {
#ifdef GSH_THREAD_SANITIZER
  __tsan_release(const_cast<void*>(call));
#endif
}

inline void BackFromGrpc([[maybe_unused]] const void* call) {
#ifdef GSH_THREAD_SANITIZER
  __tsan_acquire(const_cast<void*>(call));
#endif
}

}  // namespace gsh::server
