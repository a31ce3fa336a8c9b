"""Cost of content-keyed caching: hashing options, mesh_key, and what a shared EngineCache saves.

Usage::

    python benchmarks/cache_keys.py [--repeat N] [--sample NAME]

1. Hashes of a 1M-point float64 array (24 MB) from the standard library, best
   of ``--repeat``: the candidates for :func:`musclegui.core.cache.mesh_key`
   (the project adds no hashing dependency; numpy's own hashing of a strided
   sample is not a candidate: it misses edits between the samples).
2. :func:`~musclegui.core.cache.mesh_key` of a ~1M-point, ~2M-triangle sphere
   (points and cells are hashed).
3. ``decompose`` on a bundled sample: a first run with a fresh cache, then
   re-runs with the same :class:`~musclegui.core.cache.EngineCache` (what the
   GUI's live mode does), and re-runs with ``cache=None``.

The machine may be shared: compare the numbers printed together.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core import EngineCache, Parameters, decompose, load_case  # noqa: E402
from musclegui.core.cache import mesh_key  # noqa: E402
from timing import best_ms, median_ms  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--sample", default="iliacus")
    args = p.parse_args(argv)

    a = np.random.default_rng(0).random((1_000_000, 3))
    buf = a.reshape(-1).view(np.uint8)
    print(f"1. hashing a 1M-point float64 array ({a.nbytes / 1e6:.0f} MB), best of {args.repeat}")
    for name, fn in [
        ("sha1 (used)", lambda: hashlib.sha1(buf, usedforsecurity=False).digest()),
        ("sha256", lambda: hashlib.sha256(buf).digest()),
        ("blake2b-16", lambda: hashlib.blake2b(buf, digest_size=16).digest()),
        ("md5", lambda: hashlib.md5(buf, usedforsecurity=False).digest()),
        ("crc32 (32 bits: too few)", lambda: zlib.crc32(buf)),
        ("copy, for scale", lambda: a.copy()),
    ]:
        ms = best_ms(fn, args.repeat)
        print(f"   {name:28s} {ms:7.2f} ms  {a.nbytes / ms / 1e6:5.2f} GB/s")

    import pyvista as pv

    sphere = pv.Sphere(theta_resolution=1000, phi_resolution=1000)
    ms = best_ms(lambda: mesh_key(sphere), args.repeat)
    print(f"2. mesh_key of a sphere with {sphere.n_points:,} points and {sphere.n_cells:,} triangles: {ms:.1f} ms")

    folder = ROOT / "resources" / "samples" / args.sample
    case = load_case(folder)
    params = Parameters(seed=1)
    first = best_ms(lambda: decompose(case, params, cache=EngineCache()), 3)
    cache = EngineCache()
    decompose(case, params, cache=cache)
    shared = median_ms(lambda: decompose(case, params, cache=cache), args.repeat)
    alone = median_ms(lambda: decompose(case, params), args.repeat)
    keys = median_ms(lambda: [mesh_key(case.muscle)] + [mesh_key(x.bone) for x in case.areas], args.repeat)
    print(f"3. decompose on {args.sample} ({case.muscle.n_points:,} muscle points):")
    print(f"   first run, fresh cache            {first:7.1f} ms (best of 3)")
    print(f"   re-run, same EngineCache          {shared:7.1f} ms (median of {args.repeat})")
    print(f"   re-run, cache=None                {alone:7.1f} ms")
    print(f"   hashing muscle and bones once     {keys:7.2f} ms")
    print("   " + repr(cache))
    return 0


if __name__ == "__main__":
    sys.exit(main())
