# Traversal counters: the full variant, its multiresolution engine counting its traversal work
# per ray type (kD nodes, patch and grid boxes, windows, lattice BVH nodes, triangles, vertex
# blends, packet lanes; razor/core/traversal_counts.h) into the stats JSON's `traversal` object.
# The images are the same (the counters change no hit); the counting costs time, so measure
# speed with the other variants.
razor_add_variant(NAME counters SWITCHES TRAVERSAL_COUNTERS=1)
