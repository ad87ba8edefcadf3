#!/usr/bin/python3
"""Sums a LibTorch / PyTorch Chrome trace (fa_nets_bench --profile, or torch.autograd.profiler's
export_chrome_trace) per operator: self time (an op's time minus the ops it calls), calls, share.

  /usr/bin/python3 tools/bench/profile_ops.py TRACE.json [TOP]
"""
import json
import sys
from collections import defaultdict


def main():
    events = json.load(open(sys.argv[1]))
    if isinstance(events, dict):
        events = events.get("traceEvents", [])
    top = int(sys.argv[2]) if len(sys.argv) > 2 else 25
    spans = sorted((e for e in events if e.get("ph") == "X"), key=lambda e: (e.get("tid", 0), e["ts"], -e["dur"]))
    self_us, calls = defaultdict(float), defaultdict(int)
    stack = []  # (end, name) of the enclosing ops on this thread
    for e in spans:
        start, end = e["ts"], e["ts"] + e["dur"]
        while stack and stack[-1][0] <= start:
            stack.pop()
        if stack:
            self_us[stack[-1][1]] -= e["dur"]
        self_us[e["name"]] += e["dur"]
        calls[e["name"]] += 1
        stack.append((end, e["name"]))
    total = sum(self_us.values())
    print("%-36s %10s %7s %6s" % ("op", "self ms", "calls", "share"))
    for name, us in sorted(self_us.items(), key=lambda kv: -kv[1])[:top]:
        print("%-36s %10.1f %7d %5.1f%%" % (name[:36], us / 1e3, calls[name], 100 * us / total))
    print("%-36s %10.1f" % ("total", total / 1e3))


if __name__ == "__main__":
    main()
