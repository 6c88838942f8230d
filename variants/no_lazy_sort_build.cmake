# Build ablation (paper Figure 8): eager, hierarchical, sorting SAH.
razor_add_variant(NAME no_lazy_sort_build SWITCHES LAZY_BUILD=0 SCAN_BUILD=0)
