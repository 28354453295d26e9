"""faiss's vector instructions, held at AVX2, so that a run does not follow the host's AVX-512.

faiss picks its kernels at run time from the CPU's instruction sets, and its AVX-512 and AVX2
kernels' float32 distances can differ in the last bits; at a near tie NN-2's nearest history
then differs. Measured: the fingerprint's Sparse Double Pendulum NN-2 run
(``tests/test_fingerprint.py``) parted at its second iteration on a host with AVX-512, and
matched bit for bit with faiss held at AVX2. Every x86-64 host of the last decade has AVX2, so
it is the level held. A ``FAISS_SIMD_LEVEL`` set in the environment is faiss's own choice and
is left as it is.
"""

from __future__ import annotations

import os

import faiss

LEVEL = "AVX2"


def hold_level() -> str | None:
    """Run faiss at ``LEVEL`` where it can (unless ``FAISS_SIMD_LEVEL`` is set); returns the
    level faiss runs at, or None where this faiss cannot say (built before its SIMDConfig).
    """
    config = getattr(faiss, "SIMDConfig", None)
    if config is None:
        return None
    if not os.environ.get("FAISS_SIMD_LEVEL") and config.has_dynamic_dispatch():
        level = faiss.to_simd_level(LEVEL)  # type: ignore[attr-defined]
        if config.is_simd_level_available(level):
            config.set_level(level)
    return str(config.get_level_name())
