"""causalbench_sar: benchmarks of causal discovery for search-and-rescue robots.

Modules, one concept each: ``universes`` (causal worlds and their data), ``data`` (seeds and
files), ``metrics`` (graph scores), ``learners`` (the bank), ``sweep`` and ``runs`` (curves and
their store), ``report`` (HTML/PNG), ``rl`` (the SAR environment and A2C), ``cli``.
"""
__version__ = "0.1.0"
