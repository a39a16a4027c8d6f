"""Launch policy, in one place: how work is spread over a device.

* CPU: a launch's rows in bands, run concurrently by a thread pool (Warp runs one CPU launch on
  one thread); the plane kernels and the shadow maps use it.
* GPU: a light whose footprint is too small to fill the device has each pixel's planes split over
  several threads (``chunk_rows``), composited alone and summed in a fixed order.
* GPU: launches recorded once and replayed while their inputs stay, and a frame that repeats the
  last one run as one captured graph (``Replay``).

The numbers these decisions use are RenderOptions fields; docs/performance.md says how they were
chosen.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import warp as wp

from .options import DEFAULT_OPTIONS, RenderOptions


def default_threads() -> int:
    import os

    return max(1, os.cpu_count() or 1)


# A launch's work on one CPU core, roughly (ns; a 2-core Zen 3, docs/performance.md, min_band_ns): a
# light's plane kernel per pixel of its scissor and per plane; the composite, the primary rays and
# a split frame's resolve per pixel (the resolve per surface sample). A band's own launch costs
# 0.15-0.2 ms of Python under the GIL, so a small launch split into many bands runs slower than
# whole.
PLANE_PIXEL_NS, PLANE_NS, COMPOSITE_NS, PRIMARY_NS, RESOLVE_NS = 50.0, 0.5, 11.0, 250.0, 50.0


def plane_work(pixels: int, planes: int) -> float:
    return pixels * (PLANE_PIXEL_NS + PLANE_NS * planes)


class Bands:
    """Row bands of a launch on a CPU, run by a pool of ``threads`` threads (none for one thread or
    a GPU, where a launch runs whole). More bands than threads: light volumes are uneven on
    screen; but no band given less than ``min_band_ns`` of work. A launch's ``work`` is estimated
    (the constants above) and corrected by what the kernel's last launch took per unit of it (a
    kernel of many features, an omni light's exact slabs, costs ten times a plain one)."""

    def __init__(self, device, threads: int, min_band_ns: float = 0.0):
        self.device = device
        self.threads = threads
        self.min_band_ns = min_band_ns
        self.pool = ThreadPoolExecutor(threads) if device.is_cpu and threads > 1 else None
        self.count = threads * 8 if self.pool is not None else 1
        self._loaded: set = set()
        self._per_unit: dict = {}  # kernel: measured ns per unit of estimated work

    def run(self, kernel, rows: int, launch, bands: int | None = None, work: float | None = None):
        """``launch(first_row, end_row, band)`` for bands of ``rows`` rows (one call, band 0, without
        a pool or for fewer rows than two per thread); ``bands``: how many (default: ``count``),
        and no more than ``work`` (the launch's estimated ns on one core, if given) over
        min_band_ns. A band's index is its own: a CPU's atomic add is a plain read-modify-write,
        so counters that bands share would race."""
        if self.pool is None:
            launch(0, rows, 0)
            return
        bands = bands or self.count
        sized = work is not None and work > 0 and self.min_band_ns > 0
        if sized:
            bands = min(bands, int(work * self._per_unit.get(kernel, 1.0) // self.min_band_ns))
        spent = []

        def timed(a, b, band):
            t = time.perf_counter()
            launch(a, b, band)
            spent.append(time.perf_counter() - t)

        first = kernel not in self._loaded  # its first launch loads (or compiles) its module
        self._loaded.add(kernel)
        if rows < 2 * self.threads or bands <= 1:
            timed(0, rows, 0)
        else:
            bands = min(rows, bands)
            edges = np.linspace(0, rows, bands + 1).astype(int)
            todo = [(int(edges[b]), int(edges[b + 1]), b) for b in range(bands) if edges[b + 1] > edges[b]]
            if first:
                timed(*todo.pop(0))  # before the threads: they must not race on loading the module
            list(self.pool.map(lambda t: timed(*t), todo))
        if sized and not first:
            self._per_unit[kernel] = sum(spent) * 1e9 / work

    def close(self):
        if self.pool is not None:
            self.pool.shutdown()


@dataclass(frozen=True)
class Chunks:
    """How a light's planes are split over threads: one ``table`` row (row, chunk, chunks of the row,
    planes per chunk) per launch row, and the chunks of each row of the scissor (``per_row``)."""

    table: np.ndarray
    per_row: np.ndarray

    @property
    def most(self) -> int:
        return int(self.per_row.max())


def chunk_rows(est: np.ndarray, width: int, target: int | None = None, forced: int | None = None,
               options: RenderOptions = DEFAULT_OPTIONS) -> Chunks | None:
    """How a light's planes are split over threads, from ``est``, an upper bound of the planes of
    each pixel in each row of its scissor (``planes_in``). Each chunk thread takes P of its pixel's
    planes, the last one the remainder, so a row with more planes has more chunks and every thread
    about as many planes: the heaviest pixels do not set the kernel's length (the GPU issues a
    thread's planes one after another). ``target``: the threads to aim at; P is the least (but >=
    options.min_chunk_planes) for which the launch stays within it. ``forced``: that many chunks
    for every row instead. The table's last entries are the rows' last chunks (they hold the
    remainder and the surface: the shortest threads go last). None: one thread per pixel."""
    est = np.maximum(np.asarray(est, np.int64), 0)
    top = int(est.max(initial=0))
    if forced is not None:
        if forced <= 1:
            return None
        n = np.full(len(est), int(forced))
        per = np.maximum(-(-est // n), 1)
    else:
        P = _least_planes(est, width, target, options.min_chunk_planes, top, options.max_chunks)
        if P is None:
            return None
        n, per = np.clip(-(-est // P), 1, options.max_chunks), np.full(len(est), P)
        if n.max() <= 1:
            return None
    y = np.repeat(np.arange(len(est)), n)
    c = np.concatenate([np.arange(k) for k in n])
    table = np.stack([y, c, n[y], per[y]], axis=1).astype(np.int32)
    last = table[:, 1] == table[:, 2] - 1
    return Chunks(table=np.concatenate([table[~last], table[last]]), per_row=n.astype(np.int32))


def _least_planes(est: np.ndarray, width: int, target: int, lo: int, top: int, max_chunks: int) -> int | None:
    """The least P in [lo, top) for which the rows' chunks (ceil(est / P), clipped to 1 ..
    max_chunks) times ``width`` stay within ``target`` threads, or None. The count never grows
    with P, so a bisection finds it: a light's set-up runs every frame its light moves."""
    def fits(P):
        return width * int(np.clip(-(-est // P), 1, max_chunks).sum()) <= target

    if lo >= top or not fits(top - 1):
        return None
    a, b = lo, top - 1  # fits(b); the answer lies in [a, b]
    while a < b:
        m = (a + b) // 2
        if fits(m):
            b = m
        else:
            a = m + 1
    return a


def planes_in(bounds: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Per row, the planes whose slab [bounds[k], bounds[k+1]] meets [lo, hi] (none where lo > hi):
    every sample a ray in that span can take lies in one of them."""
    n = len(bounds) - 1
    first = np.clip(np.searchsorted(bounds, lo, "left") - 1, 0, n - 1)
    last = np.clip(np.searchsorted(bounds, hi, "right") - 1, 0, n - 1)
    return np.where(lo <= hi, np.maximum(last - first + 1, 0), 0)


def chunks_for(options: RenderOptions, device, width: int, est: np.ndarray, planes: int) -> Chunks | None:
    """The split of a light's planes on ``device``: forced by options.plane_chunks, else aimed at
    options.chunk_threads or a GPU's SMs x chunk_threads_per_sm (a few resident threads per core of
    every SM hide the latency of the plane loop)."""
    if options.plane_chunks is not None:
        return chunk_rows(est, width, forced=max(1, min(int(options.plane_chunks), planes)), options=options)
    return chunk_rows(est, width, target=_chunk_target(options, device), options=options)


def _chunk_target(options: RenderOptions, device) -> int:
    return options.chunk_threads or device.sm_count * options.chunk_threads_per_sm


def splits_planes(options: RenderOptions, device) -> bool:
    """Whether lights' planes may be split over threads on ``device`` (see chunks_for)."""
    return options.plane_chunks is not None or options.chunk_threads is not None or device.is_cuda


def chunked_up_to(options: RenderOptions, device) -> int | None:
    """The most pixels a light's scissor may have for its planes to be split on ``device`` (None:
    never split). A scissor of more pixels than the chunks' target threads already has a thread
    per pixel past it (chunk_rows gives no split), so its rows' plane bounds need not be made."""
    if not splits_planes(options, device):
        return None
    return 1 << 62 if options.plane_chunks is not None else _chunk_target(options, device)


def run_ops(ops: list):
    """A recorded frame: arrays to clear and recorded launches, in order."""
    for op in ops:
        if isinstance(op, wp.array):
            op.zero_()
        else:
            op.launch()


@dataclass
class _Recorded:
    """A recorded launch, the arguments it was packed with and the objects they came from."""

    cmd: object  # wp.Launch
    block_dim: int | None
    owners: tuple
    args: list


def _same_argument(a, b) -> bool:
    # the same object, or an equal int (a float, struct, array or vector packs anew: 0.0 == -0.0)
    return a is b or (type(a) is type(b) and type(a) in (int, bool) and a == b)


class Replay:
    """Launches recorded once (wp.Launch) and replayed while their inputs are the same objects: a
    light's host cost per frame is then a key and a replay, not the packing of fifteen arguments
    (at 640x360 on a GPU, the host time of a launch is as long as a small light's kernel). A frame
    that repeats the last one reruns its launches as one captured graph: one host call for the
    frame, and none of the gaps that each launch's own submission leaves between kernels."""

    def __init__(self, device, graphs: bool):
        self.device = device
        self.graphs = graphs
        self._launches: dict = {}

    def clear(self):
        self._launches = {}

    def record(self, name, owners: tuple, kernel, dim, inputs, block_dim=None):
        """The launch of ``kernel`` recorded for ``name``, kept while ``owners`` (the objects its
        arguments come from) are the same objects. Where they are not, a launch of the same kernel
        recorded for ``name`` is updated in place: only the arguments that differ are packed
        again (a moving light's launch changes its frame, constants and a few arrays each frame;
        packing all twenty is most of its host time), else it is recorded anew from ``inputs()``.
        A launch handed out earlier for ``name`` is then this frame's: the caller replays the
        last frame's ops only while nothing was recorded since (Renderer's memo)."""
        hit = self._launches.get(name)
        if hit is not None and len(hit.owners) == len(owners) and all(a is b for a, b in zip(hit.owners, owners)):
            return hit.cmd
        args = inputs()
        if hit is not None and hit.cmd.kernel is kernel and hit.block_dim == block_dim and len(hit.args) == len(args):
            hit.cmd.set_dim(dim)
            for i, (a, b) in enumerate(zip(args, hit.args)):
                if not _same_argument(a, b):
                    hit.cmd.set_param_at_index(i, a)
        else:
            if len(self._launches) > 256:
                self._launches = {}
            cmd = wp.launch(kernel, dim=dim, inputs=args, device=self.device, record_cmd=True, block_dim=block_dim)
            hit = self._launches[name] = _Recorded(cmd=cmd, block_dim=block_dim, owners=owners, args=args)
        hit.owners, hit.args = owners, args
        return hit.cmd

    def rerun(self, ops: list, graph):
        """``ops`` again: as ``graph`` if given, else captured as a graph now (their first run is
        not captured, for it may load modules and place lights). Returns the graph, or None where
        graphs are off or the device cannot capture (then the ops run one by one, and graphs stay
        off)."""
        if not self.graphs:
            run_ops(ops)
            return None
        if graph is None:
            try:
                wp.capture_begin(self.device, force_module_load=False)
            except Exception:  # noqa: BLE001 (a device or Warp that cannot capture: launch one by one)
                self.graphs = False
                run_ops(ops)
                return None
            try:
                run_ops(ops)
            finally:
                graph = wp.capture_end(self.device)
        wp.capture_launch(graph)
        return graph
