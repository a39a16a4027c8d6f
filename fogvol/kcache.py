"""Kernels and Warp functions specialized by a key, each built once per process.

A light's shading code, the plane kernel and the small tools built on them are Python factories
closed over compile-time choices (the feature set, the precision, the code-generation options).
``specialized(kind, key, build)`` is their one cache: the key must name everything the generated
code depends on, so that a changed option builds a new kernel instead of reusing an old one.
"""

from __future__ import annotations

from typing import Callable, Hashable, TypeVar

T = TypeVar("T")

_CACHES: dict[str, dict] = {}


def specialized(kind: str, key: Hashable, build: Callable[[], T]) -> T:
    """``build()``'s result for ``key`` among the ``kind`` cache's entries (built on first use)."""
    cache = _CACHES.setdefault(kind, {})
    hit = cache.get(key)
    if hit is None:
        hit = cache[key] = build()
    return hit


def built(kind: str) -> int:
    """How many entries of ``kind`` have been built (for tests and tools)."""
    return len(_CACHES.get(kind, {}))


def load(kernel, device, block_dim: int | None, what: str) -> float:
    """Load ``kernel``'s module on ``device`` before its first launch, saying on stderr when it has
    to be compiled (a new feature set takes a C++ or CUDA compile, 15-20 s on a laptop-class CPU;
    Warp keeps the result in its kernel cache). Returns the seconds spent compiling (0 when cached)."""
    import os
    import sys
    import time

    import warp as wp
    from warp._src import context as ctx  # where Warp keeps the compiled binaries' names

    module = kernel.module
    try:
        dim = ctx._resolve_launch_block_dim(device, block_dim)
        if module.execs.get((device.context, dim)) is not None:
            return 0.0
        out = os.path.join(wp.config.kernel_cache_dir, module.get_module_identifier(dim),
                           module._get_compile_output_name(device, block_dim=dim))
        cached = os.path.exists(out)
    except Exception:  # noqa: BLE001 (another Warp: no announcement, the launch loads it)
        return 0.0
    if cached:
        wp.load_module(module, device=device, block_dim=block_dim)
        return 0.0
    print(f"fogvol: compiling the kernel for {what} on {device} (once: Warp caches it in "
          f"{wp.config.kernel_cache_dir})", file=sys.stderr, flush=True)
    t = time.perf_counter()
    wp.load_module(module, device=device, block_dim=block_dim)
    return time.perf_counter() - t
