# Build ablation (paper Figure 8): lazy and scan, but the root holds every base patch.
razor_add_variant(NAME no_hier SWITCHES HIERARCHICAL_BUILD=0)
