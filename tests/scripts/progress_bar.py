#!/usr/bin/python3
"""The CLI's progress bar: drawn on stderr when it is a terminal and the run lasts over a second,
redrawn in place with '\\r' and erased at the end; nothing when stderr is a file or with --quiet.

    progress_bar.py WARPCUBES_CLI

Exit status 0 pass, 1 fail, 77 skip (no pseudo terminals, or a machine so fast that the run ends
before the bar's one-second delay).
"""
import os
import subprocess
import sys
import tempfile
import time


def run_on_pty(cmd):
    """Runs cmd with stderr on a pseudo terminal; returns (status, stderr bytes, stdout bytes, seconds)."""
    import pty
    master, slave = pty.openpty()
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    seen = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        seen += chunk
    out = proc.stdout.read()
    status = proc.wait()
    os.close(master)
    return status, seen, out, time.monotonic() - start


def main():
    cli = sys.argv[1]
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        mesh = os.path.join(tmp, "out.ply")
        cmd = [cli, "extract", "--field", "gyroid:256", "-o", mesh]
        try:
            status, seen, out, seconds = run_on_pty(cmd)
        except OSError as e:
            print("SKIP: no pseudo terminal: %s" % e)
            return 77
        if status != 0:
            failures.append("extract on a terminal exited %d" % status)
        text = seen.decode("utf-8", "replace")
        if seconds < 1.3:
            print("SKIP: the run took %.2f s, under the bar's one-second delay" % seconds)
            return 77
        if "\r" not in text or "warpcubes: " not in text or "%" not in text or "[" not in text:
            failures.append("no progress bar on the terminal after %.1f s: %r" % (seconds, text[:200]))
        elif text.rstrip(" \r") and not text.endswith("\r"):
            failures.append("the bar is not erased at the end: %r" % text[-120:])
        else:
            # Erased: after the last bar, only blanks and '\r' remain; every drawn line is one line.
            last = text.rfind("warpcubes: ")
            tail = text[text.find("\r", last):]
            if tail.strip(" \r"):
                failures.append("text left after the bar: %r" % tail[:120])
            if "\n" in text:
                failures.append("the bar wrote a newline: %r" % text[:200])
        if b"\r" in out:
            failures.append("progress text on stdout")
        stages = [s for s in ("extract", "warp") if "warpcubes: " + s in text]
        print("bar seen for %.1f s run, stages drawn: %s" % (seconds, ", ".join(stages) or "none"))

        # --quiet on a terminal: nothing at all.
        status, seen, out, _ = run_on_pty(cmd + ["--quiet"])
        if status != 0 or seen or out:
            failures.append("--quiet printed something: %r %r" % (seen[:120], out[:120]))

        # stderr a file: nothing on it.
        with open(os.path.join(tmp, "err.txt"), "w+b") as err:
            status = subprocess.call(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
            err.seek(0)
            written = err.read()
        if status != 0 or written:
            failures.append("stderr to a file got %r (status %d)" % (written[:120], status))

    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
