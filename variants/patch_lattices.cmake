# No merged multi-scale kD-tree (paper 4.2.1): the base tree's leaves serve every level and each
# patch's whole lattice BVH lies below them, where the full variant builds a kD subtree per finer
# level over grids (sub-patches). Measures what the multi-scale tree buys.
razor_add_variant(NAME patch_lattices SWITCHES MULTISCALE_TREE=0)
