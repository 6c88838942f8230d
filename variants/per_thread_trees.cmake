# Per-thread kD-trees (issue 4 item 2): every thread expands a lazy tree of its own, as the
# paper's 2007 system did; the full variant shares one tree between all threads. Lattices are
# shared in both. Compared in experiments/parallel_speedup.py.
razor_add_variant(NAME per_thread_trees SWITCHES PER_THREAD_TREES=1)
