# Build ablation (paper Figure 8): lazy and hierarchical, exact sorting SAH (Wald and Havran).
razor_add_variant(NAME sort_build SWITCHES SCAN_BUILD=0)
