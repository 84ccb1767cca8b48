"""XLA compile options for kernels that a process runs once or a few times.

XLA's CPU backend emits each fused loop through its MLIR fusion emitters by default, which give
fast code and cost compile time. For a kernel whose run time is negligible beside its
compilation, the elemental emitters (``xla_cpu_use_fusion_emitters = False``) are the better
deal: the same HLO, the same arithmetic (results bit-identical where measured), a fraction of
the compile time, somewhat slower code.

Measured on jax/jaxlib 0.10.2, 2 shared cores (benchmarks/RESULTS.md, "Cold start, fourth
round"): the traced final swing of ``stop_trace`` (one scalar lane, run once per plan) compiles
in 0.6 CPU s instead of 2.0, and runs in 0.5 ms either way. The stop kernel would compile in
4.3 CPU s instead of 7.5, but it is what a plan and its Monte Carlo run (tens of calls of
2048 lanes), and runs 35-40 % slower so: it keeps the default.

The option is a field of XLA's ``DebugOptions`` for every backend (a GPU build ignores it), so
the same jitted function serves any device.
"""

from __future__ import annotations

__all__ = ["CHEAP_COMPILE"]

CHEAP_COMPILE: dict[str, object] = {"xla_cpu_use_fusion_emitters": False}
"""``jax.jit(..., compiler_options=CHEAP_COMPILE)``: compile fast, run somewhat slower."""
