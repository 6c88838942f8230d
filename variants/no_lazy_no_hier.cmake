# Build ablation (paper Figure 8): eager, over every base patch, scan SAH.
razor_add_variant(NAME no_lazy_no_hier SWITCHES LAZY_BUILD=0 HIERARCHICAL_BUILD=0)
