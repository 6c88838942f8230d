# Build ablation (paper Figure 8): none of the three, the classic eager sorting SAH build over
# every base patch (the baseline of the 5x aim).
razor_add_variant(NAME no_lazy_no_hier_sort_build SWITCHES LAZY_BUILD=0 HIERARCHICAL_BUILD=0 SCAN_BUILD=0)
