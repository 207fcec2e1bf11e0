"""reduction.heap: a Dask-like MALLOC_TRIM_THRESHOLD_ makes every block of 128 KiB or more a
fresh mmap whose pages fault in again; within heap_temporaries the blocks are reused (page
faults counted by the kernel, getrusage), and outside the setting is back."""

import os
import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent("""
    import resource, numpy as np
    from reduction.heap import heap_temporaries

    def faults(n=100):
        r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(n):
            a = np.ones(1 << 17)          # 1 MiB, written
            del a
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0

    before = faults()
    with heap_temporaries():
        faults(1)
        inside = faults()
    print(before, inside, faults())
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_heap_temporaries_reuse_blocks_under_a_dask_trim_threshold():
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    before, inside, after = map(int, out.stdout.split())
    assert before > 100 * 200          # 256 pages per MiB, each faulted in again
    assert inside < before / 20
    assert after > 100 * 200           # the process's setting back


def test_heap_temporaries_is_a_no_op_without_the_setting(monkeypatch):
    from reduction.heap import heap_temporaries
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with heap_temporaries():
        x = sum(range(10))
    assert x == 45
