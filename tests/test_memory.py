"""anima.memory.return_freed_memory gives the heap's free pages back (the AgentFormer OOM of docs/results/traj.md)."""

from __future__ import annotations

import json
import platform
import subprocess
import sys

import pytest

# glibc's dynamic mmap threshold rises to 32 MB after a large block is freed, so the 8 MB blocks that follow
# come from the heap; small live arrays between them keep that memory with the process after the blocks die
PATTERN = """
import json, sys
import numpy as np
from anima.memory import return_freed_memory

def rss_mb():
    return next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmRSS")) / 1024

first = np.ones(4_000_000); del first
keep, blocks = [], []
for _ in range(30):
    blocks.append(np.ones(1_000_000))
    keep.append(np.ones(100))
held = rss_mb(); del blocks
retained = rss_mb()
done = return_freed_memory()
print(json.dumps({"held": held, "retained": retained, "after": rss_mb(), "done": done}))
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's malloc (and /proc/self/status)")
def test_freed_heap_memory_goes_back_to_the_os():
    out = json.loads(subprocess.run([sys.executable, "-c", PATTERN], check=True, capture_output=True,
                                    text=True, timeout=120).stdout)
    assert out["done"], out
    assert out["retained"] > out["held"] - 60, f"glibc gave the blocks back by itself; the test shows nothing: {out}"
    freed = out["held"] - out["after"]
    assert freed > 0.8 * 240, out  # the 30 dead 8 MB blocks (240 MB) left the process
