# Build ablation (paper Figure 8): the whole kD-tree before the first ray (hierarchical, scan).
razor_add_variant(NAME no_lazy SWITCHES LAZY_BUILD=0)
