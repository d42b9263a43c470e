#!/usr/bin/env python3
"""Fails on the ThreadSanitizer reports of a race between two accesses of our own code.

Debian's gRPC is not built with ThreadSanitizer, so TSan cannot see its synchronisation and
reports hundreds of races in gRPC's inline code, none of which we can fix. Suppressing every
report with a gRPC frame would hide our races too (every callback runs under gRPC frames), so
the gRPC tests run without such suppressions, their reports go to log files, and this script
judges them. Each racing access is owned by the first frame of its stack that is not neutral
(the C++ and protobuf headers, the sanitizer's interceptors, code generated into the build
directory from our .proto files): ours if that frame is in one of our source files. A report
whose accesses are all ours is a race in our code and fails; the rest (one side in gRPC's
headers or libraries, or a stack TSan could not restore) are counted and listed by owner. Any
report that is not a data race (a lock-order inversion, a leaked thread) fails.

Where our code hands a call to gRPC and gets it back on another thread, the hand-over is
annotated (server/include/gsh/server/grpc_handoff.h), so a correct hand-over is not a report.

usage: own_races.py SOURCE_DIR BUILD_DIR LOG_DIR_OR_FILE...   exit 1 on any race in our code,
       2 when there are no logs at all (a sign that the tests did not run under TSan)
"""
import collections
import os
import re
import sys

# "#3 function /path/file.cpp:12 (module+0x1f)"; the path is "<null>" without debug info.
FRAME = re.compile(r"^\s*#\d+ (.*) (\S+) \((\S+)\)$")
# "  Write of size 8 at ...", "  Previous atomic read of size 4 ...": the start of an access's stack.
ACCESS = re.compile(r"^  (Previous )?(atomic )?(write|read) of size", re.I)


def is_neutral(location, build_dir):
    return (location.startswith("/usr/include/c++/") or location.startswith("/usr/include/google/protobuf/")
            or "libsanitizer" in location or location.startswith(build_dir))


def owner(frames, source_dir, build_dir):
    """('ours' | 'theirs', frame) for one access's stack."""
    for function, location, module in frames:
        if is_neutral(location, build_dir):
            continue
        ours = location.startswith(source_dir) and not location.startswith(build_dir)
        return ("ours" if ours else "theirs"), f"{function} {location if location != '<null>' else module}"
    return "theirs", "(no frame)"


def accesses(report):
    """The stacks of the racing accesses (not the location or thread-creation stacks)."""
    stacks, current = [], None
    for line in report.splitlines():
        if ACCESS.match(line):
            current = []
            stacks.append(current)
        elif re.match(r"^  \S", line):
            current = None
        elif current is not None:
            m = FRAME.match(line)
            if m:
                current.append((m.group(1), m.group(2), m.group(3)))
    return stacks


def log_files(paths):
    for path in paths:
        if os.path.isdir(path):
            for name in sorted(os.listdir(path)):
                yield os.path.join(path, name)
        elif os.path.exists(path):
            yield path


def main(argv):
    source_dir = os.path.realpath(argv[1]) + "/"
    build_dir = os.path.realpath(argv[2]) + "/"
    files = list(log_files(argv[3:]))
    if not files:
        print(f"own_races: no ThreadSanitizer logs in {' '.join(argv[3:])}: did the tests run under TSan "
              "with log_path set? (Debian's gRPC always yields some reports)")
        return 2
    total, ours, theirs = 0, [], collections.Counter()
    for path in files:
        with open(path, errors="replace") as f:
            for report in f.read().split("WARNING: ThreadSanitizer:")[1:]:
                total += 1
                kind = report.strip().split("\n")[0]
                if not kind.startswith("data race"):  # a deadlock, a leaked thread...: always ours to look at
                    ours.append(([("ours", kind)], report))
                    continue
                owners = [owner(stack, source_dir, build_dir) for stack in accesses(report)]
                if owners and all(kind == "ours" for kind, _ in owners):
                    ours.append((owners, report))
                else:
                    theirs[next((frame for kind, frame in owners if kind == "theirs"), "(no access)")[:120]] += 1
    for owners, report in ours:
        print("IN OUR CODE: " + " and ".join(frame for _, frame in owners))
        print("WARNING: ThreadSanitizer:" + report.split("==================")[0])
    print(f"own_races: {total} ThreadSanitizer reports in {len(files)} logs; {len(ours)} between accesses of "
          f"our code; {total - len(ours)} with an access of gRPC's (its synchronisation is invisible to TSan), "
          "most frequent owners:")
    for frame, count in theirs.most_common(5):
        print(f"  {count:5d}  {frame}")
    return 1 if ours else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
