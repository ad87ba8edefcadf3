#!/usr/bin/python3
"""Start-up time of flowanything commands: the best of N runs (wall clock), per command.
Usage: /usr/bin/python3 tools/check/startup_times.py BINARY [N]   (needs ../shared/data)"""
import os, subprocess, sys, tempfile, time

def main(binary, n):
    here = os.path.dirname(os.path.abspath(__file__))
    s = os.path.normpath(os.path.join(here, "../../../shared/data/flow_gt/sintel_alley"))
    out = tempfile.mkdtemp()
    cmds = {
        "--help": ["--help"],
        "eval (one pair)": ["eval", "--pred", s + "/frame_0001.flo", "--gt", s + "/frame_0001.flo"],
        "viz (one flow)": ["viz", s + "/frame_0001.flo", "--out", out + "/v.png"],
    }
    for name, args in cmds.items():
        best = 1e9
        for _ in range(n):
            t = time.perf_counter()
            subprocess.run([binary] + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
            best = min(best, time.perf_counter() - t)
        print(f"{name:18s} {best * 1000:7.1f} ms")

if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 7)
