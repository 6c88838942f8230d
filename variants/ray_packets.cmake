# SIMD ray packets (issue 4): one hit point's shadow and AO rays walk the kD-tree together, 4, 8
# or 16 lanes by instruction set; the full variant traces every ray alone (packets measured
# slower so far, see README).
razor_add_variant(NAME ray_packets SWITCHES RAY_PACKETS=1)
