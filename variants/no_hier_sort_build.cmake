# Build ablation (paper Figure 8): lazy, over every base patch, sorting SAH.
razor_add_variant(NAME no_hier_sort_build SWITCHES HIERARCHICAL_BUILD=0 SCAN_BUILD=0)
