"""touchsdf_common.memory: on glibc, bound_allocator_growth fixes malloc's mmap threshold at 128 KiB,
so image-sized blocks come from mmap (and go back to the system when freed) even after larger
blocks were freed; a threshold chosen in the environment is left alone.

Each case runs in a fresh interpreter (the tuning is process-wide and cannot be undone) and asks
glibc itself which blocks it served with mmap: mallinfo2's count of mmapped blocks, right after
malloc_trim(0) so that no free heap space can serve the request first.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest
from touchsdf_common.memory import MMAP_THRESHOLD_BYTES, bound_allocator_growth

GLIBC = platform.libc_ver()[0] == "glibc"
KIB = 1024
IMAGE_BYTES = 256 * 256 * 4  # one 32FC1 tactile image, the block the tuning is for

PROBE = r"""
import ctypes, ctypes.util, json, sys

class MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks",
                "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]

libc = ctypes.CDLL(ctypes.util.find_library("c"))
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]
libc.malloc_trim.argtypes = [ctypes.c_size_t]
libc.mallinfo2.restype = MallInfo2
applied = None
if sys.argv[1] == "tune":
    from touchsdf_common.memory import bound_allocator_growth
    applied = bound_allocator_growth()
big = libc.malloc(4 << 20)  # freeing an mmapped block raises glibc's dynamic threshold past it
libc.free(big)
blocks = {}
for size in map(int, sys.argv[2:]):
    libc.malloc_trim(0)
    before = libc.mallinfo2()
    block = libc.malloc(size)
    during = libc.mallinfo2()
    libc.free(block)
    after = libc.mallinfo2()
    blocks[size] = {"mmapped": during.hblks == before.hblks + 1,
                    "returned": after.hblkhd == before.hblkhd}
print(json.dumps({"applied": applied, "blocks": blocks}))
"""


def probe(mode: str, sizes: list[int], env: dict[str, str] | None = None) -> dict:
    """Run PROBE in a fresh interpreter: 'tune' calls bound_allocator_growth first, 'plain' not."""
    environ = {k: v for k, v in os.environ.items() if k != "MALLOC_MMAP_THRESHOLD_"}
    environ.update(env or {}, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run([sys.executable, "-c", PROBE, mode, *map(str, sizes)], env=environ,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, f"probe failed ({done.returncode}):\n{done.stderr}"
    result = json.loads(done.stdout.splitlines()[-1])
    result["blocks"] = {int(k): v for k, v in result["blocks"].items()}
    return result


glibc_only = pytest.mark.skipif(not GLIBC, reason="the tuning is glibc's mallopt; other C "
                                "libraries are covered by test_other_c_libraries_are_not_tuned")


@glibc_only
def test_without_the_tuning_glibc_serves_image_blocks_from_the_heap():
    """The control: glibc's dynamic threshold, raised by the 4 MiB free, keeps an image-sized
    block (and a 1 MiB one) out of mmap; this is what the tuning must change."""
    blocks = probe("plain", [IMAGE_BYTES, 1024 * KIB])["blocks"]
    assert not any(b["mmapped"] for b in blocks.values()), (
        f"untuned glibc mmapped {blocks} after a larger free: the probe cannot tell the tuning")


@glibc_only
def test_the_tuning_fixes_the_mmap_threshold_at_128_kib():
    assert MMAP_THRESHOLD_BYTES == 128 * KIB
    sizes = [64 * KIB, 127 * KIB, 128 * KIB, IMAGE_BYTES, 1024 * KIB]
    result = probe("tune", sizes)
    assert result["applied"] is True, "bound_allocator_growth must report mallopt's success"
    blocks = result["blocks"]
    for size in (64 * KIB, 127 * KIB):
        assert not blocks[size]["mmapped"], f"a {size // KIB} KiB block was mmapped: threshold low"
    for size in (128 * KIB, IMAGE_BYTES, 1024 * KIB):
        assert blocks[size]["mmapped"], (
            f"a {size // KIB} KiB block came from the heap after a 4 MiB free: the threshold is "
            f"not fixed at 128 KiB ({blocks})")
        assert blocks[size]["returned"], f"freeing the {size // KIB} KiB block kept its memory"


@glibc_only
def test_a_threshold_chosen_in_the_environment_is_left_alone():
    """With MALLOC_MMAP_THRESHOLD_=4 MiB, glibc keeps image blocks in the heap, and so must we."""
    result = probe("tune", [IMAGE_BYTES, 1024 * KIB], env={"MALLOC_MMAP_THRESHOLD_": str(4 << 20)})
    assert result["applied"] is False, "bound_allocator_growth must not override the user's value"
    assert not any(b["mmapped"] for b in result["blocks"].values()), (
        f"the user's 4 MiB threshold was overridden: {result['blocks']}")


def test_the_environment_variable_alone_disables_the_tuning(monkeypatch):
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "262144")
    assert bound_allocator_growth() is False


@pytest.mark.skipif(GLIBC, reason="glibc is tuned (the tests above); this is for other C libraries")
def test_other_c_libraries_are_not_tuned(monkeypatch):
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_", raising=False)
    assert bound_allocator_growth() is False
