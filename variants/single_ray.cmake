# Single rays (issue 4 item 6): every ray walks the kD-tree and its lattices alone; the full
# variant traces SIMD packets (a pixel block's camera rays, one hit point's shadow and AO rays),
# 4, 8 or 16 lanes by instruction set. The images are the same (tested); only the speed differs.
razor_add_variant(NAME single_ray SWITCHES RAY_PACKETS=0)
